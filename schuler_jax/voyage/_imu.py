"""Accelerometer replay: a logged specific force drives the models directly.

An accelerometer measures the specific force, the non-gravitational part of
the inertial acceleration,
$$f = \\ddot R - g(R), \\qquad g(R) = -\\mu R/|R|^3,\\ \\mu = gR_E^2$$
(mass attraction of the `Earth` model, no centrifugal part: $\\ddot R$ is
inertial). So an accelerometer at rest on the Earth reads about $+g$ Up (the
support pushes it up), and a free-falling one reads 0. The replay inverts
this: $\\ddot R = f + g(R)$, with $R$ from a track. It is the suspension
point's acceleration, the forcing of Magnus (1966) eq. (17) and eq. (8),
measured rather than differentiated from positions; the velocity term of (17)
and the frame come from the track's position and velocity.

**Axes and the two references** (physics.md 1c). Level axes are ENU (East,
North, Up), body axes FLU (forward, left, up), everywhere in schuler-jax.
"Up" is one of two verticals:

- `reference="model"`: the model's geocentric vertical $n = R/|R|$ (what
  `specific_force` returns and the model's equations hold). At rest the
  specific force then has a horizontal part, North,
  $\\Omega^2 |R| \\sin\\phi\\cos\\phi$ (0.0136 m/s^2 at 63 deg): gravitation
  on the model's sphere plus the centrifugal term.
- `reference="plumb"`: the plumb line, the direction of the effective
  gravity $g(R) - \\Omega\\times(\\Omega\\times R)$ on the model's sphere,
  turned from $n$ by $\\delta$ about East, $\\tan\\delta = \\Omega^2|R|
  \\sin\\phi\\cos\\phi/(\\mu/|R|^2 - \\Omega^2|R|\\cos^2\\phi)$ (1.4 mrad at
  63 deg). A real IMU is levelled to it (its attitude comes from an AHRS or
  an EKF that finds the vertical from gravity), so at rest it reads
  $(0, 0, |f|)$. This is the default for logs: `SpecificForceReplay` turns
  such a log into the model's axes once, by $\\delta$ at the track's position;
  taken as model axes instead, a levelled IMU at rest would be a 1.4 mrad
  spurious tilt.
"""

import dataclasses
import datetime as dt
import os
import re
from collections.abc import Mapping

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from scipy.interpolate import make_interp_spline

from .._constants import G_STANDARD
from .._custom_types import Array, ScalarLike, Vector3
from .._frames import east_north, latlon
from .._x64 import ensure_x64
from ..carrier import AbstractMotion, Earth
from ._logs import LogFormatError, _check_times, _read_table, _seconds

# Standard gravity (CGPM 1901), for logs in units of g.
_FORCE_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "g": G_STANDARD}
_LEVEL = ("f_east", "f_north", "f_up")
_BODY = ("f_forward", "f_left", "f_up")
_ATTITUDE = ("roll", "pitch", "yaw")
REFERENCES = ("plumb", "model")


def _check_reference(reference) -> str:
    if reference not in REFERENCES:
        raise ValueError(
            f"`reference` must be 'plumb' (a real IMU levelled to the plumb line) "
            f"or 'model' (the model's geocentric axes), got {reference!r}."
        )
    return reference


def _plumb_angle(r, earth):
    """(cos, sin) of the plumb line's deflection from the geocentric vertical
    at position `r` [m] (North positive, turned about East): the effective
    gravity $g(R) - \\Omega\\times(\\Omega\\times R)$ on the model's sphere."""
    dist = jnp.linalg.norm(r)
    sin_lat = r[2] / dist
    cos_lat = jnp.hypot(r[0], r[1]) / dist
    centrifugal = earth.Omega**2 * dist
    north = centrifugal * sin_lat * cos_lat
    up = earth.mu / dist**2 - centrifugal * cos_lat**2
    norm = jnp.hypot(north, up)
    return up / norm, north / norm


