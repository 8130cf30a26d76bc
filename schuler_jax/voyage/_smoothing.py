"""Noise-aware reconstruction of a carrier motion from noisy GPS fixes.

A GPS position carries metres of noise; the second derivative of an exact
interpolant (`RecordedTrack`) turns it into accelerations of many m/s^2. Here
the fixes are instead explained by a kinematic model with white jerk (the
"constant-acceleration" model of tracking, an integrated Wiener process of
order 2) on a local plane, and a Rauch-Tung-Striebel smoother gives the
posterior mean of position, velocity and acceleration at every fix:

- Plane: azimuthal-equidistant coordinates (East, North) about the first fix
  on the sphere of radius `Earth.R` (the inverse of the exponential map that
  `Course` uses), and Up = the height. Each axis is $x$, $\\dot x$, $\\ddot x$
  with $\\dddot x$ white of two-sided spectral density $q$ [m^2/s^5] (one $q$
  for East and North, another for Up).
- Measurements: positions with per-axis standard deviation `sigma` [m], or
  $\\sigma = \\mathrm{HDOP}\\cdot\\mathrm{UERE}/\\sqrt 2$ per fix (HDOP times the
  user-equivalent range error is the horizontal rms radial error, shared by
  two axes); speed and course over ground, where logged, as a velocity
  measurement with covariance $\\sigma_s^2 I + (s\\sigma_c)^2 w w^T$ ($w$ the
  cross-track unit vector), turned into the plane's axes by the map's
  differential.
- $q$ is either given, or chosen by maximum likelihood: the Kalman filter's
  innovation log-likelihood over a logarithmic grid, refined by a parabola
  through the best three points.

Between fixes the motion is the quintic Hermite interpolant of the smoothed
$x$, $\\dot x$, $\\ddot x$: for the white-jerk model this is exactly the posterior
mean between the fixes (the mean of the process given the states at both
ends is that quintic), and it is C^2, so the acceleration is continuous. The
plane is mapped back onto the sphere exactly, so velocity and acceleration
are exact derivatives of the position.

The reported uncertainty of the acceleration is the error the smoother makes
given the true track: the exact covariance of its response to the stated
measurement noise, plus the square of its smoothing bias $(S - I)x$ (S the
smoother as a linear map), estimated on the "twiced" track $x = (2 - S)\\hat x$
(zero on a straight leg, largest where a turn starts). On 12 noise
realisations of the shipped example voyage, 92-97 % of the true
accelerations lie within 2 sigma of the estimate from positions alone, 94-98 %
with speed and course. The Bayesian posterior covariance of the white-jerk model is also
kept, but it is not a calibrated error bar for a ship: it includes the prior's
acceleration wander at the smoother's cut-off frequency, which for a
Butterworth-like order-6 smoother is 5 times the noise variance, so for smooth
tracks it is ~2.4 times too wide.

The arrays are computed once, on the host, when the motion is built, by
the estimation (`_checked_fixes`, `_horizontal_problem`, `_smooth_fixes`);
the motion itself, `SmoothedTrack`, is the thin result: an equinox Module of
those arrays whose evaluation jits, vmaps and differentiates like any other.

??? cite "References"

    H. E. Rauch, F. Tung, C. T. Striebel (1965), Maximum likelihood estimates
    of linear dynamic systems, AIAA J. 3(8). Y. Bar-Shalom, X. R. Li,
    T. Kirubarajan (2001), Estimation with Applications to Tracking and
    Navigation, sec. 6.2 (white-jerk model) and 5.2 (likelihood).
"""

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._custom_types import Array, ScalarLike, Vector3
from .._frames import east_north, exp_map, geocentric_unit, latlon, rot_z
from .._x64 import ensure_x64
from ..carrier import AbstractEarthFixedMotion, AbstractMotion, Earth, default_earth
from ._host_checks import _host, _in_range, _positive_scalar
from ._white_jerk import (
    DEFAULT_JERK_GRID,
    _horizontal_observation,
    _Problem,
    _smooth,
    _smoothed_axes,
)

# --------------------------------------------------------------------------
# The plane about the first fix
# --------------------------------------------------------------------------


