"""Planners over a NeighbourGraph and an edge checker; they know nothing of YAML or geometry."""

from .dfmt import dfmt
from .dprm import dprm
from .plan import EdgeChecker, Plan

PLANNERS = {"dfmt": dfmt, "dprm": dprm}

__all__ = ["PLANNERS", "EdgeChecker", "Plan", "dfmt", "dprm"]