def _turn(f, cos_d, sin_d, sign):
    """Level-axes force turned about East: plumb -> model axes (`sign` +1) or
    model -> plumb (-1)."""
    s = sign * sin_d
    return jnp.stack([f[0], cos_d * f[1] + s * f[2], -s * f[1] + cos_d * f[2]])


def body_to_level(attitude) -> np.ndarray:
    """Rotation matrices from body axes FLU (forward, left, up) to level axes
    ENU (East, North, Up).

    Attitude angles, applied yaw, then pitch, then roll (intrinsic z-y-x):
    `yaw` is the heading, clockwise from North; `pitch` is positive bow-down
    (right-handed about the left axis, as `Pitch`); `roll` is positive
    port-up (right-handed about the forward axis, as `Roll`). At zero angles
    forward is North, left is West, up is Up.

    **Arguments:**

    - `attitude`: (..., 3) roll, pitch, yaw [deg].

    **Returns:** (..., 3, 3) matrices C with $f_{level} = C f_{body}$.
    """
    a = np.deg2rad(np.asarray(attitude, dtype=np.float64))
    roll, pitch, yaw = a[..., 0], a[..., 1], a[..., 2]

    def mat(rows):
        return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)

    one, zero = np.ones_like(roll), np.zeros_like(roll)
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    # Heading: forward = sin(yaw) E + cos(yaw) N, left = -cos(yaw) E + sin(yaw) N.
    Cy = mat([[sy, -cy, zero], [cy, sy, zero], [zero, zero, one]])
    Cp = mat([[cp, zero, sp], [zero, one, zero], [-sp, zero, cp]])
    Cr = mat([[one, zero, zero], [zero, cr, -sr], [zero, sr, cr]])
    return Cy @ Cp @ Cr


@dataclasses.dataclass(frozen=True, eq=False)
class SpecificForceLog:
    """A logged specific force, as read by `read_specific_force` or
    `read_ulog`.

    **Fields:** `times` (K,) seconds from the first sample [s]; `force` (K, 3)
    [m/s^2] in the `frame`'s axes: "level" (ENU: East, North, Up) or "body"
    (FLU: forward, left, up); `attitude` (K, 3) roll, pitch, yaw [deg] for
    "body" (else None; see `body_to_level`); `reference`: which vertical the
    level axes' Up is, "plumb" (a levelled real IMU, the default) or "model"
    (the model's geocentric axes; see the module notes); `start` (UTC
    datetime or None); `source`; `places` (where each sample is).
    """

    times: np.ndarray
    force: np.ndarray
    frame: str = "level"
    attitude: np.ndarray | None = None
    start: dt.datetime | None = None
    source: str | None = None
    places: tuple[str, ...] | None = None
    reference: str = "plumb"

    def __post_init__(self):
        _check_reference(self.reference)

    def level_force(self) -> np.ndarray:
        """The specific force in level axes ENU [m/s^2], against the log's
        `reference` vertical."""
        if self.frame == "level":
            return np.asarray(self.force)
        return np.einsum("kij,kj->ki", body_to_level(self.attitude), self.force)


