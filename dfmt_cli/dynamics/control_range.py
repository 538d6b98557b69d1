"""The range of the optimal control along a connection: what control bounds are checked against.

Along the connection π*[x₀, x₁] of duration τ the control is (eqn optu)

    u(t) = R⁻¹Bᵀ e^{Aᵀ(τ−t)} d = K λ(t),   K = R⁻¹Bᵀ,  λ(t) = e^{−Aᵀt} λ(0),  λ(0) = e^{Aᵀτ} d,

so channel j is u_j(t) = k_jᵀ λ(t) (k_j the j-th row of K; the drift c does not enter), and the
connection respects bounds lower ≤ u(t) ≤ upper for all t ∈ [0, τ] iff, per channel,
min u_j ≥ lower_j and max u_j ≤ upper_j over [0, τ]. Two methods, by A:

- **Nilpotent A** (A^p = 0 exactly: the double integrator, chains of integrators, the hover
  quadrotor). e^{−Aᵀt} = Σ_{i<p} (−t)^i (Aᵀ)^i / i! exactly, so u_j is a polynomial of degree
  < p in t with coefficients C_i λ(0), C_i = K(−Aᵀ)^i / i!. Its extremes on [0, τ] lie at
  t = 0, t = τ or at a real root of u_j′ inside: the range is exact. Degree 1 (the double
  integrator: u is affine in t) needs the ends only; degree 2 the vertex; degree 3 (the
  quadrotor's torques) the quadratic formula; higher degrees every root of u_j′ (np.roots; the
  real part of a complex root is only one more candidate time, so nothing is lost). The
  compiled kernel (planning/control_jit.py) instead isolates the roots of each derivative on
  the monotone pieces between the roots of the next one, by bisection. A root's error δ
  changes the value there by O(δ²): the extremes are exact to rounding.
- **Any other A.** u_j at S + 1 equally spaced times t_i = i·h, and on each step the chord
  bound of linear interpolation, |u_j(t) − ℓ(t)| ≤ h²/8 · max |u_j″| (ℓ the chord), with
  u_j″(t) = (A²k_j)ᵀ λ(t), so |u_j″(t)| ≤ ‖A²k_j‖ ‖λ(t)‖ and, as
  λ(t) = e^{−Aᵀ(t−t_i)} λ(t_i) = e^{Aᵀ(t_{i+1}−t)} λ(t_{i+1}),
  ‖λ(t)‖ ≤ e^{‖A‖h/2} max(‖λ(t_i)‖, ‖λ(t_{i+1})‖) (2-norms). Hence on each step

      max u_j ≤ max(u_j(t_i), u_j(t_{i+1})) + h²/8 ‖A²k_j‖ e^{‖A‖h/2} max(‖λ(t_i)‖, ‖λ(t_{i+1})‖),

  and likewise for the minimum, plus a rounding margin ρ ‖k_j‖ max_i ‖λ(t_i)‖ with
  ρ = 1e-10 + 8n ε (S + 1) e^{μτ}: the sampled λ are S products with one step matrix
  e^{−Aᵀh} (entries exact to a few ε), each product's rounding at most n ε ‖λ‖, amplified by
  ‖e^{−Aᵀs}‖ ≤ e^{μs} over the rest of the edge, μ = max(0, λ_max(−(A + Aᵀ)/2)) the
  logarithmic norm of −Aᵀ (first-order error analysis, not interval arithmetic). This
  enclosure contains the true range. An edge
  is accepted only if its enclosure lies inside the bounds; a sample outside them rejects it
  (it is a value of u); otherwise S grows 4× (from S₀ = max(16, ⌈8‖A‖τ⌉), at most
  `REFINEMENTS` times, never beyond `MAX_STEPS`) and an edge still undecided is rejected. The
  check may reject a feasible edge whose range comes within ~h² of a bound (or within the
  rounding margin, which matters only when e^{μτ} is large); it never accepts an infeasible
  one.

`control_range` is the numpy form (the compiled kernel's test oracle, and the peaks that
trajectory.json reports); `controls_within` the decision of the collision checker.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from .batched import expm_small, matvec, rows_matmul
from .system import System

REFINEMENTS = 3  # S₀, 4S₀, 16S₀, 64S₀ samples per edge at most, for a general A
ROUNDING = 1e-10  # relative margin of the general enclosure, plus the rounding's growth
MAX_STEPS = 1 << 20  # samples per edge and pass at most; an edge that would need more is rejected
_EPS = float(np.finfo(float).eps)
SAMPLES_PER_NORM = 8.0  # S₀ = ⌈8‖A‖τ⌉: ‖A‖h ≤ 1/8, so the chord bound is a few % of |u|


def control_gain(system: System) -> NDArray:
    """K = R⁻¹Bᵀ (m, n): u(t) = K λ(t) (eqn optu)."""
    return system.R_inv @ system.B.T


@lru_cache(maxsize=64)
def control_polynomial(system: System) -> NDArray | None:
    """For nilpotent A, C (p, m, n) with u(t) = Σ_i t^i C_i λ(0), C_i = K(−Aᵀ)^i / i!; else
    None. p is the smallest with K(−Aᵀ)^p = 0 (at most n)."""
    if not system.is_nilpotent:
        return None
    term = control_gain(system)
    terms = []
    for i in range(system.n):
        if not term.any():
            break
        terms.append(term)
        term = term @ (-system.A.T) / (i + 1)
    C = np.array(terms)
    C.setflags(write=False)
    return C


@lru_cache(maxsize=64)
def general_constants(system: System) -> tuple[float, float, NDArray, NDArray]:
    """‖A‖₂, μ = max(0, λ_max(−(A + Aᵀ)/2)) (‖e^{−Aᵀs}‖ ≤ e^{μs}), and ‖A²k_j‖₂ and ‖k_j‖₂
    per channel: the constants of the general enclosure."""
    K = control_gain(system)
    curvature = np.linalg.norm(K @ (system.A.T @ system.A.T), axis=1)  # ‖A²k_j‖
    mu = max(0.0, float(np.linalg.eigvalsh(-(system.A + system.A.T) / 2.0).max()))
    return system.A_norm, mu, curvature, np.linalg.norm(K, axis=1)


def initial_steps(a_norm: float, tau: NDArray) -> NDArray:
    """S₀ = max(16, ⌈8‖A‖τ⌉) per edge (at most MAX_STEPS), for a general A."""
    raw = np.ceil(np.minimum(SAMPLES_PER_NORM * a_norm * np.asarray(tau, dtype=float), MAX_STEPS))
    return np.maximum(16, raw).astype(np.int64)


def rounding_margin(n: int, steps: NDArray, mu: float, tau: NDArray) -> NDArray:
    """ρ = 1e-10 + 8n ε (S + 1) e^{μτ} per edge: the enclosure's rounding margin, relative
    to ‖k_j‖ max ‖λ‖ (module docstring)."""
    growth = np.exp(np.minimum(mu * np.asarray(tau, dtype=float), 700.0))
    return ROUNDING + 8.0 * n * _EPS * (np.asarray(steps) + 1.0) * growth


# ---- nilpotent A: a polynomial in t ----------------------------------------------------------

def _horner(a: NDArray, t: NDArray) -> NDArray:
    """Σ_i a[..., i] t^i, for t broadcast against a[..., 0]."""
    out = np.broadcast_to(a[..., -1], np.broadcast_shapes(a.shape[:-1], np.shape(t))).copy()
    for i in range(a.shape[-1] - 2, -1, -1):
        out = out * t + a[..., i]
    return out


def _critical_times(a: NDArray) -> NDArray:
    """Times where u_j′ = 0 (P, m, k), NaN where there is none; only real roots of degree ≤ 3
    polynomials are found in closed form, higher degrees by np.roots (real parts)."""
    D = a.shape[-1] - 1
    if D <= 1:
        return np.full((*a.shape[:-1], 0), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        if D == 2:  # u′ = a1 + 2 a2 t
            return np.where(a[..., 2] != 0, -a[..., 1] / (2 * a[..., 2]), np.nan)[..., None]
        if D == 3:  # u′ = a1 + 2 a2 t + 3 a3 t²: the stable quadratic formula
            qa, qb, qc = 3 * a[..., 3], 2 * a[..., 2], a[..., 1]
            disc = qb * qb - 4 * qa * qc
            root = np.sqrt(np.where(disc >= 0, disc, np.nan))
            q = -0.5 * (qb + np.copysign(root, qb))
            quadratic = qa != 0
            t1 = np.where(quadratic, q / qa, np.where(qb != 0, -qc / qb, np.nan))
            t2 = np.where(quadratic & (q != 0), qc / q, np.nan)
            return np.stack([t1, t2], axis=-1)
    flat = a.reshape(-1, D + 1)
    out = np.full((flat.shape[0], D - 1), np.nan)
    for row, coeffs in enumerate(flat):
        deriv = coeffs[1:] * np.arange(1, D + 1)
        nz = np.flatnonzero(deriv)
        if nz.size and nz[-1] > 0:
            roots = np.roots(deriv[: nz[-1] + 1][::-1]).real  # np.roots: highest power first
            out[row, : roots.size] = roots
    return out.reshape(*a.shape[:-1], D - 1)


def polynomial_range(coeffs: NDArray, tau: NDArray) -> tuple[NDArray, NDArray]:
    """min and max over [0, τ] of Σ_i coeffs[p, j, i] t^i: (P, m) each, exact to rounding."""
    tau = np.asarray(tau, dtype=float)
    lo = np.minimum(coeffs[..., 0], _horner(coeffs, tau[:, None]))
    hi = np.maximum(coeffs[..., 0], _horner(coeffs, tau[:, None]))
    crit = _critical_times(coeffs)
    for k in range(crit.shape[-1]):
        t = crit[..., k]
        inside = (t > 0) & (t < tau[:, None])  # NaN is never inside
        value = _horner(coeffs, np.where(inside, t, 0.0))
        lo = np.where(inside, np.minimum(lo, value), lo)
        hi = np.where(inside, np.maximum(hi, value), hi)
    return lo, hi


def polynomial_coefficients(system: System, lam0: NDArray) -> NDArray:
    """a (P, m, p): u_j(t) = Σ_i a[:, j, i] t^i for each connection's λ(0)."""
    return np.einsum("imn,pn->pmi", control_polynomial(system), lam0)