def _origin_axes(lat0, lon0):
    """Unit radial, East and North vectors at the first fix [rad], Earth-fixed."""
    n0 = geocentric_unit(lat0, lon0)
    e0, u0 = east_north(lon0, lat0)
    return n0, e0, u0


def _log_map(n0, e0, u0, n, radius):
    """Azimuthal-equidistant (East, North) [m] of the unit vector `n` about
    `n0`: the inverse of `exp_map` (arc length along the great circle)."""
    c = jnp.dot(n, n0)
    s_vec = n - c * n0
    s2 = jnp.sum(s_vec**2)
    s = jnp.sqrt(jnp.where(s2 > 0, s2, 1.0))
    scale = jnp.where(s2 > 0, radius * jnp.arctan2(s, c) / s, radius)
    return scale * jnp.stack([s_vec @ e0, s_vec @ u0])


def _to_plane(lat, lon, lat0, lon0, radius):
    """Plane coordinates [m] of fixes lat/lon [rad], and for each the 2x2
    Jacobian from local (East, North) displacements to plane ones."""
    n0, e0, u0 = _origin_axes(lat0, lon0)

    def one(la, lo):
        n = geocentric_unit(la, lo)
        east, north = east_north(lo, la)
        f = lambda v: _log_map(n0, e0, u0, v, radius)
        xy, de = jax.jvp(f, (n,), (east / radius,))
        _, dn = jax.jvp(f, (n,), (north / radius,))
        return xy, jnp.stack([de, dn], axis=1)

    xy, jac = jax.vmap(one)(jnp.asarray(lat), jnp.asarray(lon))
    return np.asarray(xy), np.asarray(jac)


# --------------------------------------------------------------------------
# The estimation: checked fixes -> smoothed states and their error model
# --------------------------------------------------------------------------


class _Fixes(NamedTuple):
    """The fixes and their noise, checked on the host (NumPy), in the units of
    the arguments ([s], [deg], [m], [m/s]); `sigma` and `height_sigma` one
    per fix [m], `grid` sorted [m^2/s^5]."""

    times: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    height: np.ndarray | None
    speed: np.ndarray | None
    course: np.ndarray | None
    sigma: np.ndarray
    height_sigma: np.ndarray
    speed_sigma: float
    course_sigma: float
    jerk_psd: float | None
    vertical_jerk_psd: float | None
    grid: np.ndarray