def read_specific_force(
    path,
    *,
    columns: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    max_gap: float | None = 10.0,
    delimiter: str = ",",
    reference: str | None = None,
) -> SpecificForceLog:
    """Read an accelerometer log of specific force from a CSV table.

    Header cells are `name [unit]`, as for `read_csv`: `time [s]` (or `unix`,
    `iso`), and either the level-frame columns `f_east`, `f_north`, `f_up`, or
    the body-frame columns `f_forward`, `f_left`, `f_up` with `roll`,
    `pitch`, `yaw` (see `body_to_level`). Force units `m/s^2` (default) or
    `g` (9.80665 m/s^2); angles `deg` (default) or `rad`. The sign convention
    is the accelerometer's: at rest, `f_up` is about +9.8 m/s^2.

    Level axes are against the plumb line unless the file says otherwise in
    a comment line `# reference: model` (or `plumb`) before the header, or
    `reference` is given (see the module notes: a real IMU's level is the
    plumb line's; `specific_force` gives the model's).

    **Arguments:** `path`; `columns` and `units` (field -> column name or
    unit, as `read_csv`); `max_gap` [s] (gaps in a specific force are not
    bridged by any uncertainty: 10 s by default); `delimiter`; `reference`:
    "plumb", "model", or None (the file's declaration, else "plumb").

    **Returns:** a `SpecificForceLog`.

    **Raises:** `LogFormatError` naming the line, as `read_csv`.
    """
    angle = {"deg": 1.0, "rad": 180.0 / np.pi}
    fields = {k: _FORCE_UNITS for k in (*_LEVEL, *_BODY)} | {
        k: angle for k in _ATTITUDE
    }
    values, times, tunit, places, source, _ = _read_table(
        path, fields, ("time", "f_up"), columns, units, delimiter
    )
    level = [k in values for k in _LEVEL[:2]]
    body = [k in values for k in (*_BODY[:2], *_ATTITUDE)]
    if all(level) and not any(body):
        frame, names, attitude = "level", _LEVEL, None
    elif all(body) and not any(level):
        frame, names = "body", _BODY
        attitude = np.stack([values[k] for k in _ATTITUDE], axis=1)
    else:
        raise LogFormatError(
            source,
            None,
            "need the columns f_east, f_north, f_up (level frame) or f_forward, "
            f"f_left, f_up, roll, pitch, yaw (body frame); found {sorted(values)}.",
        )
    declared = _declared_reference(path)
    if reference is None:
        reference = declared or "plumb"
    _check_reference(reference)
    force = np.stack([values[k] for k in names], axis=1)
    secs, start = _seconds(times, tunit, None)
    _check_times(secs, places, source, max_gap)
    for arr, what in ((force, "force"), (attitude, "attitude")):
        if arr is not None and not np.all(np.isfinite(arr)):
            i = int(np.argmax(~np.all(np.isfinite(arr), axis=1)))
            raise LogFormatError(source, places[i], f"non-finite {what}.")
    return SpecificForceLog(
        secs, force, frame, attitude, start, source, places, reference
    )


_DECLARATION = re.compile(r"#\s*reference\s*[:=]\s*(\w+)")


def _declared_reference(path) -> str | None:
    """The `# reference: ...` comment of a CSV log, or None."""
    with open(path, encoding="utf-8") as fh:
        for n, line in enumerate(fh, start=1):
            text = line.strip()
            if text and not text.startswith("#"):
                return None  # the header row: no declaration before it
            m = _DECLARATION.match(text)
            if m:
                if m[1] not in REFERENCES:
                    raise LogFormatError(
                        os.fspath(path),
                        f"line {n}",
                        f"reference {m[1]!r} is not 'plumb' or 'model': {text}",
                    )
                return m[1]
    return None


def _taylor_pieces(times, values, degree):
    """Taylor coefficients (K-1, degree+1, m), lowest power first, of the
    interpolating spline of `degree` on each interval [times[i], times[i+1]]
    (knots at the samples: one polynomial per interval)."""
    spline = make_interp_spline(times, values, k=degree)
    left = times[:-1]
    fact = 1.0
    coeffs = []
    for j in range(degree + 1):
        coeffs.append(spline(left, nu=j) / fact)
        fact *= j + 1
    return np.stack(coeffs, axis=1)


