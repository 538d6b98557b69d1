"""Where a grid basin's refinement starts (refine_jit.refine): the minimum of the Hermite
polynomial through c and c′ at the basin's three grid points and c″ at its centre, all from
the grid's own whitening.

At grid point g the grid already holds u_g = W̃_g(x̃₁ − x̄(τ_g)) with G̃(τ_g)⁻¹ = W̃_gᵀW̃_g
(c(τ_g) = τ_g + ‖u_g‖²), so c′(τ_g) costs a triangular product, d_g = W̃_gᵀu_g, and two dot
products, and c″(τ_g) three more (the formulas of global_search.py), against a Cholesky
factorisation and a 17-term series for an evaluation between grid points. The seven values
fix a polynomial of degree 6 whose minimum is within 1.4·10⁻⁶ (relative) of τ* in 99 % of
bench-steering's Clohessy–Wiltshire basins and 9.4·10⁻⁶ of its quadrotor's (the parabola
through the three values: 1.8·10⁻² and 1.4·10⁻²). One exact evaluation there then takes a
Newton step below refine's tolerance, and c alone where it lands ends the basin: two
evaluations, where the vertex needed three and a fourth of c alone. (c″ at the neighbours
too, degree 8, lands within 10⁻⁸, but costs more than the evaluation it saves.)

Only the start moves: the refinement still brackets, compares and stops on exact values, so a
poor start costs evaluations, not accuracy. tests/dynamics/test_hermite.py checks the
derivatives against global_search._Anchor's and the start against a numpy fit of the same
polynomial; test_kernels.py checks the searches' results against the numpy search.
"""

from __future__ import annotations

import math

from numpy.typing import NDArray

from ..jit import borrowing, inlined
from .sparsity import SYM, WS, WS_T, Q


@inlined
def _slope(Ws: NDArray, U: NDArray, g: int, Qs: NDArray, rows: NDArray, vec: NDArray,
           scratch: NDArray) -> float:
    """c′(τ_g) = 1 − 2wᵀd − dᵀQ̃d (w = vec[10]) with d = W̃_gᵀu_g = G̃(τ_g)⁻¹(x̃₁ − x̄(τ_g))
    into scratch[0] and Q̃d into scratch[1], and the size of its terms into scratch[2, 0]."""
    n = scratch.shape[1]
    for i in range(n):
        acc = 0.0
        for t in range(1, rows[WS_T, i, 0] + 1):
            k = rows[WS_T, i, t]
            acc += Ws[g, k, i] * U[k, g]
        scratch[0, i] = acc
    wd = 0.0
    dQd = 0.0
    for i in range(n):
        acc = 0.0
        for t in range(1, rows[Q, i, 0] + 1):
            j = rows[Q, i, t]
            acc += Qs[i, j] * scratch[0, j]
        scratch[1, i] = acc
        wd += vec[10, i] * scratch[0, i]
    for i in range(n):
        dQd += scratch[0, i] * scratch[1, i]
    scratch[2, 0] = 1.0 + 2.0 * abs(wd) + abs(dQd)  # the terms' size, for `falling`
    return 1.0 - 2.0 * wd - dQd


@inlined
def _curvature(Ws: NDArray, dG: NDArray, g: int, series: NDArray, rows: NDArray,
               vec: NDArray, scratch: NDArray) -> float:
    """c″(τ_g) = −2 (W̃_g r)·(W̃_g(w + Q̃d)) with r = −x̄′(τ_g) − G̃′(τ_g)d into scratch[2],
    given d and Q̃d at τ_g in scratch[0], scratch[1] (`_slope`); x̄′(τ_g) is the series'
    first term (refine_jit's layout), valid where the search computed x̄'s; dG[g] = G̃′(τ_g)."""
    n = scratch.shape[1]
    m = series.shape[2] - n
    for i in range(n):  # gathered row by row: accumulated in a register, not in memory
        acc = -series[g, 1, m + i]
        for t in range(1, rows[SYM, i, 0] + 1):
            j = rows[SYM, i, t]
            acc -= dG[g, i, j] * scratch[0, j]
        scratch[2, i] = acc
    dd = 0.0
    for i in range(n):
        a0 = 0.0
        a1 = 0.0
        for t in range(1, rows[WS, i, 0] + 1):
            k = rows[WS, i, t]
            a0 += Ws[g, i, k] * scratch[2, k]
            a1 += Ws[g, i, k] * (vec[10, k] + scratch[1, k])
        dd += a0 * a1
    return -2.0 * dd


