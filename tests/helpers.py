"""Shared test helpers: systems that exercise different parts of the steering math, the
independent Van Loan reference (dfmt_cli.dynamics.reference, which the planner never uses), in
float64 and in 60-digit arithmetic (mpmath) for pairs whose Gramian float64 cannot invert
accurately, and a fresh interpreter for settings read at import."""

from __future__ import annotations

import os
import subprocess
import sys

import mpmath
import numpy as np

from dfmt_cli import System, presets
from dfmt_cli.dynamics.reference import van_loan
from dfmt_cli.dynamics.reference import van_loan_cost as van_loan_cost_of


def random_controllable(seed: int, n: int = 5, m: int = 2, drift: bool = True) -> System:
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) * 0.6
    B = rng.standard_normal((n, m))
    c = rng.standard_normal(n) if drift else None
    M = rng.standard_normal((m, m))
    R = M @ M.T + 0.5 * np.eye(m)
    return System(A, B, c, R, name=f"random{seed}")


def unstable_system() -> System:
    """A with a positive eigenvalue (an inverted-pendulum-like mode) and a constant drift."""
    A = np.array([[0.0, 1.0, 0.0], [2.0, 0.0, 0.5], [0.0, 0.0, -0.3]])
    B = np.array([[0.0], [1.0], [1.0]])
    return System(A, B, c=[0.0, 0.3, -0.1], R=[[0.5]], name="unstable")


SYSTEMS = {
    "di1": lambda: presets.double_integrator(dim=1),
    "di2_gravity_R": lambda: System(
        presets.double_integrator(dim=2).A, presets.double_integrator(dim=2).B,
        c=[0.1, 0.0, 0.0, -0.8], R=[[2.0, 0.3], [0.3, 1.0]], name="di2g"),
    "cw3": lambda: presets.clohessy_wiltshire(mean_motion=1.0, dim=3),
    "unstable": unstable_system,
    "random": lambda: random_controllable(7),
}


def van_loan_cost(system: System, x0: np.ndarray, x1: np.ndarray, tau: float) -> float:
    """c(τ) (eqn optc) by the textbook Van Loan route, for one pair."""
    return van_loan_cost_of(system.A, system.B, system.c, system.R, x0, x1, tau)


def precise_van_loan_cost(system: System, x0: np.ndarray, x1: np.ndarray, tau: float,
                          digits: int = 60) -> float:
    """c(τ) (eqn optc) by Van Loan's block exponentials in `digits`-digit arithmetic.

    The float64 route loses about log10 cond G(τ) digits: at cond G = 4·10⁹ (a random 4-state
    system with one input, τ = 3) scipy's expm and solve gave a cost 8·10⁻⁸ off while the
    planner's was within 3·10⁻¹²; with 60 digits the reference stays exact to far below
    float64's rounding up to cond G ~ 10⁴⁰. The float64 inputs convert to it exactly."""
    with mpmath.workdps(digits):
        A, B, R = (mpmath.matrix(np.asarray(a, dtype=float).tolist())
                   for a in (system.A, system.B, system.R))
        n, t = A.rows, mpmath.mpf(float(tau))
        H = mpmath.zeros(2 * n, 2 * n)
        BRB = B * mpmath.inverse(R) * B.T
        Hc = mpmath.zeros(n + 1, n + 1)
        for i in range(n):
            for j in range(n):
                H[i, j], H[i, n + j], H[n + i, n + j] = -A[i, j], BRB[i, j], A[j, i]
                Hc[i, j] = A[i, j]
            Hc[i, n] = mpmath.mpf(float(system.c[i]))
        E, Ec = mpmath.expm(H * t), mpmath.expm(Hc * t)
        G = E[n:, n:].T * E[:n, n:]  # Van Loan: G(τ) = E₂₂ᵀ E₁₂
        e = mpmath.matrix(np.asarray(x1, dtype=float).tolist()) - Ec[:n, :n] * mpmath.matrix(
            np.asarray(x0, dtype=float).tolist()) - Ec[:n, n]
        return float(t + (e.T * mpmath.lu_solve(G, e))[0])


__all__ = ["SYSTEMS", "precise_van_loan_cost", "random_controllable", "unstable_system",
           "van_loan", "van_loan_cost"]


def fresh_interpreter(code: str, unset: str, **env: str) -> list[str]:
    """What `code` prints, run by a fresh interpreter whose environment lacks `unset` and has
    `env` (for settings read when a module is imported), split into words."""
    clean = {k: v for k, v in os.environ.items() if k != unset}
    return subprocess.run([sys.executable, "-c", code], env={**clean, **env},
                          capture_output=True, text=True, check=True).stdout.split()