class SpecificForceReplay(AbstractMotion):
    """A carrier whose acceleration is a logged specific force, with position
    and velocity from a track.

    $\\ddot R(t) = C(t) f(t) + g(R)$, $g(R) = -\\mu R/|R|^3$, where $f$ is the
    logged specific force in level axes (ENU at the track's position $R(t)$,
    turned to inertial axes by $C(t)$) interpolated by a spline of `degree`
    through the samples, and $R$, $\\dot R$ are the track's. A log against
    the plumb line (`reference="plumb"`, the default: a real IMU) is turned
    into the model's geocentric axes by the plumb line's deflection at
    $R(t)$ (see the module notes), once, here. The acceleration is therefore NOT the derivative of the velocity:
    the log and the track are two measurements of the same motion; (17) takes
    its velocity term from the track and its acceleration term from the log.
    Beyond the log's ends the end polynomials extrapolate.

    **Arguments:**

    - `track`: an `AbstractMotion` (e.g. a `SmoothedTrack`) for position,
        velocity, the frame and `earth`.
    - `times`: sample times of the log on the track's time axis [s], strictly
        increasing (at least `degree + 1`; shift a log's own times by the
        offset between the two starts).
    - `force`: (K, 3) specific force [m/s^2], level axes (East, North, Up), or
        body axes (forward, left, up) if `attitude` is given.
    - `attitude`: (K, 3) roll, pitch, yaw [deg] (see `body_to_level`), or None.
    - `degree`: 1, 3 or 5: the interpolating spline (3: not-a-knot cubic).
    - `reference`: the vertical the level axes (or the attitude) are against:
        "plumb" (a real IMU, levelled to the plumb line) or "model" (the
        model's geocentric axes, as `specific_force` gives them).
    """

    track: AbstractMotion
    times: Array
    coeffs: Array
    reference: str = eqx.field(static=True)

    def __init__(
        self,
        track: AbstractMotion,
        times,
        force,
        attitude=None,
        degree=3,
        reference: str = "plumb",
    ):
        ensure_x64()
        self.reference = _check_reference(reference)
        if not isinstance(track, AbstractMotion):
            raise ValueError(f"`track` must be an AbstractMotion, got {track!r}.")
        if degree not in (1, 3, 5):
            raise ValueError(f"`degree` must be 1, 3 or 5, got {degree!r}.")
        times = np.asarray(times, dtype=np.float64)
        force = np.asarray(force, dtype=np.float64)
        if times.ndim != 1 or times.shape[0] < degree + 1:
            raise ValueError(
                f"`times` must be 1-d with >= {degree + 1} samples, got {times.shape}."
            )
        if not np.all(np.isfinite(times)) or not np.all(np.diff(times) > 0):
            raise ValueError("`times` must be finite and strictly increasing [s].")
        if force.shape != times.shape + (3,):
            raise ValueError(
                f"`force` must have shape {times.shape + (3,)}, got {force.shape}."
            )
        if not np.all(np.isfinite(force)):
            raise ValueError("`force` must be finite [m/s^2].")
        if attitude is not None:
            attitude = np.asarray(attitude, dtype=np.float64)
            if attitude.shape != force.shape or not np.all(np.isfinite(attitude)):
                raise ValueError(
                    f"`attitude` must be finite with shape {force.shape} (roll, "
                    f"pitch, yaw [deg]), got {attitude.shape}."
                )
            force = np.einsum("kij,kj->ki", body_to_level(attitude), force)
        self.track = track
        self.times = jnp.asarray(times)
        self.coeffs = jnp.asarray(_taylor_pieces(times, force, degree))

    @classmethod
    def from_log(
        cls, track: AbstractMotion, log: SpecificForceLog, time_offset=0.0, degree=3
    ) -> "SpecificForceReplay":
        """Replay a `SpecificForceLog` along `track`, against the log's
        `reference`; `time_offset` [s] is the log's first sample on the
        track's time axis (e.g. the difference of the two logs' `start`)."""
        return cls(
            track,
            log.times + float(time_offset),
            log.force,
            log.attitude,
            degree,
            reference=log.reference,
        )

    @property
    def earth(self) -> Earth:
        return self.track.earth

    def specific_force(self, t: ScalarLike) -> Array:
        """The logged specific force at `t`, interpolated, in the model's level
        axes ENU (geocentric Up) [m/s^2], as `specific_force` gives a motion's."""
        f = self._logged(t)
        if self.reference == "model":
            return f
        cos_d, sin_d = _plumb_angle(self.track.position(t), self.earth)
        return _turn(f, cos_d, sin_d, +1.0)

    def _logged(self, t: ScalarLike) -> Array:
        """The interpolated log, in its own axes."""
        t = jnp.asarray(t, dtype=float)
        i = jnp.clip(
            jnp.searchsorted(self.times, t, side="right") - 1,
            0,
            self.times.shape[0] - 2,
        )
        c = self.coeffs[i]
        x = t - self.times[i]
        out = c[-1]
        for j in range(c.shape[0] - 2, -1, -1):
            out = out * x + c[j]
        return out

    def position(self, t: ScalarLike) -> Vector3:
        return self.track.position(t)

    def velocity(self, t: ScalarLike) -> Vector3:
        return self.track.velocity(t)

    def acceleration(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        r = self.track.position(t)
        dist = jnp.linalg.norm(r)
        up = r / dist
        lat, lon = latlon(r)
        east, north = east_north(lon, lat)
        f = self.specific_force(t)
        gravity = -self.earth.mu / dist**2 * up
        return f[0] * east + f[1] * north + f[2] * up + gravity

    def forward(self, t: ScalarLike) -> Vector3:
        return self.track.forward(t)

    def breakpoints(self) -> Array:
        """The log's samples, where its spline's pieces meet, and the track's
        breakpoints (its velocity is the track's) [s]."""
        return jnp.concatenate([self.times, self.track.breakpoints()])

    def _psi_breakpoints(self) -> Array:
        # The frame follows the track's position alone: its intervals, not
        # the log's.
        return self.track._psi_breakpoints()


def _simulation_copy(
    replay: SpecificForceReplay, track: AbstractMotion, extra
) -> SpecificForceReplay:
    """The replay over `track`, with its log padded by samples at `extra` [s]
    (strictly increasing, after the last sample): the same motion up to the
    last sample, one shape for logs of different lengths (`replay` pads to
    length buckets). From the last sample on, the specific force stays at its
    last value: the padded span (up to the bucket's end, tens of seconds for
    a short log) is solved too, and the last piece's cubic extrapolated that
    far grows without bound (the PX4 sample flight's ran the solver out of
    steps)."""
    extra = np.asarray(extra, dtype=np.float64)
    times = np.asarray(replay.times)
    coeffs = np.asarray(replay.coeffs)
    # One piece per interval: the log's K - 1, then one from each of the
    # last sample and the extra ones but the last, holding the value at the
    # last sample (from the last piece, which starts at times[-2]).
    h = times[-1] - times[-2]
    held = np.zeros_like(coeffs[-1])
    held[0] = sum(coeffs[-1][k] * h**k for k in range(coeffs.shape[1]))
    new_t = np.concatenate([times, extra])
    new_c = np.concatenate(
        [coeffs, np.broadcast_to(held, (extra.shape[0],) + held.shape)]
    )
    return eqx.tree_at(
        lambda m: (m.track, m.times, m.coeffs),
        replay,
        (track, jnp.asarray(new_t), jnp.asarray(new_c)),
    )


def specific_force(
    motion: AbstractMotion, t: ScalarLike, reference: str = "model"
) -> Array:
    """The specific force an accelerometer at A would read, in level axes ENU
    [m/s^2]: $f = \\ddot R - g(R)$, $g = -\\mu R/|R|^3$.

    **Arguments:** `motion` (any `AbstractMotion`), `t` [s], `reference`:
    "model" (geocentric Up, the model's axes: at rest about
    $(0, \\Omega^2 R\\sin\\phi\\cos\\phi, g - \\Omega^2 R\\cos^2\\phi)$) or
    "plumb" (Up along the plumb line: what a levelled IMU reads, $(0, 0, |f|)$
    at rest). `SpecificForceReplay` with the same `reference` gives the
    motion's acceleration back.

    **Returns:** (3,) East, North, Up.
    """
    _check_reference(reference)
    t = jnp.asarray(t, dtype=float)
    r = motion.position(t)
    a = motion.acceleration(t)
    dist = jnp.linalg.norm(r)
    up = r / dist
    lat, lon = latlon(r)
    east, north = east_north(lon, lat)
    f = a + motion.earth.mu / dist**2 * up
    f = jnp.stack([f @ east, f @ north, f @ up])
    if reference == "model":
        return f
    cos_d, sin_d = _plumb_angle(r, motion.earth)
    return _turn(f, cos_d, sin_d, -1.0)


__all__ = [
    "SpecificForceLog",
    "SpecificForceReplay",
    "body_to_level",
    "read_specific_force",
    "specific_force",
]
