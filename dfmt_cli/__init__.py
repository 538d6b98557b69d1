"""dfmt: asymptotically optimal kinodynamic planning for linear affine systems with drift.

Implements DFMT* and DPRM* of Schmerling, Janson & Pavone, "Optimal sampling-based motion
planning under differential constraints: the drift case with linear affine dynamics".

The library API (usable without the CLI):
    System, presets          the dynamics Σ = (A, B, c, R)
    gramian, propagators     exact e^{Aτ}, G(τ), x̄(τ)
    fixed_time_cost, tau_star, steer, Connections
    chain, Trajectory        optimal controls and states along waypoint chains
"""

from .errors import CacheError, DfmtError
from .propagation import gramian, propagators, state_transition, zero_input_response
from .steering import Connections, FixedTauMap, fixed_time_cost, steer, tau_star
from .system import System
from .trajectory import Trajectory, chain, rollout, sample_connections

__version__ = "0.1.0"

__all__ = [
    "CacheError",
    "Connections",
    "DfmtError",
    "FixedTauMap",
    "System",
    "Trajectory",
    "chain",
    "fixed_time_cost",
    "gramian",
    "propagators",
    "rollout",
    "sample_connections",
    "state_transition",
    "steer",
    "tau_star",
    "zero_input_response",
]
