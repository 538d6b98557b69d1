"""Planners over a NeighbourGraph and an edge checker; they know nothing of YAML or geometry.

A new planner is one module here and one entry in `PLANNERS`: its name for users, the function
and the planner settings (PlannerConfig fields) it takes as keyword arguments.
"""

from collections.abc import Callable

from .bdfmt import bdfmt
from .dfmt import dfmt
from .dprm import dprm
from .plan import EdgeChecker, LazyChecks, Plan, Tree

PLANNERS: dict[str, tuple[str, Callable[..., Plan], tuple[str, ...]]] = {
    "dfmt": ("DFMT*", dfmt, ()),
    "dprm": ("DPRM*", dprm, ()),
    "bdfmt": ("BDFMT*", bdfmt, ("termination",)),
}


def connection_label(connection: str, tau: float | None = None) -> str:
    """How a local connection is named to users: "optimal τ*", "fixed τ = 0.5"."""
    if connection == "optimal":
        return "optimal τ*"
    return "fixed τ" if tau is None else f"fixed τ = {tau:g}"


def variant_label(algorithm: str, connection: str, tau: float | None = None) -> str:
    """How a planner variant is named to users: "DFMT*, optimal τ*", "DPRM*, fixed τ = 0.5"."""
    return f"{PLANNERS[algorithm][0]}, {connection_label(connection, tau)}"


__all__ = ["PLANNERS", "EdgeChecker", "LazyChecks", "Plan", "Tree", "bdfmt", "connection_label",
           "dfmt", "dprm", "variant_label"]
