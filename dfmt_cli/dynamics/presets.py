"""Ready-made systems, also reachable from YAML as `system: {preset: NAME, ...parameters}`.

Every preset documents its state ordering; positions always come first, so a problem's
`position_indices` is usually the first 2 or 3 coordinates.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DfmtError
from ..values import suggest
from .system import System

# SI units: a preset's matrices hold for any consistent units, but a plot or a table needs words.
_AXES = "xyz"


def _kinematic_labels(d: int) -> dict[str, tuple[str, ...]]:
    """Names and units of (p₁…p_d, v₁…v_d) with acceleration controls (a₁…a_d)."""
    axes = _AXES[:d]
    return {"state_names": (*axes, *(f"v{a}" for a in axes)),
            "state_units": ("m",) * d + ("m/s",) * d,
            "control_names": tuple(f"a{a}" for a in axes), "control_units": ("m/s^2",) * d}


def _control_weight(r: float | ArrayLike, m: int) -> np.ndarray:
    R = np.asarray(r, dtype=float)
    return R * np.eye(m) if R.ndim == 0 else R


def double_integrator(dim: int = 2, gravity: float | ArrayLike = 0.0,
                      r: float | ArrayLike = 1.0) -> System:
    """Point mass with force control in d = 1, 2, 3 dimensions: p̈ = u (+ gravity).

    State (p₁ … p_d, v₁ … v_d), control u ∈ R^d. `gravity` is a scalar g (acceleration −g along
    the last axis) or a d-vector of constant accelerations, entering as c = (0, g). R = r·I or a
    d×d matrix.

    Parameters
    ----------
    dim : {1, 2, 3}
    gravity : float or array_like
    r : float or array_like

    Returns
    -------
    System
        States named x, y, z, vx, vy, vz (m, m/s), controls ax, ay, az (m/s^2).

    Examples
    --------
    >>> double_integrator(2).state_names
    ('x', 'y', 'vx', 'vy')
    """
    if isinstance(dim, bool) or dim not in (1, 2, 3) or not isinstance(dim, int):
        raise DfmtError(f"must be 1, 2 or 3, got {dim!r}", field="dim")
    d = int(dim)
    A = np.zeros((2 * d, 2 * d))
    A[:d, d:] = np.eye(d)
    B = np.zeros((2 * d, d))
    B[d:] = np.eye(d)
    g = np.asarray(gravity, dtype=float)
    if g.ndim == 0:
        acc = np.zeros(d)
        acc[-1] = -float(g)
    elif g.shape == (d,):
        acc = g
    else:
        raise DfmtError(f"must be a number or a list of {d} numbers", field="gravity")
    c = np.concatenate([np.zeros(d), acc])
    return System(A, B, c, _control_weight(r, d), name=f"double_integrator_{d}d",
                  **_kinematic_labels(d))


def clohessy_wiltshire(mean_motion: float = 1.0, dim: int = 3, r: float | ArrayLike = 1.0,
                       ) -> System:
    """Clohessy–Wiltshire–Hill relative orbital dynamics about a circular orbit.

    Hill frame: x radial, y along-track, z cross-track; state (x, y[, z], ẋ, ẏ[, ż]), thrust
    accelerations u. With mean motion n:
        ẍ = 3n²x + 2nẏ + u_x,   ÿ = −2nẋ + u_y,   z̈ = −n²z + u_z.
    `dim` = 2 gives the in-plane (x, y) model. A has eigenvalues 0, 0, ±in (and ±in for z): a
    real drift system whose free motion is not a straight line.

    Parameters
    ----------
    mean_motion : float
        n > 0.
    dim : {2, 3}
    r : float or array_like

    Returns
    -------
    System

    Examples
    --------
    >>> clohessy_wiltshire(dim=2).n
    4
    """
    if isinstance(dim, bool) or not isinstance(dim, int) or dim not in (2, 3):
        raise DfmtError(f"must be 2 (in-plane) or 3, got {dim!r}", field="dim")
    if not mean_motion > 0:
        raise DfmtError(f"must be positive, got {mean_motion}", field="mean_motion")
    if mean_motion > 1e6:  # A holds 3n²: the System's entry limit (1e12)
        raise DfmtError(f"is {mean_motion:.3g}; at most 1e+06 is supported (rescale the time "
                        f"unit)", field="mean_motion")
    w = float(mean_motion)
    d = int(dim)
    A = np.zeros((2 * d, 2 * d))
    A[:d, d:] = np.eye(d)
    A[d, 0] = 3 * w * w
    A[d, d + 1] = 2 * w
    A[d + 1, d] = -2 * w
    if d == 3:
        A[d + 2, 2] = -w * w
    B = np.zeros((2 * d, d))
    B[d:] = np.eye(d)
    return System(A, B, None, _control_weight(r, d), name=f"clohessy_wiltshire_{d}d",
                  **_kinematic_labels(d))


def quadrotor(gravity: float = 9.81, mass: float = 1.0, inertia: float = 0.01,
              r: float | ArrayLike = 1.0) -> System:
    """Quadrotor linearised about hover, 10 states (as in Webb & van den Berg's Kinodynamic RRT*).

    State (p_x, p_y, p_z, v_x, v_y, v_z, φ, θ, ω_φ, ω_θ): position, velocity, roll φ, pitch θ and
    their rates (yaw held at zero). Control u = (total thrust, roll torque, pitch torque). Small
    angles about hover thrust m·g give
        v̇_x = g θ,  v̇_y = −g φ,  v̇_z = u₁/m − g,  φ̇ = ω_φ,  θ̇ = ω_θ,
        ω̇_φ = u₂/J,  ω̇_θ = u₃/J,
    so gravity enters as the drift c (v̇_z = −g with zero thrust) and A is nilpotent. The
    controllability indices are (2, 4, 4): thrust reaches z in two integrations, each torque
    reaches a horizontal position in four.

    Parameters
    ----------
    gravity, mass, inertia : float
    r : float or array_like

    Returns
    -------
    System

    Examples
    --------
    >>> quadrotor().controllability_indices
    (2, 4, 4)
    """
    for name, value in (("mass", mass), ("inertia", inertia)):
        if not value > 0:
            raise DfmtError(f"must be positive, got {value}", field=name)
    if gravity == 0:
        raise DfmtError("must be nonzero: without gravity tilting produces no horizontal "
                        "acceleration and (A, B) is not controllable", field="gravity")
    g = float(gravity)
    A = np.zeros((10, 10))
    A[0:3, 3:6] = np.eye(3)
    A[3, 7] = g  # v̇_x = g θ
    A[4, 6] = -g  # v̇_y = −g φ
    A[6, 8] = 1.0
    A[7, 9] = 1.0
    B = np.zeros((10, 3))
    B[5, 0] = 1.0 / mass
    B[8, 1] = 1.0 / inertia
    B[9, 2] = 1.0 / inertia
    c = np.zeros(10)
    c[5] = -g
    return System(A, B, c, _control_weight(r, 3), name="quadrotor_hover",
                  state_names=("px", "py", "pz", "vx", "vy", "vz", "roll", "pitch", "roll_rate",
                               "pitch_rate"),
                  state_units=("m",) * 3 + ("m/s",) * 3 + ("rad",) * 2 + ("rad/s",) * 2,
                  control_names=("thrust", "roll_torque", "pitch_torque"),
                  control_units=("N", "N*m", "N*m"))


# ---- typical actuator limits (control_bounds: typical) ---------------------------------------

def _positive_option(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0 or \
            not np.isfinite(value):
        raise DfmtError(f"must be a positive number, got {value!r}", field=name)
    return float(value)


def double_integrator_limits(dim: int = 2, gravity: float | ArrayLike = 0.0,
                             max_acceleration: float | None = None) -> tuple[NDArray, NDArray]:
    """Typical limits of `double_integrator`: |u_i| ≤ max_acceleration on every axis.

    The default is 1 m/s² (a ground robot or a slow indoor drone), or twice the magnitude of
    the gravity when that is larger (a thrust-to-weight ratio of 2, as the quadrotor's).

    Examples
    --------
    >>> double_integrator_limits(2)[1].tolist(), double_integrator_limits(3, 9.81)[1].tolist()
    ([1.0, 1.0], [19.62, 19.62, 19.62])
    """
    g = float(np.linalg.norm(np.atleast_1d(np.asarray(gravity, dtype=float))))
    a = max(1.0, 2.0 * g) if max_acceleration is None else _positive_option(
        max_acceleration, "max_acceleration")
    return np.full(int(dim), -a), np.full(int(dim), a)


def clohessy_wiltshire_limits(dim: int = 3, max_acceleration: float = 1.0
                              ) -> tuple[NDArray, NDArray]:
    """Typical limits of `clohessy_wiltshire`: |u_i| ≤ max_acceleration on every axis, in the
    units of the state (length · n²): 1 is 1.2 mm/s² for a chaser 1 km from a target in low
    orbit (n ≈ 1.1·10⁻³ s⁻¹), about a 1 N thruster on an 800 kg spacecraft.

    Examples
    --------
    >>> clohessy_wiltshire_limits(2)[0].tolist()
    [-1.0, -1.0]
    """
    a = _positive_option(max_acceleration, "max_acceleration")
    return np.full(int(dim), -a), np.full(int(dim), a)


def quadrotor_limits(gravity: float = 9.81, mass: float = 1.0, thrust_to_weight: float = 2.0,
                     arm_length: float = 0.25) -> tuple[NDArray, NDArray]:
    """Typical limits of `quadrotor`: thrust in [0, thrust_to_weight · m g] (rotors only push),
    each torque within ±arm_length · (thrust_to_weight − 1) · m g / 2, what two opposite rotors
    give when one goes from hover to full thrust as the other slows (the total staying at
    hover). Tilt is the state (roll, pitch): bound it in state_bounds (the small-angle model
    holds to about ±0.35 rad).

    Examples
    --------
    >>> [v.round(3).tolist() for v in quadrotor_limits()]
    [[0.0, -1.226, -1.226], [19.62, 1.226, 1.226]]
    """
    ratio = _positive_option(thrust_to_weight, "thrust_to_weight")
    if not ratio > 1:
        raise DfmtError(f"must exceed 1 (the thrust must be able to hold the weight with a "
                        f"margin), got {ratio:g}", field="thrust_to_weight")
    arm = _positive_option(arm_length, "arm_length")
    weight = float(mass) * abs(float(gravity))
    torque = arm * (ratio - 1.0) * weight / 2.0
    return np.array([0.0, -torque, -torque]), np.array([ratio * weight, torque, torque])


LIMITS: dict[str, Callable[..., tuple[NDArray, NDArray]]] = {
    "double_integrator": double_integrator_limits,
    "clohessy_wiltshire": clohessy_wiltshire_limits,
    "quadrotor": quadrotor_limits,
}


def limit_options(name: str) -> list[str]:
    """The options of a preset's typical limits (its parameters that are not the system's)."""
    import inspect

    own = inspect.signature(PRESETS[name]).parameters
    return [p for p in inspect.signature(LIMITS[name]).parameters if p not in own]


def typical_limits(name: str, params: dict[str, Any]) -> tuple[NDArray, NDArray]:
    """(lower, upper) of preset `name`'s typical limits; `params` holds the preset's own
    parameters (those the limits use are read, the rest ignored) and the limits' options."""
    import inspect

    if not isinstance(name, str) or name not in LIMITS:
        raise DfmtError(f"'{name}' is not a known preset (known: {', '.join(LIMITS)})"
                        f"{suggest(name, LIMITS)}", field="preset")
    own = inspect.signature(PRESETS[name]).parameters
    takes = inspect.signature(LIMITS[name]).parameters
    options = limit_options(name)
    for key in params:
        if key not in own and key not in takes:
            raise DfmtError(f"is not an option of preset '{name}''s typical limits (options: "
                            f"{', '.join(options)}){suggest(key, options)}", field=key)
    try:
        return LIMITS[name](**{k: v for k, v in params.items() if k in takes})
    except (TypeError, ValueError) as exc:
        raise DfmtError(f"has invalid parameters: {exc}", field="preset") from None


PRESETS: dict[str, Callable[..., System]] = {
    "double_integrator": double_integrator,
    "clohessy_wiltshire": clohessy_wiltshire,
    "quadrotor": quadrotor,
}


def from_preset(name: str, params: dict[str, Any]) -> System:
    """Build a preset by name with keyword parameters (raises DfmtError on bad input)."""
    import inspect

    if not isinstance(name, str) or name not in PRESETS:
        raise DfmtError(f"'{name}' is not a known preset (known: {', '.join(PRESETS)})"
                        f"{suggest(name, PRESETS)}", field="preset")
    factory = PRESETS[str(name)]
    allowed = [p for p in inspect.signature(factory).parameters]
    for key in params:
        if key not in allowed:
            raise DfmtError(f"is not a parameter of preset '{name}' (allowed: "
                            f"{', '.join(allowed)}){suggest(key, allowed)}", field=key)
    try:
        return factory(**params)
    except (TypeError, ValueError) as exc:
        raise DfmtError(f"has invalid parameters: {exc}", field="preset") from None
