"""Earth-relative kinematics of any motion, and the plausibility check of a
track's acceleration (the check for the exact-interpolation path: GPS noise
interpolated exactly turns into accelerations of many m/s^2).
"""

import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .._custom_types import Array, ScalarLike
from .._frames import east_north, latlon, rot_z
from ..carrier import AbstractMotion, RecordedTrack
from ._host_checks import _host, _positive_scalar
from ._logs import VoyageLog


class ImplausibleAccelerationWarning(UserWarning):
    """A track implies an acceleration beyond what its carrier can do: its
    positions are probably noisy and interpolated exactly."""


def earth_relative_kinematics(motion: AbstractMotion, t: ScalarLike) -> Array:
    """Earth-relative velocity and acceleration of a motion in the local
    geographic axes (East, North, Up) at its position.

    These are the derivatives of the Earth-fixed position
    $p = \\mathrm{Rot}_z(-\\Omega t)R$ (what a log records), from the motion's
    inertial $R$, $v$, $\\dot v$: $\\dot p = \\mathrm{Rot}_z(-\\Omega t)v -
    \\Omega\\hat z\\times p$, $\\ddot p = \\mathrm{Rot}_z(-\\Omega t)\\dot v -
    2\\Omega\\hat z\\times\\dot p - \\Omega\\hat z\\times(\\Omega\\hat z\\times p)$. So the
    Coriolis and centripetal terms of the Earth's rotation are not in them;
    the Up component of a surface track's acceleration is $-|\\dot p|^2/R$.
    (For a `SpecificForceReplay` the acceleration is the log's.)

    **Arguments:**

    - `motion`: any `AbstractMotion`.
    - `t`: time [s].

    **Returns:** a (2, 3) array: velocity [m/s] and acceleration [m/s^2], each
    (East, North, Up).
    """
    t = jnp.asarray(t, dtype=float)
    back = lambda x: rot_z(-motion.earth.Omega * t, x)
    w = motion.earth.Omega * jnp.array([0.0, 0.0, 1.0])
    p = back(motion.position(t))
    pd = back(motion.velocity(t)) - jnp.cross(w, p)
    pdd = (
        back(motion.acceleration(t))
        - 2 * jnp.cross(w, pd)
        - jnp.cross(w, jnp.cross(w, p))
    )
    lat, lon = latlon(p)
    east, north = east_north(lon, lat)
    up = p / jnp.linalg.norm(p)
    axes = jnp.stack([east, north, up])
    return jnp.stack([axes @ pd, axes @ pdd])


# One compilation per motion type for all checks (the motion is an argument).
_kinematics_at = jax.jit(jax.vmap(earth_relative_kinematics, in_axes=(None, 0)))


def check_acceleration(track, times=None, *, limit: float | None = None) -> np.ndarray:
    """Warn when a track implies an implausible acceleration (the check for
    the exact-interpolation path).

    Evaluates the magnitude of the Earth-relative acceleration $|\\ddot p|$
    (`earth_relative_kinematics`) at `times` and issues an
    `ImplausibleAccelerationWarning` naming the worst sample when it exceeds
    `limit`. For a `RecordedTrack` the default times are its samples, where
    its natural spline's acceleration (piecewise linear in time) has its
    extremes. GPS noise of a few metres, interpolated exactly at 1 Hz, gives
    tens of m/s^2; a ship rarely exceeds 0.1 g.

    **Arguments:**

    - `track`: a `RecordedTrack`, any `AbstractMotion` (then give `times`), or
        a `VoyageLog` (its `recorded_track()` is checked).
    - `times`: times [s] to check at.
    - `limit`: plausibility limit [m/s^2], > 0; default 1 g (the track's
        `earth.g`).

    **Returns:** the acceleration magnitudes at `times` [m/s^2] (NumPy).
    """
    places = None
    if isinstance(track, VoyageLog):
        places = track.places
        track = track.recorded_track()
    if not isinstance(track, AbstractMotion):
        raise ValueError(f"`track` must be a motion or a VoyageLog, got {track!r}.")
    if times is None:
        if not isinstance(track, RecordedTrack):
            raise ValueError(
                "`times` is needed for a motion that is not a RecordedTrack."
            )
        times = track.times
    times = _host("times", times)
    limit = (
        float(track.earth.g)
        if limit is None
        else _positive_scalar("limit", limit, "m/s^2")
    )
    acc = np.asarray(_kinematics_at(track, jnp.asarray(times)))[:, 1]
    mag = np.linalg.norm(acc, axis=1)
    over = mag > limit
    if over.any():
        i = int(np.argmax(mag))
        where = (
            f" ({places[i]})" if places is not None and len(places) == len(mag) else ""
        )
        warnings.warn(
            f"the track implies an Earth-relative acceleration of {mag[i]:.3g} m/s^2 "
            f"at t = {times[i]:.6g} s{where}, above the plausibility limit of "
            f"{limit:.3g} m/s^2 ({int(over.sum())} of {len(mag)} samples exceed it; "
            f"rms {np.sqrt(np.mean(mag**2)):.3g} m/s^2). Exact interpolation of "
            "noisy fixes differentiates their noise: use `SmoothedTrack`.",
            ImplausibleAccelerationWarning,
            stacklevel=2,
        )
    return mag


__all__ = [
    "ImplausibleAccelerationWarning",
    "check_acceleration",
    "earth_relative_kinematics",
]
