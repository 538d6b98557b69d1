"""The linear affine system Σ = (A, B, c, R) of the paper: x' = A x + B u + c, cost ∫ 1 + uᵀRu dt.

Pure specification and structure: validation, controllability indices (Section III-B), and the
constants D, D̃ that set the cost threshold r_N (Theorem IV.1). No obstacles, no planning.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DfmtError
from ..values import names, units

# A column A^j b_k counts as new in the controllability search when its normalised component
# outside the span of the columns already chosen exceeds this; well above rounding, far below
# any physically meaningful direction.
_INDEPENDENCE_TOL = 1e-9
# The numerical domain (README, "Limits"): matrix entries up to this magnitude, and R's
# eigenvalues (the weight of control energy against time) inside [1/R_RANGE, R_RANGE] with a
# condition number up to R_CONDITION. Outside, e^{Aτ}, G(τ) and c(τ) leave float64's range or
# its precision long before a plan could be trusted.
MAX_ENTRY = 1e12
R_RANGE = 1e9
R_CONDITION = 1e12


def _as_array(value: ArrayLike, name: str) -> NDArray:
    try:
        if np.asarray(value).dtype == bool:
            raise DfmtError("must contain numbers, not booleans", field=name)
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DfmtError(f"must contain only numbers in a rectangular layout ({exc})",
                        field=name) from None


def _as_matrix(value: ArrayLike, name: str, shape: tuple[int | None, int | None]) -> NDArray:
    arr = _as_array(value, name)
    if arr.ndim != 2:
        raise DfmtError(f"must be a 2-D matrix, got an array with {arr.ndim} dimension(s)",
                        field=name)
    rows, cols = shape
    if rows is not None and arr.shape[0] != rows:
        raise DfmtError(f"has {arr.shape[0]} rows, expected {rows}", field=name)
    if cols is not None and arr.shape[1] != cols:
        raise DfmtError(f"has {arr.shape[1]} columns, expected {cols}", field=name)
    if not np.all(np.isfinite(arr)):
        raise DfmtError("has non-finite entries (nan or inf)", field=name)
    _check_magnitude(arr, name)
    arr.setflags(write=False)
    return arr


def _check_magnitude(arr: NDArray, name: str) -> None:
    big = float(np.abs(arr).max(initial=0.0))
    if big > MAX_ENTRY:
        raise DfmtError(f"has an entry of magnitude {big:.3g}; dfmt supports entries up to "
                        f"{MAX_ENTRY:.0e} (choose units in which the dynamics are of moderate "
                        f"size)", field=name)


@dataclass(frozen=True, eq=False)
class Staircase:
    """(A, B, c) in the orthonormal controllability basis V: x = V x̃ (see System.staircase)."""

    V: NDArray
    A: NDArray
    B: NDArray
    c: NDArray
    Q: NDArray
    exponents: NDArray


@dataclass(frozen=True, eq=False)
class System:
    """A controllable linear affine system with quadratic control cost.

    Construction validates everything (shapes, finiteness, R symmetric positive definite,
    (A, B) controllable) and raises `DfmtError` naming the offending field otherwise.
    Instances are immutable and hash by identity, so per-system tables can be cached on them.

    Parameters
    ----------
    A : array_like, (n, n)
        The drift matrix.
    B : array_like, (n, m) or (n,)
        The input matrix (a flat list of n numbers is a single input).
    c : array_like, (n,), optional
        The constant drift (zeros by default).
    R : array_like, (m, m) or float, optional
        The control weight of the cost ∫ 1 + uᵀRu dt (identity by default; a number r is r·I).
    name : str
        How the system is named in outputs.
    state_names, control_names : sequence of str, optional
        Names of the n states and m controls: the columns of exported tables and the labels
        of plots (default ``x0 … x{n-1}`` and ``u0 … u{m-1}``; presets name theirs).
    state_units, control_units : sequence of str, optional
        Their units ('' for unknown, the default).

    Examples
    --------
    >>> from dfmt_cli import System
    >>> di = System(A=[[0, 1], [0, 0]], B=[0, 1], state_names=["x", "v"])
    >>> di.n, di.m, di.state_names, di.control_names
    (2, 1, ('x', 'v'), ('u0',))
    """

    A: NDArray
    B: NDArray
    c: NDArray = field(default=None)  # type: ignore[assignment]
    R: NDArray = field(default=None)  # type: ignore[assignment]
    name: str = "custom"
    state_names: tuple[str, ...] = field(default=None)  # type: ignore[assignment]
    control_names: tuple[str, ...] = field(default=None)  # type: ignore[assignment]
    state_units: tuple[str, ...] = field(default=None)  # type: ignore[assignment]
    control_units: tuple[str, ...] = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        A = _as_matrix(self.A, "A", (None, None))
        n = A.shape[0]
        if A.shape != (n, n) or n == 0:
            raise DfmtError(f"must be square and non-empty, got shape {A.shape}", field="A")
        B = _as_array(self.B, "B")
        if B.ndim == 1 and B.size == n:
            B = B.reshape(n, 1)
        B = _as_matrix(B, "B", (n, None))
        m = B.shape[1]
        if m == 0:
            raise DfmtError("must have at least one column (one control input)", field="B")
        if self.c is None:
            c = np.zeros(n)
        else:
            c = _as_array(self.c, "c")
            if c.ndim > 1 and c.size != max(c.shape):
                raise DfmtError(f"must be a vector, got shape {c.shape}", field="c")
            c = c.reshape(-1)
            if c.size != n:
                raise DfmtError(f"has {c.size} entries, the system has {n} states", field="c")
            if not np.all(np.isfinite(c)):
                raise DfmtError("has non-finite entries (nan or inf)", field="c")
            _check_magnitude(c, "c")
        c.setflags(write=False)
        if self.R is None:
            R = np.eye(m)
        else:
            R = _as_array(self.R, "R")
            if R.ndim == 0:
                R = float(R) * np.eye(m)
        R = _as_matrix(R, "R", (m, m))
        scale = max(1.0, float(np.abs(R).max()))
        if np.abs(R - R.T).max() > 1e-12 * scale:
            raise DfmtError(f"must be symmetric, but R - Rᵀ has an entry of size "
                            f"{np.abs(R - R.T).max():.3g}", field="R")
        R = 0.5 * (R + R.T)
        eigs = np.linalg.eigvalsh(R)
        if eigs.min() <= 1e-14 * scale and eigs.min() <= 0:
            raise DfmtError(f"must be positive definite, but its smallest eigenvalue is "
                            f"{eigs.min():.6g}", field="R")
        if eigs.max() > R_CONDITION * eigs.min():
            raise DfmtError(f"is too ill-conditioned: its eigenvalues range from "
                            f"{eigs.min():.3g} to {eigs.max():.3g} (condition number "
                            f"{eigs.max() / eigs.min():.3g}, at most {R_CONDITION:.0e} is "
                            f"supported)", field="R")
        if eigs.min() < 1 / R_RANGE or eigs.max() > R_RANGE:
            raise DfmtError(f"has eigenvalues from {eigs.min():.3g} to {eigs.max():.3g}; dfmt "
                            f"supports {1 / R_RANGE:.0e} … {R_RANGE:.0e} (R weighs control "
                            f"energy against time: rescale units)", field="R")
        R.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "R", R)
        rank = len(self._column_search()[0])
        if rank < n:
            raise DfmtError(
                f"does not make (A, B) controllable: the controllability matrix "
                f"[B AB … A^{n - 1}B] has rank {rank}, but the system has {n} states (numerically:"
                f" a direction reached with relative strength below {_INDEPENDENCE_TOL:g} counts "
                f"as missing; rescale units if it is controllable in exact arithmetic)", field="B")
        self._label_signals()

    def _label_signals(self) -> None:
        """Names and units of the states and controls (defaults x0…, u0…; units unknown)."""
        n, m = self.n, self.m
        states = f"the system has {n} states"
        controls = f"the system has {m} controls"
        given = {"state_names": (self.state_names, n, "x", states),
                 "control_names": (self.control_names, m, "u", controls)}
        for key, (value, count, prefix, what) in given.items():
            labels = (tuple(f"{prefix}{i}" for i in range(count)) if value is None
                      else names(value, key, count, what))
            object.__setattr__(self, key, labels)
        clash = set(self.state_names) & set(self.control_names)
        if clash:
            raise DfmtError(f"has {sorted(clash)[0]!r}, which is also a state name: the states "
                            f"and controls are columns of one table, so their names must differ",
                            field="control_names")
        for key, value, count, what in (("state_units", self.state_units, n, states),
                                        ("control_units", self.control_units, m, controls)):
            object.__setattr__(self, key, ("",) * count if value is None
                               else units(value, key, count, what))

    # ---- sizes ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of control inputs."""
        return self.B.shape[1]

    # ---- derived matrices -------------------------------------------------------------------
    @cached_property
    def R_inv(self) -> NDArray:
        return np.linalg.inv(self.R)

    @cached_property
    def Q(self) -> NDArray:
        """B R⁻¹ Bᵀ, the Gramian's integrand at s = 0 (eqn G)."""
        Q = self.B @ self.R_inv @ self.B.T
        return 0.5 * (Q + Q.T)

    @cached_property
    def A_norm(self) -> float:
        """Spectral norm of A: sets the time scale at which e^{Aτ} departs from I."""
        return float(np.linalg.norm(self.A, 2))

    @cached_property
    def spectral_radius(self) -> float:
        """max |λ(A)|: the fastest rate of the drift dynamics (0 for nilpotent A)."""
        if self.is_nilpotent:
            return 0.0
        return float(np.abs(np.linalg.eigvals(self.A)).max())

    @cached_property
    def growth_rate(self) -> float:
        """max(Re λ(A), 0): the free motion's exponential growth rate (0 unless A is unstable;
        G(τ)'s condition number grows like e^{2·rate·τ}). Real parts within rounding of 0 (an
        oscillator's, 1e-9 of ρ(A)) count as 0."""
        if self.is_nilpotent:
            return 0.0
        rate = float(np.linalg.eigvals(self.A).real.max())
        return rate if rate > 1e-9 * self.spectral_radius else 0.0

    # ---- controllability structure (Section III-B) --------------------------------------------
    def _column_search(self) -> tuple[list[tuple[int, int]], NDArray]:
        """The left-to-right search of [B AB … A^{n-1}B] for independent columns.

        Returns (power j, input k) of each chosen column A^j b_k in search order, and the
        orthonormalisation v̂₁ … v̂_r of the chosen columns (Gram–Schmidt, as in Section III-B).
        """
        n, m = self.n, self.m
        basis = np.zeros((n, 0))
        chosen: list[tuple[int, int]] = []
        block = self.B.copy()
        for j in range(n):
            for k in range(m):
                v = block[:, k]
                norm = np.linalg.norm(v)
                if norm == 0.0 or len(chosen) == n:
                    continue
                v = v / norm
                residual = v - basis @ (basis.T @ v)
                residual -= basis @ (basis.T @ residual)  # re-orthogonalise once (stability)
                res_norm = np.linalg.norm(residual)
                if res_norm > _INDEPENDENCE_TOL:
                    basis = np.column_stack([basis, residual / res_norm])
                    chosen.append((j, k))
            block = self.A @ block
        return chosen, basis

    @cached_property
    def controllability_indices(self) -> tuple[int, ...]:
        """ν₁ … ν_m: how many columns A^j b_k of each input the column search picks."""
        counts = [0] * self.m
        for _, k in self._column_search()[0]:
            counts[k] += 1
        return tuple(counts)

    @cached_property
    def controllability_exponents(self) -> tuple[int, ...]:
        """e₁ ≤ … ≤ e_n: the powers j of the chosen columns A^j b_k, in search order."""
        return tuple(j for j, _ in self._column_search()[0])

    @property
    def controllability_index(self) -> int:
        """ν = max_k ν_k."""
        return max(self.controllability_indices)

    @property
    def D(self) -> int:
        """D = Σ ν_k², the small-time exponent of det G(τ) (Lemma III.3)."""
        return sum(v * v for v in self.controllability_indices)

    @property
    def D_tilde(self) -> float:
        """D̃ = (n + D)/2, the dimension of the cost balls (Theorem IV.1)."""
        return (self.n + self.D) / 2

    @cached_property
    def staircase(self) -> Staircase:
        """Σ in the orthonormal basis V = [v̂₁ … v̂_n] of the controllability column search.

        In this basis (Van Dooren's controllability staircase form) v̂_iᵀ A^j B = 0 exactly for
        j < e_i, so every entry of G(τ) is dominated by its leading term τ^{e_i+e_j+1} and can be
        computed to full relative precision even where G(τ) is far too ill-conditioned to be
        represented in the original coordinates (Lemma III.1). The structural zeros, which the
        orthogonalisation only reproduces to rounding, are set exactly.
        """
        _, V = self._column_search()
        e = np.array(self.controllability_exponents)
        A = V.T @ self.A @ V
        B = V.T @ self.B
        A[e[:, None] > e[None, :] + 1] = 0.0  # A v̂_j ∈ span{v̂_i : e_i ≤ e_j + 1}
        B[e > 0] = 0.0  # b_k ∈ span{v̂_i : e_i = 0}
        c = V.T @ self.c
        Q = B @ self.R_inv @ B.T
        for arr in (V, A, B, c):
            arr.setflags(write=False)
        return Staircase(V=V, A=A, B=B, c=c, Q=0.5 * (Q + Q.T), exponents=e)

    # ---- structure detection for closed-form fast paths ---------------------------------------
    @cached_property
    def double_integrator_dim(self) -> int | None:
        """d if A = [[0, I_d], [0, 0]] and B = [[0], [I_d]] exactly (any c and R), else None."""
        n, m = self.n, self.m
        if n != 2 * m:
            return None
        d = m
        A_di = np.zeros((n, n))
        A_di[:d, d:] = np.eye(d)
        B_di = np.zeros((n, d))
        B_di[d:, :] = np.eye(d)
        if np.array_equal(self.A, A_di) and np.array_equal(self.B, B_di):
            return d
        return None

    @cached_property
    def is_nilpotent(self) -> bool:
        """A^n = 0 exactly: then e^{Aτ}, G(τ) and x̄(τ) are polynomials in τ."""
        P = np.linalg.matrix_power(self.A, self.n)
        return bool(np.all(P == 0.0))

    def fingerprint(self) -> str:
        """A stable digest of (A, B, c, R): equal iff the matrices are bit-for-bit equal."""
        h = hashlib.sha256()
        for arr in (self.A, self.B, self.c, self.R):
            h.update(np.ascontiguousarray(arr, dtype="<f8").tobytes())
            h.update(repr(arr.shape).encode())
        return h.hexdigest()

    def describe(self) -> str:
        return (f"{self.name}: n={self.n}, m={self.m}, ν={self.controllability_indices}, "
                f"D={self.D}, D̃={self.D_tilde:g}")
