"""control_bounds in problem files and in Python: validated like every other field (one line
naming the file and the field, exit code 2 on the command line), the presets' typical limits
from their formulas, and the bounds carried through trajectory.json back into a problem."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from dfmt_cli import DfmtError, Problem, presets, problem_from_dict
from dfmt_cli.cli import app
from dfmt_cli.world.problem import ControlBounds
from dfmt_cli.world.spec import problem_to_dict

runner = CliRunner()
LIMITED = yaml.safe_load(Path("problems/maze_di_limited.yaml").read_text())
CW = yaml.safe_load(Path("problems/cw_rendezvous.yaml").read_text())
QUAD = {"system": {"preset": "quadrotor", "mass": 1.5, "gravity": 9.81},
        "state_bounds": {"lower": [-1.0] * 10, "upper": [1.0] * 10},
        "workspace": {"position_indices": [0, 1, 2]}, "start": [0.0] * 10,
        "goal": {"center": [0.5] + [0.0] * 9, "radius": 0.1}}


def with_controls(base: dict, value: object) -> dict:
    doc = copy.deepcopy(base)
    doc["control_bounds"] = value
    return doc


@pytest.mark.parametrize(("base", "value", "field", "words"), [
    (LIMITED, {"lower": [-1.0], "upper": [1.0, 1.0]}, "control_bounds.lower",
     "has 1 entries, the system has 2 controls"),
    (LIMITED, {"lower": [-1.0, -1.0, -1.0], "upper": [1.0, 1.0, 1.0]}, "control_bounds.lower",
     "has 3 entries"),
    (LIMITED, {"lower": [-1.0, 2.0], "upper": [1.0, 1.0]}, "control_bounds",
     "channel 1 has lower 2 ≥ upper 1"),
    (LIMITED, {"lower": [-1.0, float("nan")], "upper": [1.0, 1.0]}, "control_bounds.lower[1]",
     "finite"),
    (LIMITED, {"lower": [-1.0, -1.0], "upper": [float("inf"), 1.0]},
     "control_bounds.upper[0]", "finite"),
    (LIMITED, {"lower": [-1.0, -1.0], "upper": [1.0, "big"]}, "control_bounds.upper[1]", ""),
    (LIMITED, {"lower": [-1.0, -1.0]}, "control_bounds.upper", "missing"),
    (LIMITED, {"lower": [-1, -1], "upper": [1, 1], "uper": 2}, "control_bounds.uper", "unknown"),
    (LIMITED, "typical", "control_bounds", "needs a preset system"),
    (LIMITED, "typcal", "control_bounds", "did you mean 'typical'"),
    (LIMITED, [1, 2], "control_bounds", "mapping"),
    (CW, {"typical": {"max_accel": 1.0}}, "control_bounds.typical.max_accel",
     "did you mean 'max_acceleration'"),
    (CW, {"typical": {"dim": 3}}, "control_bounds.typical.dim", "parameter of the system"),
    (CW, {"typical": {"max_acceleration": -1.0}}, "control_bounds.typical.max_acceleration",
     "positive"),
    (QUAD, {"typical": {"thrust_to_weight": 0.9}}, "control_bounds.typical.thrust_to_weight",
     "must exceed 1"),
])
def test_bad_control_bounds_name_the_field(base, value, field, words):
    with pytest.raises(DfmtError) as err:
        problem_from_dict(with_controls(base, value), source="p.yaml")
    assert err.value.field == field and err.value.source == "p.yaml"
    assert words in err.value.message


def test_bad_control_bounds_on_the_command_line_are_exit_code_2(tmp_path):
    for value, field in (({"lower": [-1.0], "upper": [1.0]}, "control_bounds.lower"),
                         ({"lower": [1.0, -1.0], "upper": [-1.0, 1.0]}, "control_bounds"),
                         ({"lower": [-1.0, -1.0], "upper": [1.0, float("nan")]},
                          "control_bounds.upper[1]")):
        path = tmp_path / "p.yaml"
        path.write_text(yaml.safe_dump(with_controls(LIMITED, value)))
        res = runner.invoke(app, ["solve", str(path), "--out", str(tmp_path / "o")])
        assert res.exit_code == 2, res.output
        assert f"{path}: {field} " in res.output and "Traceback" not in res.output


def test_typical_limits_follow_the_presets_formulas():
    cw = problem_from_dict(with_controls(CW, "typical")).control_bounds
    assert cw.lower.tolist() == [-1.0, -1.0] and cw.upper.tolist() == [1.0, 1.0]
    half = problem_from_dict(with_controls(CW, {"typical": {"max_acceleration": 0.5}}))
    assert half.control_bounds.upper.tolist() == [0.5, 0.5]
    quad = problem_from_dict(with_controls(QUAD, {"typical": {"thrust_to_weight": 1.8}}))
    mg = 1.5 * 9.81
    torque = 0.25 * (1.8 - 1.0) * mg / 2  # arm · (ratio − 1) · mg / 2
    assert quad.control_bounds.lower.tolist() == pytest.approx([0.0, -torque, -torque])
    assert quad.control_bounds.upper.tolist() == pytest.approx([1.8 * mg, torque, torque])
    di = ControlBounds.typical("double_integrator", dim=3, gravity=9.81)
    assert di.upper.tolist() == [2 * 9.81] * 3  # a thrust-to-weight ratio of 2 under gravity
    assert ControlBounds.typical("double_integrator").upper.tolist() == [1.0, 1.0]
    with pytest.raises(DfmtError, match="not a known preset"):
        ControlBounds.typical("unicycle")


def test_the_python_api_takes_bounds_or_a_mapping_and_checks_them_like_a_file():
    base = problem_from_dict(copy.deepcopy(LIMITED))
    kwargs = dict(name="api", system=base.system, bounds=base.bounds, workspace=base.workspace,
                  start=base.start, goal=base.goal)
    p = Problem(**kwargs, control_bounds={"lower": [-0.5, -0.5], "upper": [0.5, 0.5]})
    assert isinstance(p.control_bounds, ControlBounds)
    assert Problem(**kwargs).control_bounds is None
    with pytest.raises(DfmtError) as err:
        Problem(**kwargs, control_bounds=ControlBounds([-1, -1, -1], [1, 1, 1]))
    assert err.value.field == "control_bounds.lower"
    with pytest.raises(DfmtError) as err:
        Problem(**kwargs, control_bounds=[-1, 1])
    assert err.value.field == "control_bounds"
    # the problem record of trajectory.json carries them, and loads back the same
    again = problem_from_dict(problem_to_dict(p))
    assert np.array_equal(again.control_bounds.upper, p.control_bounds.upper)
    assert "control_bounds" not in problem_to_dict(Problem(**kwargs))


def test_the_preset_limit_functions_document_their_defaults():
    lo, hi = presets.quadrotor_limits()
    assert lo[0] == 0.0 and hi[0] == pytest.approx(2 * 9.81)
    assert hi[1] == pytest.approx(0.25 * 9.81 / 2)
    assert presets.limit_options("quadrotor") == ["thrust_to_weight", "arm_length"]
    assert presets.limit_options("double_integrator") == ["max_acceleration"]


def test_control_bounds_hold_their_boundary_per_control_for_any_batch_shape():
    bounds = ControlBounds([-1.0, 0.0, -2.0], [1.0, 3.0, -1.0])
    assert bounds.contains([[-1.0, 3.0, -2.0], [1.0, 0.0, -1.0]]).tolist() == [True, True]
    for j in range(3):  # one channel just outside either end: out
        for end, step in ((bounds.lower, -np.inf), (bounds.upper, np.inf)):
            u = 0.5 * (bounds.lower + bounds.upper)
            u[j] = np.nextafter(end[j], step)
            assert bounds.contains(u).tolist() == [False], (j, step)
    span = bounds.upper - bounds.lower
    u = np.random.default_rng(0).uniform(bounds.lower - 0.2 * span, bounds.upper + 0.2 * span,
                                         (5, 7, 3))
    inside = bounds.contains(u)
    assert inside.shape == (5, 7) and 0 < inside.sum() < inside.size
    assert inside.tolist() == np.all((u >= bounds.lower) & (u <= bounds.upper), axis=-1).tolist()


def test_control_bounds_in_python_name_their_fields_and_refuse_an_empty_range():
    for make, field, words in (
            (lambda: ControlBounds([0, "a"], [1, 1]), "control_bounds.lower[1]", "a number"),
            (lambda: ControlBounds([0, 0], [1, "b"]), "control_bounds.upper[1]", "a number"),
            (lambda: ControlBounds([0, 0], [1]), "control_bounds.upper",
             "has 1 entries, control_bounds.lower has 2"),
            (lambda: ControlBounds([-1, 1], [1, 1]), "control_bounds",
             "channel 1 has lower 1 ≥ upper 1")):
        with pytest.raises(DfmtError) as err:
            make()
        assert err.value.field == field and words in err.value.message
