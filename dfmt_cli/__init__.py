"""dfmt: asymptotically optimal kinodynamic planning for linear affine systems with drift.

Implements DFMT* and DPRM* of Schmerling, Janson & Pavone, "Optimal sampling-based motion
planning under differential constraints: the drift case with linear affine dynamics".

The library API (usable without the CLI):
    System, presets                      the dynamics Σ = (A, B, c, R)
    gramian, propagators, …              exact e^{Aτ}, G(τ), x̄(τ)
    tau_star, steer, Connections         optimal connections (Section III)
    chain, Trajectory                    optimal controls and states along waypoint chains
    load_problem, problem_from_dict      problems from files or plain data, validated
    solve, SolveResult                   plan (DFMT*, DPRM* or the bidirectional BDFMT*)
    write_outputs                        trajectory.json and plot.png of a result

Layers, each importing only those below it: dynamics/ (pure math), world/ (the problem and
the planner settings), planning/ (sampling, Near sets, collision checking, planners),
formats/ (files), bench/, and the command line (commands.py, display.py, cli.py).
"""

import sys

from .dynamics import presets
from .dynamics.propagation import gramian, propagators, state_transition, zero_input_response
from .dynamics.steering import Connections, FixedTauMap, fixed_time_cost, steer, tau_star
from .dynamics.system import System
from .dynamics.trajectory import Trajectory, chain, rollout, sample_connections
from .errors import CacheError, DfmtError
from .formats import problem_yaml as _problem_yaml
from .formats.outputs import write_outputs
from .planning import solver as _solver
from .version import __version__
from .world.problem import Problem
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
    "CacheError",
    "Connections",
    "DfmtError",
    "FixedTauMap",
    "PlannerConfig",
    "Problem",
    "SolveResult",
    "System",
    "Trajectory",
    "__version__",
    "chain",
    "fixed_time_cost",
    "gramian",
    "load_problem",
    "presets",
    "problem_from_dict",
    "propagators",
    "rollout",
    "sample_connections",
    "solve",
    "state_transition",
    "steer",
    "tau_star",
    "write_outputs",
    "zero_input_response",
]