def _checked_fixes(
    times,
    lat,
    lon,
    height=None,
    speed=None,
    course=None,
    *,
    sigma=None,
    hdop=None,
    uere: float = 4.0,
    height_sigma=None,
    speed_sigma: float = 0.1,
    course_sigma: float = 1.0,
    jerk_psd: float | None = None,
    vertical_jerk_psd: float | None = None,
    jerk_grid=None,
) -> _Fixes:
    """The fixes and the noise options of `SmoothedTrack` (its arguments, with
    its defaults), checked in the order they are listed (the first bad one
    raises `ValueError` naming it and its first bad index)."""
    times = _host("times", times)
    if times.ndim != 1 or times.shape[0] < 3:
        raise ValueError(f"`times` must be 1-d with >= 3 fixes, got {times.shape}.")
    K = times.shape[0]
    _in_range("times", times, lambda a: np.ones_like(a, bool), "real [s]")
    if not np.all(np.diff(times) > 0):
        i = int(np.argmax(np.diff(times) <= 0)) + 1
        raise ValueError(
            f"`times` must be strictly increasing; times[{i}] = {times[i]!r} "
            f"follows {times[i - 1]!r}."
        )
    lat = _in_range(
        "lat",
        _host("lat", lat, (K,)),
        lambda a: np.abs(a) <= 90,
        "in [-90, 90] deg",
    )
    lon = _in_range("lon", _host("lon", lon, (K,)), np.isfinite, "real [deg]")
    height = _host("height", height, (K,), allow_none=True)
    if height is not None:
        _in_range("height", height, np.isfinite, "real [m]")
    speed = _host("speed", speed, (K,), allow_none=True)
    course = _host("course", course, (K,), allow_none=True)
    if (speed is None) != (course is None):
        raise ValueError("`speed` and `course` go together: give both or neither.")
    if speed is not None:
        _in_range("speed", speed, lambda a: a >= 0, ">= 0 m/s")
        _in_range("course", course, np.isfinite, "real [deg]")
    if sigma is None:
        if hdop is None:
            raise ValueError(
                "`sigma` (position noise per axis [m]) is needed when there is "
                "no `hdop` to derive it from."
            )
        hdop = _in_range("hdop", _host("hdop", hdop, (K,)), lambda a: a > 0, "> 0")
        sig = hdop * _positive_scalar("uere", uere, "m") / math.sqrt(2.0)
    else:
        sig = np.broadcast_to(_host("sigma", sigma), (K,)).astype(np.float64)
        _in_range("sigma", sig, lambda a: a > 0, "> 0 m")
    if height_sigma is None:
        hsig = 2.0 * sig
    else:
        hsig = np.broadcast_to(_host("height_sigma", height_sigma), (K,))
        _in_range("height_sigma", hsig, lambda a: a > 0, "> 0 m")
    speed_sigma = _positive_scalar("speed_sigma", speed_sigma, "m/s")
    course_sigma = _positive_scalar("course_sigma", course_sigma, "deg")
    for name, q in (
        ("jerk_psd", jerk_psd),
        ("vertical_jerk_psd", vertical_jerk_psd),
    ):
        if q is not None:
            _positive_scalar(name, q, "m^2/s^5")
    grid = DEFAULT_JERK_GRID if jerk_grid is None else _host("jerk_grid", jerk_grid)
    if grid.ndim != 1 or grid.shape[0] < 3:
        raise ValueError(f"`jerk_grid` must be 1-d with >= 3 values, got {grid.shape}.")
    _in_range("jerk_grid", grid, lambda a: a > 0, "> 0 m^2/s^5")
    return _Fixes(
        times,
        lat,
        lon,
        height,
        speed,
        course,
        sig,
        hsig,
        speed_sigma,
        course_sigma,
        jerk_psd,
        vertical_jerk_psd,
        np.sort(grid),
    )


def _horizontal_problem(fixes: _Fixes, xy, jac, use_velocity: bool) -> _Problem:
    """The horizontal axes' measurements: plane positions (E, N) with
    covariance `sigma`^2 I, and, with `use_velocity` and a logged speed and
    course, the velocity they give, turned into the plane's axes by the map's
    differential `jac` (module docstring). State (E, vE, aE, N, vN, aN)."""
    K = fixes.times.shape[0]
    H = _horizontal_observation(2)
    z = xy
    R = fixes.sigma[:, None, None] ** 2 * np.eye(2)
    if fixes.speed is not None and use_velocity:
        assert fixes.course is not None  # given together with `speed` (checked)
        speed = fixes.speed
        c = np.deg2rad(fixes.course)
        along = np.stack([np.sin(c), np.cos(c)], axis=1)
        cross = np.stack([np.cos(c), -np.sin(c)], axis=1)
        s_cross = speed * np.deg2rad(fixes.course_sigma)
        Rv = fixes.speed_sigma**2 * np.eye(2) + s_cross[:, None, None] ** 2 * (
            cross[:, :, None] * cross[:, None, :]
        )
        v_plane = np.einsum("kij,kj->ki", jac, speed[:, None] * along)
        Rv = jac @ Rv @ jac.transpose(0, 2, 1)
        H = _horizontal_observation(4)
        z = np.concatenate([z, v_plane], axis=1)
        Rfull = np.zeros((K, 4, 4))
        Rfull[:, :2, :2], Rfull[:, 2:, 2:] = R, Rv
        R = Rfull
    return _Problem(fixes.times, z, R, H, 2)


