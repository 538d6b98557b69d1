"""dfmt: asymptotically optimal kinodynamic planning for linear affine systems with drift.

Implements DFMT* and DPRM* of Schmerling, Janson & Pavone, "Optimal sampling-based motion
planning under differential constraints: the drift case with linear affine dynamics".

The library API (usable without the CLI; README, "Python API"):
    System, presets                      the dynamics Σ = (A, B, c, R), with signal names
    gramian, propagators, …              exact e^{Aτ}, G(τ), x̄(τ)
    tau_star, steer, Connections         optimal connections (Section III)
    chain, Trajectory                    optimal controls and states along waypoint chains
    Problem, StateBounds, Workspace,     problems built in code, validated like files
      BallGoal, BoxGoal, Box, Ball, Polygon,
      ControlBounds                      actuator limits, checked along every edge
    load_problem, problem_from_dict      problems from files or plain data, validated
    PlannerConfig                        the planner settings
    solve, SolveResult                   plan (DFMT*, DPRM* or the bidirectional BDFMT*)
    write_outputs                        trajectory.json, plot.png and timeseries.png
    read_trajectory, resample            a trajectory.json back, and as a fixed-step table
    verify_trajectory                    the independent re-check of a trajectory.json

Layers, each importing only those below it: dynamics/ (pure math), world/ (the problem and
the planner settings), planning/ (sampling, Near sets, collision checking, planners),
formats/ (files), bench/, and the command line (commands.py, display.py, cli.py).
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType

from . import clock  # noqa: F401  (first: the command's wall time counts its imports too)

# typing.TYPE_CHECKING without importing typing, which costs the `dfmt` command's client (it
# imports only this module, clock and relay before it asks a server) 4 ms
TYPE_CHECKING = False
if TYPE_CHECKING:
    from typing import Any

# Loaded on first use (PEP 562), so that `import dfmt_cli` costs no numpy: the `dfmt` command
# asks a running server first (relay.py) and imports the planner only when none answers.
_PUBLIC: dict[str, tuple[str, str | None]] = {
    "presets": (".dynamics.presets", None),  # a module
    **{name: (".dynamics.propagation", name)
       for name in ("gramian", "propagators", "state_transition", "zero_input_response")},
    **{name: (".dynamics.steering", name)
       for name in ("Connections", "FixedTauMap", "fixed_time_cost", "steer", "tau_star")},
    "System": (".dynamics.system", "System"),
    **{name: (".dynamics.trajectory", name)
       for name in ("Trajectory", "chain", "rollout", "sample_connections")},
    "CacheError": (".errors", "CacheError"),
    "DfmtError": (".errors", "DfmtError"),
    "resample": (".formats.export", "resample"),
    "write_outputs": (".formats.outputs", "write_outputs"),
    "read_trajectory": (".formats.trajectory_file", "read_trajectory"),
    "verify_trajectory": (".verify", "verify_file"),
    "__version__": (".version", "__version__"),
    **{name: (".world.geometry", name) for name in ("Ball", "Box", "Polygon")},
    **{name: (".world.problem", name)
       for name in ("BallGoal", "BoxGoal", "ControlBounds", "Problem", "StateBounds",
                    "Workspace")},
    "PlannerConfig": (".world.settings", "PlannerConfig"),
    "load_problem": (".formats.problem_yaml", "load_problem"),
    "problem_from_dict": (".formats.problem_yaml", "problem_from_dict"),
    "solve": (".planning.solver", "solve"),
    "SolveResult": (".planning.solver", "SolveResult"),
}


def __getattr__(name: str) -> Any:
    if name not in _PUBLIC:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, attribute = _PUBLIC[name]
    value = importlib.import_module(module, __name__)
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value  # later lookups are plain attribute reads
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_PUBLIC})


class _Alias(ModuleType):
    """A dfmt 0.1 module path standing for the module that replaced it, imported on first
    use: registered in sys.modules, so importing it never rebinds the package's attribute of
    the same name (`dfmt_cli.solve` stays the function)."""

    def __init__(self, name: str, target: str) -> None:
        super().__init__(name)
        self._target = target

    def __getattr__(self, attribute: str) -> Any:
        return getattr(importlib.import_module(self._target), attribute)

    def __dir__(self) -> list[str]:
        return dir(importlib.import_module(self._target))


# `from dfmt_cli.problem_io import load_problem` and `from dfmt_cli.solve import solve`
sys.modules[f"{__name__}.problem_io"] = _Alias(f"{__name__}.problem_io",
                                               f"{__name__}.formats.problem_yaml")
sys.modules[f"{__name__}.solve"] = _Alias(f"{__name__}.solve", f"{__name__}.planning.solver")


__all__ = sorted(_PUBLIC)
