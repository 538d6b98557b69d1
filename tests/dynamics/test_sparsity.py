"""The compiled τ* search skips the tables' structural zeros (sparsity.py): the same bits as
every product computed, and the cheap bound below the grid decides as the exact one."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from dfmt_cli import System, presets
from dfmt_cli.dynamics.global_search import _RANGE, _SMALLEST, near_target_images
from dfmt_cli.dynamics.global_search_jit import _reach_below, search_pairs
from dfmt_cli.dynamics.near_search_jit import search_under
from dfmt_cli.dynamics.propagation import free_motion_bound
from dfmt_cli.dynamics.search_layout import layout, reach_scale, with_probe
from dfmt_cli.dynamics.sparsity import Structure, cholesky_pattern

from ..helpers import random_controllable, unstable_system


def _chain_with_coupling() -> System:
    """A sparse A that is neither decoupled axes nor nilpotent, with drift."""
    A = np.diag(np.ones(4), 1)
    A[4, 0], A[2, 3] = -0.7, 0.4
    B = np.zeros((5, 2))
    B[4, 0], B[1, 1] = 1.0, 0.5
    return System(A, B, c=[0.0, 0.1, 0.0, -0.2, 0.3], R=[[1.0, 0.2], [0.2, 2.0]])


SYSTEMS = {
    "cw3": presets.clohessy_wiltshire(dim=3),
    "quadrotor": presets.quadrotor(),
    "chain": _chain_with_coupling(),
    "random": random_controllable(7),
    "unstable": unstable_system(),
}


def _pairs(s: System, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x0, x1 = rng.uniform(-1, 1, (2, count, s.n))
    x1[:40] = x0[:40] + 1e-9 * rng.standard_normal((40, s.n))  # τ* far below the grid
    x1[40:80] = x0[40:80]
    return x0, x1


def _search_pairs(s, x0, x1, tau_max, found, scale=None):
    lo = tau_max * _RANGE
    lay = layout(s, lo, tau_max, found=found)
    P = x0.shape[0]
    out = np.empty(P), np.empty(P), np.zeros(P, dtype=np.bool_)
    index = np.arange(P)
    search_pairs(x0, x1, index, index, *lay, reach_scale(s, lo, tau_max) if scale is None
                 else scale, tau_max * _SMALLEST, *out)
    return out


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_skipping_the_structural_zeros_changes_no_bit(name):
    s = SYSTEMS[name]
    x0, x1 = _pairs(s, 2000, seed=1)
    found = _search_pairs(s, x0, x1, 4.0, found=True)
    dense = _search_pairs(s, x0, x1, 4.0, found=False)
    for a, b in zip(found, dense, strict=True):
        assert np.array_equal(a, b)
    assert found[2][:40].any()  # the bound below the grid was tested both ways


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_the_near_search_skipping_structural_zeros_changes_no_bit(name):
    s = SYSTEMS[name]
    x0, x1 = _pairs(s, 300, seed=2)
    r = 2.0
    src = np.repeat(np.arange(30), 40)
    dst = np.random.default_rng(3).integers(0, 300, src.size)
    _, _, M, b = with_probe(s, r * 1e-4, r)
    images = near_target_images(s, x1, r)
    results = []
    for found in (True, False):
        taus, times, _, _, *refinement = layout(s, r * 1e-4, r, found=found)
        out = np.empty(src.size), np.empty(src.size), np.zeros(src.size, dtype=np.bool_)
        search_under(x0, x1, src, dst, r, images, M, b, taus, times, *refinement,
                     r * _SMALLEST, *out)
        results.append(out)
    for a, b in zip(*results, strict=True):
        assert np.array_equal(a, b)


def test_the_systems_planned_for_are_mostly_structural_zeros():
    """What the speed rests on (sparsity.py's docstring): G̃'s lower triangle and the grid's
    rows for the 3-D Clohessy–Wiltshire system and the quadrotor, and no fill-in in L."""
    for s, g_entries, grid_rows in ((SYSTEMS["cw3"], 13, 30), (SYSTEMS["quadrotor"], 23, 48)):
        *_, rows, packed, cholesky = layout(s, 0.04, 4.0)
        assert packed.shape[1] == g_entries and cholesky.shape[0] == g_entries
        assert rows[0, :, 0].sum() == grid_rows
        assert Structure.dense(s.n).packed.shape[1] == s.n * (s.n + 1) // 2


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_the_cheap_bound_below_the_grid_decides_as_the_exact_one(name):
    s = SYSTEMS[name]
    x0, x1 = _pairs(s, 3000, seed=4)
    cheap = _search_pairs(s, x0, x1, 4.0, found=True)
    exact = _search_pairs(s, x0, x1, 4.0, found=True, scale=np.inf)  # never settled early
    for a, b in zip(cheap, exact, strict=True):
        assert np.array_equal(a, b)
    assert exact[2][:40].all()  # pairs whose τ* lies below the grid are searched there


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_the_reach_below_the_grid_is_the_numpy_forms_and_bounds_the_free_motion(name):
    """The compiled reach is propagation.free_motion_bound's, and both bound how far the
    zero-input response moves below the grid's first time h, ‖W₀(x̄(τ) − x₀)‖ for τ ≤ h,
    computed here from the augmented matrix exponential."""
    s = SYSTEMS[name]
    lay = layout(s, 0.04, 4.0)
    A, c, W0, below, tail, rows = lay.A, lay.c, lay.W0, lay.below, lay.below_tail, lay.rows
    h = float(lay.taus[0])
    x0 = np.random.default_rng(5).uniform(-1, 1, (40, s.n))
    z = np.empty(s.n)
    compiled = np.array([_reach_below(x, A, c, below, tail, rows, z) for x in x0])
    oracle = free_motion_bound(s, W0, x0 @ s.A.T + s.c, h)
    assert np.allclose(compiled, oracle, rtol=1e-12, atol=0.0)
    augmented = np.zeros((s.n + 1, s.n + 1))
    augmented[:s.n, :s.n], augmented[:s.n, s.n] = s.A, s.c
    for tau in np.linspace(h / 50, h, 50):
        flow = scipy.linalg.expm(augmented * tau)
        moved = x0 @ flow[:s.n, :s.n].T + flow[:s.n, s.n] - x0
        assert np.all(np.linalg.norm(moved @ W0.T, axis=1) <= compiled * (1 + 1e-9))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 9), density=st.floats(0.0, 0.6), seed=st.integers(0, 10_000))
def test_the_cholesky_pattern_holds_every_nonzero_of_the_factor(n, density, seed):
    rng = np.random.default_rng(seed)
    mask = np.triu(rng.random((n, n)) < density, 1)
    mask = mask | mask.T | np.eye(n, dtype=bool)
    G = np.where(mask, rng.standard_normal((n, n)), 0.0)
    G = G + G.T
    G += np.diag(np.abs(G).sum(axis=1) + 1.0)  # diagonally dominant: positive definite
    L = np.linalg.cholesky(G)
    assert not np.any((L != 0.0) & ~cholesky_pattern(mask))