def _smooth_fixes(
    times,
    lat,
    lon,
    height=None,
    speed=None,
    course=None,
    *,
    use_velocity: bool = True,
    earth: Earth | None = None,
    **noise,
) -> dict:
    """The smoother's estimation (module docstring; the arguments of
    `SmoothedTrack`, `noise` those that `_checked_fixes` checks): the fixes on
    the plane about the first one, the horizontal axes and the height smoothed
    apart (each with its jerk density, given or of maximum likelihood), and
    the error model of the result.

    **Returns:** the fields of the `SmoothedTrack`, by name.
    """
    ensure_x64()
    fixes = _checked_fixes(times, lat, lon, height, speed, course, **noise)
    earth = default_earth(earth)
    times, height, grid = fixes.times, fixes.height, fixes.grid
    K = times.shape[0]
    lat_r = np.deg2rad(fixes.lat)
    lon_r = np.deg2rad(np.unwrap(fixes.lon, period=360.0))
    xy, jac = _to_plane(lat_r, lon_r, lat_r[0], lon_r[0], float(earth.R))
    horizontal = _horizontal_problem(fixes, xy, jac, use_velocity)
    qh, xh, Ph, Snh, bh = _smoothed_axes(horizontal, fixes.jerk_psd, grid, "horizontal")

    # Rows: plane East, North, Up; columns: position, velocity, acceleration.
    states = np.zeros((K, 3, 3))
    states[:, 0, :], states[:, 1, :] = xh[:, 0:3], xh[:, 3:6]
    bias = np.zeros((K, 3, 3))
    bias[:, 0, :], bias[:, 1, :] = bh[:, 0:3], bh[:, 3:6]
    Rv_height = None
    acc_sd = np.zeros((K, 3))
    post_sd = np.zeros((K, 3))
    for axis, j in ((0, 2), (1, 5)):
        acc_sd[:, axis] = np.sqrt(Snh[:, j, j] + bh[:, j] ** 2)
        post_sd[:, axis] = np.sqrt(Ph[:, j, j])
    qv = 0.0
    if height is not None:
        vertical = _Problem(
            times,
            height[:, None],
            fixes.height_sigma[:, None, None] ** 2,
            np.eye(1, 3),
            1,
        )
        qv, xv, Pv, Snv, bv = _smoothed_axes(
            vertical, fixes.vertical_jerk_psd, grid, "vertical"
        )
        states[:, 2, :] = xv
        bias[:, 2, :] = bv
        Rv_height = vertical.R
        acc_sd[:, 2] = np.sqrt(Snv[:, 2, 2] + bv[:, 2] ** 2)
        post_sd[:, 2] = np.sqrt(Pv[:, 2, 2])

    return dict(
        times=jnp.asarray(times),
        states=jnp.asarray(states),
        origin=jnp.asarray([lat_r[0], lon_r[0]]),
        jerk_psd=jnp.asarray([qh, qv]),
        acceleration_sigma=jnp.asarray(acc_sd),
        posterior_acceleration_sigma=jnp.asarray(post_sd),
        state_bias=jnp.asarray(bias),
        horizontal_noise_cov=jnp.asarray(horizontal.R),
        vertical_noise_cov=None if Rv_height is None else jnp.asarray(Rv_height),
        earth=earth,
    )


# --------------------------------------------------------------------------
# The motion
# --------------------------------------------------------------------------


def _hermite(times, states, t):
    """Quintic Hermite interpolant of states (K, axes, 3) = value, first and
    second derivative at `times`, at time `t`; beyond the ends, the end
    state's quadratic (constant acceleration), so the result is C^2 for all t."""
    i = jnp.clip(jnp.searchsorted(times, t, side="right") - 1, 0, times.shape[0] - 2)
    h = times[i + 1] - times[i]
    s = (t - times[i]) / h
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    x0, v0, a0 = states[i, :, 0], states[i, :, 1], states[i, :, 2]
    x1, v1, a1 = states[i + 1, :, 0], states[i + 1, :, 1], states[i + 1, :, 2]
    inner = (
        (1 - 10 * s3 + 15 * s4 - 6 * s5) * x0
        + (s - 6 * s3 + 8 * s4 - 3 * s5) * h * v0
        + 0.5 * (s2 - 3 * s3 + 3 * s4 - s5) * h * h * a0
        + (10 * s3 - 15 * s4 + 6 * s5) * x1
        + (-4 * s3 + 7 * s4 - 3 * s5) * h * v1
        + 0.5 * (s3 - 2 * s4 + s5) * h * h * a1
    )
    first, last = states[0], states[-1]
    d0, d1 = t - times[0], t - times[-1]
    before = first[:, 0] + first[:, 1] * d0 + 0.5 * first[:, 2] * d0 * d0
    after = last[:, 0] + last[:, 1] * d1 + 0.5 * last[:, 2] * d1 * d1
    return jnp.where(t < times[0], before, jnp.where(t > times[-1], after, inner))


