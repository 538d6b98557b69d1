"""The figures say what they show: labels from the state names and units, a true 3-D view
beside outlined projections, the phase plane of a 1-D workspace, a time series with the peak
control, a failed run's tree with its closest node, legends outside the data, titles that wrap,
and nothing cut off at the figure's edge."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from dfmt_cli import load_problem, solve, write_outputs
from dfmt_cli.formats.plot import figure
from dfmt_cli.formats.timeseries import timeseries_figure


@pytest.fixture(scope="module")
def results():
    out = {name: solve(load_problem(f"problems/{name}.yaml").with_planner(samples=400))
           for name in ("maze_di", "di3_gravity", "damped_mass_1d")}
    walled = load_problem("problems/maze_di.yaml")
    # the goal's corner closed off: the search fails, its tree stays
    import dataclasses

    from dfmt_cli.world.geometry import Box
    from dfmt_cli.world.problem import Workspace

    ws = Workspace([0, 1], [Box([0.7, 0.7], [1.0, 0.75]), Box([0.7, 0.7], [0.75, 1.0])])
    out["failed"] = solve(dataclasses.replace(walled, workspace=ws).with_planner(samples=400))
    assert not out["failed"].solved and all(r.solved for k, r in out.items() if k != "failed")
    return out


def inside_the_figure(fig) -> None:
    """Every title, axis label and legend of the 2-D panels lies inside the figure."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    texts = [fig._suptitle, *(t for legend in fig.legends for t in legend.get_texts())]
    for ax in fig.axes:
        if ax.name != "3d":
            texts += [ax.xaxis.label, ax.yaxis.label, ax.title]
    for text in texts:
        if text is None or not text.get_text():
            continue
        extent = text.get_window_extent(renderer)
        assert extent.x0 >= box.x0 - 1 and extent.x1 <= box.x1 + 1, text.get_text()
        assert extent.y0 >= box.y0 - 1 and extent.y1 <= box.y1 + 1, text.get_text()


def test_2d_labels_come_from_the_state_names_and_the_legend_sits_outside(results):
    fig = figure(results["maze_di"])
    (ax,) = fig.axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y")
    assert ax.get_legend() is None and len(fig.legends) == 1
    assert any(isinstance(c, LineCollection) for c in ax.collections)  # the tree, in one piece
    inside_the_figure(fig)


def test_3d_workspaces_get_a_true_3d_view_and_outlined_projections(results):
    fig = figure(results["di3_gravity"])
    kinds = [ax.name for ax in fig.axes]
    assert kinds == ["3d", "rectilinear", "rectilinear", "rectilinear"]
    view = fig.axes[0]
    assert any(isinstance(c, Line3DCollection) for c in view.collections)
    assert (view.get_xlabel(), view.get_ylabel(), view.get_zlabel()) == ("x [m]", "y [m]",
                                                                         "z [m]")
    labels = [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes[1:]]
    assert labels == [("x [m]", "y [m]"), ("x [m]", "z [m]"), ("y [m]", "z [m]")]
    for ax in fig.axes[1:]:
        obstacles = [p for p in ax.patches if p.get_facecolor()[3] > 0]  # the goal is hollow
        assert len(obstacles) == 5
        assert all(p.get_facecolor()[3] <= 0.2 for p in obstacles)  # an outline, not a block
    inside_the_figure(fig)


def test_a_1d_workspace_is_the_labelled_phase_plane(results):
    fig = figure(results["damped_mass_1d"])
    (ax,) = fig.axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "v [m/s]")
    assert ax.get_ylim() == (-0.5, 0.5)
    inside_the_figure(fig)


def test_a_failed_run_shows_its_tree_and_the_closest_node_under_a_wrapped_title(results):
    result = results["failed"]
    fig = figure(result)
    (ax,) = fig.axes
    stars = [line for line in ax.get_lines() if line.get_marker() == "*"]
    assert len(stars) == 1
    assert np.allclose(np.ravel(stars[0].get_data()), result.closest.state[:2])
    assert any(isinstance(c, LineCollection) for c in ax.collections)
    lines = fig._suptitle.get_text().splitlines()
    assert "FAILED" in fig._suptitle.get_text() and len(lines) >= 2
    assert max(len(line) for line in lines) <= 85
    inside_the_figure(fig)