@borrowing
def centre_derivatives(Ws: NDArray, dG: NDArray, U: NDArray, a: int, series: NDArray,
                       Qs: NDArray, rows: NDArray, vec: NDArray,
                       scratch: NDArray) -> tuple[float, float]:
    """c′(τ_a) and c″(τ_a) from the grid (module docstring): the Hermite polynomial's centre.
    U (n, K): the grid's u_g by component; Ws, dG (K, n, n): W̃_g and G̃′(τ_g); series:
    refine_jit's, its x̄ part valid at a;
    vec[10]: w = Ãx̃₁ + c̃ (refine_jit); scratch (3, n)."""
    d1 = _slope(Ws, U, a, Qs, rows, vec, scratch)
    return d1, _curvature(Ws, dG, a, series, rows, vec, scratch)


@borrowing
def top_slope(Ws: NDArray, U: NDArray, a: int, Qs: NDArray, rows: NDArray, vec: NDArray,
              scratch: NDArray) -> tuple[float, float]:
    """c′(τ_a) and the size of its terms (`centre_derivatives` without c″, which needs x̄'s
    series at a): whether c still falls at the top of the range (`falling`)."""
    d1 = _slope(Ws, U, a, Qs, rows, vec, scratch)
    return d1, scratch[2, 0]


@borrowing
def falling(d1: float, size: float) -> bool:
    """Whether c′ < 0 for certain from the grid's d1 = c′(τ_a), its terms of size `size`
    (`centre_derivatives`): below zero by far more than the rounding of those terms (10⁻⁸ of
    them), so the sign is the exact evaluation's."""
    return d1 < -1e-8 * size


@inlined
def _coefficient(hermite: NDArray, a: int, p: int, e: tuple) -> float:
    """The polynomial's coefficient of s^(p+3): row p of hermite[a] times e."""
    acc = 0.0
    for q in range(4):
        acc += hermite[a, p, q] * e[q]
    return acc


@borrowing
def hermite_start(taus: NDArray, a: int, c_lo: float, c_a: float, c_hi: float, d1: float,
                  d2: float, U: NDArray, Ws: NDArray, hermite: NDArray, Qs: NDArray,
                  rows: NDArray, vec: NDArray, scratch: NDArray) -> float:
    """The δ = τ − τ_a of the Hermite polynomial's minimum inside the bracket (module
    docstring), or NaN when it has none there (refine then starts at the parabola's vertex).
    d1, d2: `centre_derivatives`; hermite: search_layout.hermite_inverses; the rest as
    `centre_derivatives` and the search (global_search_jit) take them."""
    if not (d2 > 0.0):
        return math.nan
    tau_a = taus[a]
    tl = taus[a - 1] - tau_a
    h = taus[a + 1] - tau_a
    s_lo = _slope(Ws, U, a - 1, Qs, rows, vec, scratch)
    s_hi = _slope(Ws, U, a + 1, Qs, rows, vec, scratch)
    # what the quadratic part leaves to s³ … s⁶ at both neighbours: values, then slopes (·h)
    e = (c_lo - c_a - d1 * tl - 0.5 * d2 * tl * tl, c_hi - c_a - d1 * h - 0.5 * d2 * h * h,
         h * (s_lo - d1 - d2 * tl), h * (s_hi - d1 - d2 * h))
    b3 = _coefficient(hermite, a, 0, e)
    b4 = _coefficient(hermite, a, 1, e)
    b5 = _coefficient(hermite, a, 2, e)
    b6 = _coefficient(hermite, a, 3, e)
    p1 = d1 * h  # the polynomial's derivatives in s at 0
    p2 = d2 * h * h
    s = -p1 / p2  # Newton's step from the centre, then Newton on the polynomial
    for _ in range(12):
        f = p1 + s * (p2 + s * (3.0 * b3 + s * (4.0 * b4 + s * (5.0 * b5 + s * 6.0 * b6))))
        fp = p2 + s * (6.0 * b3 + s * (12.0 * b4 + s * (20.0 * b5 + s * 30.0 * b6)))
        if not (fp > 0.0):
            return math.nan
        step = f / fp
        s -= step
        if abs(step) <= 1e-15:
            break
    if not (s > tl / h and s < 1.0):
        return math.nan
    return s * h