# ---- general A: samples and the chord bound -------------------------------------------------

def sampled_enclosure(system: System, lam0: NDArray, tau: NDArray, steps: NDArray
                      ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """For each edge at `steps` equal steps: the sampled min and max of u (P, m), attained
    values, and the enclosure (lo, hi) of the true range (module docstring)."""
    P, m = lam0.shape[0], system.m
    a_norm, mu, curvature, gain_norm = general_constants(system)
    K = control_gain(system)
    steps = np.asarray(steps, dtype=np.int64)
    h = np.asarray(tau, dtype=float) / steps
    E = expm_small((-system.A.T)[None] * h[:, None, None])  # e^{−Aᵀh} per edge
    lam = np.array(lam0, dtype=float)
    u = rows_matmul(lam, K.T)
    s_lo, s_hi = u.copy(), u.copy()
    norm = np.linalg.norm(lam, axis=1)
    peak_norm, slack = norm.copy(), np.zeros((P, m))
    width = (h * h / 8.0 * np.exp(a_norm * h / 2.0))[:, None] * curvature[None, :]
    for i in range(1, int(steps.max(initial=0)) + 1):
        live = i <= steps  # rows beyond an edge's own steps keep their last values
        lam = np.where(live[:, None], matvec(E, lam), lam)
        u_next = rows_matmul(lam, K.T)
        norm_next = np.linalg.norm(lam, axis=1)
        gap = width * np.maximum(norm, norm_next)[:, None]
        slack = np.where(live[:, None], np.maximum(slack, gap), slack)
        s_lo = np.where(live[:, None], np.minimum(s_lo, u_next), s_lo)
        s_hi = np.where(live[:, None], np.maximum(s_hi, u_next), s_hi)
        peak_norm = np.where(live, np.maximum(peak_norm, norm_next), peak_norm)
        u, norm = u_next, norm_next
    rho = rounding_margin(system.n, steps, mu, tau)
    margin = slack + rho[:, None] * gain_norm[None, :] * peak_norm[:, None]
    return s_lo, s_hi, s_lo - margin, s_hi + margin


# ---- the numpy forms ---------------------------------------------------------------------------

def control_range(system: System, lam0: NDArray, tau: NDArray, *,
                  steps: NDArray | None = None) -> tuple[NDArray, NDArray, bool]:
    """(min, max, exact) of each connection's u_j over [0, τ]: (P, m) each.

    Exact for nilpotent A. For any other A the sampled extremes (attained values) at `steps`
    (default 64·S₀, the finest the check uses); `sampled_enclosure` gives their bound.
    """
    lam0 = np.atleast_2d(np.asarray(lam0, dtype=float))
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    if control_polynomial(system) is not None:
        lo, hi = polynomial_range(polynomial_coefficients(system, lam0), tau)
        return lo, hi, True
    if steps is None:
        steps = initial_steps(system.A_norm, tau) * 4 ** REFINEMENTS
    s_lo, s_hi, _, _ = sampled_enclosure(system, lam0, tau, steps)
    return s_lo, s_hi, False


def controls_within(system: System, lam0: NDArray, tau: NDArray, lower: NDArray,
                    upper: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Whether each connection's control stays in [lower, upper] on all of [0, τ] (P,), and
    the range the decision rests on (P, m): exact for nilpotent A, else the enclosure of the
    last pass (module docstring). The numpy form of the compiled kernel."""
    lam0 = np.atleast_2d(np.asarray(lam0, dtype=float))
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if control_polynomial(system) is not None:
        lo, hi = polynomial_range(polynomial_coefficients(system, lam0), tau)
        return np.all((lo >= lower) & (hi <= upper), axis=1), lo, hi
    P, m = lam0.shape[0], system.m
    within = np.zeros(P, dtype=bool)
    lo, hi = np.zeros((P, m)), np.zeros((P, m))
    steps = initial_steps(system.A_norm, tau)
    todo = np.arange(P)
    for rank in range(REFINEMENTS + 1):
        s_lo, s_hi, b_lo, b_hi = sampled_enclosure(system, lam0[todo], tau[todo], steps[todo])
        lo[todo], hi[todo] = b_lo, b_hi
        broken = np.any((s_lo < lower) | (s_hi > upper), axis=1)  # a value of u outside
        inside = np.all((b_lo >= lower) & (b_hi <= upper), axis=1)
        within[todo[inside]] = True
        undecided = ~broken & ~inside & (steps[todo] * 4 <= MAX_STEPS)
        if rank == REFINEMENTS or not undecided.any():
            break  # still undecided after the last pass: rejected (reject-only)
        todo = todo[undecided]
        steps[todo] *= 4
    return within, lo, hi


def peak_abs(lo: NDArray, hi: NDArray) -> NDArray:
    """max |u_j| per channel over all rows of a range (m,)."""
    return np.maximum(np.abs(lo), np.abs(hi)).max(axis=0, initial=0.0)


__all__ = ["MAX_STEPS", "REFINEMENTS", "control_gain", "control_polynomial", "control_range",
           "controls_within", "initial_steps", "peak_abs", "polynomial_range",
           "sampled_enclosure"]