def test_the_time_series_shows_states_controls_waypoints_and_the_peak_control(results):
    result = results["di3_gravity"]
    fig = timeseries_figure(result)
    axes = fig.axes
    assert len(axes) == 3 and axes[-1].get_xlabel() == "t [s]"
    assert axes[0].get_ylabel() == "position [m]" and axes[1].get_ylabel() == "other states [m/s]"
    traj = result.trajectory
    _, _, u = traj.sample(traj.duration / 5000)
    peak = float(np.abs(u).max())
    title = axes[-1].get_title(loc="left")
    shown = float(title.split("peak |u| = ")[1].split()[0])
    assert shown == pytest.approx(peak, rel=1e-3)
    waypoint_lines = [line for line in axes[0].get_lines() if line.get_linestyle() == ":"]
    assert len(waypoint_lines) == traj.taus.size + 1
    for ax in axes:
        assert ax.get_legend() is not None and ax.get_legend().get_bbox_to_anchor().x0 > \
            ax.bbox.x1 - 1  # to the right of the data
    inside_the_figure(fig)


def test_outputs_follow_the_result(results, tmp_path):
    solved = write_outputs(results["maze_di"], tmp_path)
    assert [p.name for p in solved] == ["trajectory.json", "plot.png", "timeseries.png"]
    for p in solved[1:]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    failed = write_outputs(results["failed"], tmp_path, force=True)
    assert [p.name for p in failed] == ["trajectory.json", "plot.png"]
    assert sorted(p.name for p in Path(tmp_path).iterdir()) == ["plot.png", "trajectory.json"]


def test_the_time_series_draws_the_control_bounds_dashed(results):
    """Channels with their own bounds get lines in their colour; shared bounds one pair."""
    import dataclasses

    from dfmt_cli.world.problem import ControlBounds

    base = load_problem("problems/maze_di.yaml").with_planner(samples=400)
    for lower, upper, groups in (([-2.0, -3.0], [2.0, 2.5], 2), ([-3.0, -3.0], [3.0, 3.0], 1)):
        result = solve(dataclasses.replace(base, control_bounds=ControlBounds(lower, upper)))
        assert result.solved
        ax = timeseries_figure(result).axes[-1]
        dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
        assert len(dashed) == 2 * groups
        assert sorted({float(line.get_ydata()[0]) for line in dashed}) == sorted(
            set(lower) | set(upper))
        lo, hi = ax.get_ylim()
        assert lo <= min(lower) and hi >= max(upper)  # the limits are in view
        assert "dashed: control bounds" in ax.get_title(loc="left")
    unbounded = timeseries_figure(results["maze_di"]).axes[-1]
    assert not [line for line in unbounded.get_lines() if line.get_linestyle() == "--"]


def test_bdfmt_draws_its_backward_tree_from_each_node_to_its_successor_towards_the_goal():
    from dfmt_cli.formats.plot import tree_curves

    result = solve(load_problem("problems/corridor_di.yaml").with_planner(
        samples=600, algorithm="bdfmt"))
    assert result.solved
    back, nodes = result.plan.backward, result.roadmap.nodes
    child = np.flatnonzero(back.parent >= 0)
    curves = tree_curves(result, backward=True)
    assert curves.shape[0] == child.size > 0
    # each backward edge runs from the node to its successor (the way the robot travels)
    np.testing.assert_allclose(curves[:, 0], nodes[child], atol=1e-9)
    np.testing.assert_allclose(curves[:, -1], nodes[back.parent[child]], atol=1e-9)
    fig = figure(result)
    (ax,) = fig.axes
    assert len([c for c in ax.collections if isinstance(c, LineCollection)]) == 2  # both trees
    assert any("backward tree" in t.get_text() for t in fig.legends[0].get_texts())
    inside_the_figure(fig)
    assert tree_curves(solve(load_problem("problems/maze_di.yaml").with_planner(samples=300)),
                       backward=True).shape[0] == 0  # DFMT* has no backward tree
