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

import sys

from . import clock  # noqa: F401  (first: the command's wall time counts its imports too)
from .dynamics import presets
from .dynamics.propagation import gramian, propagators, state_transition, zero_input_response
from .dynamics.steering import Connections, FixedTauMap, fixed_time_cost, steer, tau_star
from .dynamics.system import System
from .dynamics.trajectory import Trajectory, chain, rollout, sample_connections
from .errors import CacheError, DfmtError
from .formats import problem_yaml as _problem_yaml
from .formats.export import resample
from .formats.outputs import write_outputs
from .formats.trajectory_file import read_trajectory
from .planning import solver as _solver
from .verify import verify_file as verify_trajectory
from .version import __version__
from .world.geometry import Ball, Box, Polygon
from .world.problem import BallGoal, BoxGoal, ControlBounds, Problem, StateBounds, Workspace
from .world.settings import PlannerConfig

load_problem = _problem_yaml.load_problem
problem_from_dict = _problem_yaml.problem_from_dict
solve = _solver.solve
SolveResult = _solver.SolveResult

# The module paths of dfmt 0.1, still documented for `from dfmt_cli.problem_io import
# load_problem` and `from dfmt_cli.solve import solve`: registered as the modules that replaced
# them (not as files, which would shadow the function `dfmt_cli.solve` once imported).
sys.modules[f"{__name__}.problem_io"] = _problem_yaml
sys.modules[f"{__name__}.solve"] = _solver


__all__ = [
    "Ball",
    "BallGoal",
    "Box",
    "BoxGoal",
    "CacheError",
    "Connections",
    "ControlBounds",
    "DfmtError",
    "FixedTauMap",
    "PlannerConfig",
    "Polygon",
    "Problem",
    "SolveResult",
    "StateBounds",
    "System",
    "Trajectory",
    "Workspace",
    "__version__",
    "chain",
    "fixed_time_cost",
    "gramian",
    "load_problem",
    "presets",
    "problem_from_dict",
    "propagators",
    "read_trajectory",
    "resample",
    "rollout",
    "sample_connections",
    "solve",
    "state_transition",
    "steer",
    "tau_star",
    "verify_trajectory",
    "write_outputs",
    "zero_input_response",
]