class SmoothedTrack(AbstractEarthFixedMotion):
    """A carrier reconstructed from noisy GPS fixes by a Rauch-Tung-Striebel
    smoother with a white-jerk model (see the module docstring for the
    model, the plane and the noise). The motion is C^2: between fixes, the
    quintic Hermite interpolant of the smoothed position, velocity and
    acceleration (exactly the model's posterior mean there), mapped onto the
    sphere; beyond the ends, constant acceleration.

    **Arguments:**

    - `times`: strictly increasing fix times [s] (at least 3).
    - `lat`, `lon`: fixes [deg] (lat in [-90, 90]; lon unwrapped internally).
    - `height`: heights above the sphere [m], or None (surface motion, Up = 0).
    - `speed`, `course`: speed [m/s] (>= 0) and course over ground [deg,
        clockwise from North] at the fixes, both or neither; used as
        measurements if `use_velocity`.

    Keyword-only, the options of the estimation:

    - `sigma`: position noise per horizontal axis [m], > 0, a scalar or one
        per fix; if None, $\\mathrm{hdop}\\cdot\\mathrm{uere}/\\sqrt 2$.
    - `hdop`: horizontal dilution of precision per fix [-] (used if `sigma`
        is None).
    - `uere`: user-equivalent range error [m] (default 4 m, a single-frequency
        receiver).
    - `height_sigma`: height noise [m], scalar or per fix; default twice the
        horizontal `sigma` (GPS heights are 1.5-2 times worse).
    - `speed_sigma` [m/s] (default 0.1), `course_sigma` [deg] (default 1):
        noise of the logged speed and course.
    - `use_velocity`: use logged speed and course (default True).
    - `jerk_psd`: horizontal white-jerk spectral density [m^2/s^5]; None
        chooses it by maximum likelihood on `jerk_grid`.
    - `vertical_jerk_psd`: the same for the height (None: maximum likelihood).
    - `jerk_grid`: candidate densities [m^2/s^5] (default
        `DEFAULT_JERK_GRID`, 1e-10 to 1, 4 per decade).
    - `earth`: the `Earth` (its radius sets the sphere).

    **Fields** (besides the interpolation data): `jerk_psd` (horizontal,
    vertical) [m^2/s^5] as used; `acceleration_sigma` (K, 3), the 1-sigma
    error of the smoothed East, North, Up acceleration at the fixes [m/s^2]
    (noise response and estimated smoothing bias, added in quadrature); and
    `posterior_acceleration_sigma` (K, 3), the white-jerk model's posterior
    standard deviation (wider; see the module docstring); `state_bias`
    (K, 3, 3), the estimated smoothing bias (estimate minus truth) of the
    plane East, North, Up (rows) position, velocity, acceleration (columns)
    [m, m/s, m/s^2], the "twiced" plug-in that `acceleration_sigma` adds in
    quadrature; `horizontal_noise_cov` (K, m, m) and `vertical_noise_cov`
    (K, 1, 1) or None, the measurement noise covariances the smoother used
    (plane positions [m^2], then velocities [m^2/s^2] where speed and course
    were used, m = 4; else m = 2), from which `noise_samples` draws.

    Build it outside `jit`: the estimation (`_smooth_fixes`, this module)
    smooths concrete data once, on the host; the track holds only its
    result, and evaluates anywhere.
    """

    times: Array
    states: Array
    origin: Array
    jerk_psd: Array
    acceleration_sigma: Array
    posterior_acceleration_sigma: Array
    state_bias: Array
    horizontal_noise_cov: Array
    vertical_noise_cov: Array | None
    earth: Earth

    def __init__(
        self, times, lat, lon, height=None, speed=None, course=None, **options
    ):
        # The estimation is a function of its own (`_smooth_fixes`, with the
        # keyword arguments listed above); the track keeps its result.
        fit = _smooth_fixes(times, lat, lon, height, speed, course, **options)
        for name, value in fit.items():
            setattr(self, name, value)

    @classmethod
    def from_log(cls, log, **kwargs) -> "SmoothedTrack":
        """Smooth a `VoyageLog`: its times, fixes, height, speed, course and
        HDOP, with the keyword arguments of `SmoothedTrack` (e.g. `sigma`,
        `uere`, `use_velocity`, `jerk_psd`, `earth`)."""
        return cls(
            log.times,
            log.lat,
            log.lon,
            log.height,
            log.speed,
            log.course,
            **({"hdop": log.hdop} | kwargs),
        )

    def noise_samples(self, n: int, *, seed: int = 0) -> np.ndarray:
        """Draws of the smoother's response to fresh measurement noise: the
        noise part of its error, with its correlation over time.

        The smoother is linear in the measurements (at the jerk densities it
        used), so its error given the true track is the smoothing bias
        (`state_bias`) plus its response $S\\varepsilon$ to the noise
        $\\varepsilon$. Each draw smooths one realisation of
        $\\varepsilon \\sim N(0, R_k)$ (the `horizontal_noise_cov` and
        `vertical_noise_cov` it used) with the same gains: a sample of exactly
        the process whose variance is the noise part of `acceleration_sigma`
        (and of the position and velocity errors). Host-side NumPy, about
        a second for 100 draws of 1000 fixes.

        **Arguments:**

        - `n`: number of draws (>= 1).
        - `seed`: seed (>= 0) of NumPy's generators, one per channel (draws are
            reproducible, and the first draws do not depend on `n`).

        **Returns:** (n, K, 3, 3) plane East, North, Up (axis 2) position,
        velocity, acceleration (axis 3) errors at the fixes [m, m/s, m/s^2],
        to be added to `states` (`perturbed`).
        """
        for name, value, low in (("n", n, 1), ("seed", seed, 0)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(
                    f"`{name}` must be an integer >= {low}, got {value!r}."
                )
            if value < low:
                raise ValueError(
                    f"`{name}` must be an integer >= {low}, got {value!r}."
                )
        times = np.asarray(self.times)
        K = times.shape[0]
        q_h, q_v = (float(q) for q in np.asarray(self.jerk_psd))
        axes: list[tuple[np.ndarray, float, tuple[int, ...]]] = [
            (np.asarray(self.horizontal_noise_cov), q_h, (0, 1))
        ]
        if self.vertical_noise_cov is not None:
            axes.append((np.asarray(self.vertical_noise_cov), q_v, (2,)))
        out = np.zeros((n, K, 3, 3))
        for R, q, rows in axes:
            m = R.shape[1]
            H = _horizontal_observation(m) if len(rows) == 2 else np.eye(1, 3)
            pb = _Problem(times, np.zeros((K, m)), R, H, len(rows))
            L = np.linalg.cholesky(R)
            # One stream per channel, drawn draw by draw (n, K, m): the first
            # draws do not depend on n.
            rng = np.random.default_rng([seed, len(rows)])
            eps = np.moveaxis(rng.standard_normal((n, K, m)), 0, 2)
            z = np.einsum("kij,kjb->kib", L, eps)
            xs, _, _ = _smooth(pb, q, z=z, noise=False)  # all draws at once
            for i, row in enumerate(rows):
                out[:, :, row, :] = np.moveaxis(xs[:, 3 * i : 3 * i + 3], 2, 0)
        return out

    def perturbed(self, delta) -> "SmoothedTrack":
        """The same track with its smoothed states moved by `delta` (K, 3, 3)
        [m, m/s, m/s^2] (plane East, North, Up rows; position, velocity,
        acceleration columns, as `noise_samples` and `state_bias`), still
        C^2 between the fixes. Traceable: `jax.vmap` it over a batch of
        `delta` to simulate an ensemble of tracks in one computation."""
        delta = jnp.asarray(delta, dtype=float)
        if delta.shape != self.states.shape:
            raise ValueError(
                f"`delta` must have shape {self.states.shape}, got {delta.shape}."
            )
        return eqx.tree_at(lambda m: m.states, self, self.states + delta)

    def plane_states(self, motion: AbstractMotion) -> Array:
        """Another motion's states on this track's plane at its fixes: East,
        North, Up (rows) position, velocity, acceleration (columns) [m, m/s,
        m/s^2], exact derivatives of its Earth-fixed position mapped by the
        inverse of the map this track uses (origin the first fix, this track's
        `Earth`).

        With `perturbed(plane_states(motion) - states)` the same interpolant
        runs through another motion's exact states, e.g. the known truth of a
        synthetic voyage: its quintic Hermite pieces follow a smooth motion
        to $O(h^6)$ between fixes $h$ apart. Built under `jax.jit`.
        """
        if not isinstance(motion, AbstractMotion):
            raise ValueError(f"`motion` must be an AbstractMotion, got {motion!r}.")
        return _plane_states(self, motion)

    def local_states(self, t: ScalarLike) -> Array:
        """Plane East, North, Up (rows) position, velocity, acceleration
        (columns) at `t` [m, m/s, m/s^2]: the interpolant's exact derivatives."""
        t = jnp.asarray(t, dtype=float)
        f = lambda s: _hermite(self.times, self.states, s)
        g = lambda s: jax.jvp(f, (s,), (jnp.ones_like(s),))
        (x, v), (_, a) = jax.jvp(g, (t,), (jnp.ones_like(t),))
        return jnp.stack([x, v, a], axis=1)

    def _geo(self, q):
        n0, e0, u0 = _origin_axes(self.origin[0], self.origin[1])
        R = self.earth.R
        return (R + q[2]) * exp_map(n0, q[0] * e0 + q[1] * u0, R)

    def _fixed(self, t):
        """Earth-fixed $p$, $\\dot p$, $\\ddot p$ [m, m/s, m/s^2]: the plane
        interpolant mapped onto the sphere, differentiated exactly."""
        t = jnp.asarray(t, dtype=float)
        pos = lambda s: self._geo(_hermite(self.times, self.states, s))
        vel = lambda s: jax.jvp(pos, (s,), (jnp.ones_like(s),))
        (p, pd), (_, pdd) = jax.jvp(vel, (t,), (jnp.ones_like(t),))
        return p, pd, pdd

    def forward(self, t: ScalarLike) -> Vector3:
        # Along the Earth-relative velocity; North when (nearly) at rest.
        t = jnp.asarray(t, dtype=float)
        p, pd, _ = self._fixed(t)
        lat, lon = latlon(p)
        east, north = east_north(lon, lat)
        ve, vn = pd @ east, pd @ north
        sp2 = ve**2 + vn**2
        moving = sp2 > 1e-30
        sp = jnp.sqrt(jnp.where(moving, sp2, 1.0))
        f = (
            jnp.where(moving, ve / sp, 0.0) * east
            + jnp.where(moving, vn / sp, 1.0) * north
        )
        return rot_z(self.earth.Omega * t, f)

    def breakpoints(self) -> Array:
        """The fixes [s]: the quintic Hermite pieces meet with a continuous
        acceleration, and a jump of the jerk at every fix."""
        return self.times


@jax.jit
def _plane_states(track: SmoothedTrack, motion: AbstractMotion) -> Array:
    n0, e0, u0 = _origin_axes(track.origin[0], track.origin[1])
    R, Omega = track.earth.R, track.earth.Omega

    def plane(t):
        p = rot_z(-Omega * t, motion.position(t))  # Earth-fixed
        r = jnp.linalg.norm(p)
        return jnp.concatenate([_log_map(n0, e0, u0, p / r, R), (r - R)[None]])

    def states(t):
        first = lambda s: jax.jvp(plane, (s,), (jnp.ones_like(s),))
        (x, v), (_, a) = jax.jvp(first, (t,), (jnp.ones_like(t),))
        return jnp.stack([x, v, a], axis=1)

    return jax.vmap(states)(track.times)


__all__ = ["SmoothedTrack"]
