"""The white-jerk model of a carrier's position and its Rauch-Tung-Striebel
smoother (NumPy, on the host), with the innovation likelihood that chooses
the jerk density.

Each axis is $x$, $\\dot x$, $\\ddot x$ with $\\dddot x$ white of two-sided
spectral density $q$ [m^2/s^5] (the "constant-acceleration" model of
tracking, an integrated Wiener process of order 2); several independent axes
share one state (3 entries each). Measurements are linear in the state, $z_k
= H x_k + $ noise of covariance $R_k$. The smoother returns the posterior
mean and covariance at every measurement and, exactly, the covariance of its
response to the measurement noise alone. When $q$ is not given it is chosen
by maximum likelihood: the Kalman filter's innovation log-likelihood over a
logarithmic grid, refined by a parabola through the best three points.
`SmoothedTrack` (`_smoothing.py`) applies it to GPS fixes.

??? cite "References"

    H. E. Rauch, F. Tung, C. T. Striebel (1965), Maximum likelihood estimates
    of linear dynamic systems, AIAA J. 3(8). Y. Bar-Shalom, X. R. Li,
    T. Kirubarajan (2001), Estimation with Applications to Tracking and
    Navigation, sec. 6.2 (white-jerk model) and 5.2 (likelihood).
"""

import math
import warnings
from typing import NamedTuple

import numpy as np

from ._host_checks import _host, _in_range, _positive_scalar

# The default grid of jerk spectral densities [m^2/s^5] for the likelihood:
# 1e-10 (a steady ship) to 1 (violent manoeuvring), 4 points per decade.
DEFAULT_JERK_GRID = 10.0 ** np.arange(-10.0, 0.01, 0.25)
# Diffuse prior of the first state [m, m/s, m/s^2] per axis.
_PRIOR_SD = (1e3, 1e2, 10.0)


def _transition(dt):
    """State transition and unit-density process covariance of one axis over
    a step `dt` [s]: $x$, $\\dot x$, $\\ddot x$ with white $\\dddot x$."""
    F = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    Q = np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    return F, Q


class _Problem:
    """Measurements `z` (K, m) = `H` x + noise of covariance `R` (K, m, m) of a
    state of `axes` independent white-jerk axes (3 each)."""

    def __init__(self, times, z, R, H, axes):
        self.times, self.z, self.R, self.H, self.axes = times, z, R, H, axes
        n = 3 * axes
        self.P0 = np.diag(np.tile(np.square(_PRIOR_SD), axes))
        self.x0 = np.zeros(n)
        steps = [_transition(dt) for dt in np.diff(times)]
        eye = np.eye(axes)
        self.F = np.stack([np.eye(n)] + [np.kron(eye, F) for F, _ in steps])
        self.Q1 = np.stack([np.zeros((n, n))] + [np.kron(eye, Q) for _, Q in steps])


def _log_likelihood(pb: _Problem, qs):
    """Innovation log-likelihood of the filter for each jerk density in `qs`
    [m^2/s^5] (batched over the grid)."""
    G, n = len(qs), pb.F.shape[1]
    m = pb.H.shape[0]
    x = np.broadcast_to(pb.x0, (G, n)).copy()
    P = np.broadcast_to(pb.P0, (G, n, n)).copy()
    qs = np.asarray(qs)[:, None, None]
    H, HT = pb.H, pb.H.T
    ll = np.zeros(G)
    for k in range(len(pb.times)):
        if k:
            F = pb.F[k]
            x = x @ F.T
            P = F @ P @ F.T + qs * pb.Q1[k]
        nu = pb.z[k] - x @ HT
        S = H @ P @ HT + pb.R[k]
        L = np.linalg.cholesky(S)
        w = np.linalg.solve(L, nu[..., None])[..., 0]
        logdet = 2 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
        ll -= 0.5 * (np.sum(w * w, axis=1) + logdet + m * math.log(2 * math.pi))
        K = np.linalg.solve(S, H @ P).transpose(0, 2, 1)
        x = x + (K @ nu[..., None])[..., 0]
        IKH = np.eye(n) - K @ H
        P = IKH @ P @ IKH.transpose(0, 2, 1) + K @ pb.R[k] @ K.transpose(0, 2, 1)
    return ll


def _smooth(pb: _Problem, q, z=None, noise=True):
    """RTS smoother at jerk density `q` [m^2/s^5].

    Returns the smoothed states (K, n) (or (K, n, B) for measurements `z` of
    shape (K, m, B)), their posterior covariances and, if
    `noise`, the covariance of the smoothed states' response to the
    measurement noise alone (the smoother is linear in z: with filter error
    $e_k = (I - K_kH)F_k e_{k-1} + K_k v_k$ and smoothed error
    $s_k = (I - C_kF_{k+1})e_k + C_k s_{k+1}$, the cross-covariance
    $\\mathrm{Cov}(s_{k+1}, e_k) = B_{k+1}\\Phi_{k+1}\\Pi_k$ follows from
    $B_k = (I - C_kF_{k+1}) + C_kB_{k+1}\\Phi_{k+1}$, $\\Phi_k = (I - K_kH)F_k$).
    """
    z = pb.z if z is None else z
    K_n, n = len(pb.times), pb.F.shape[1]
    # z may be (K, m, B): B measurement sets at once (the gains do not depend
    # on z), as the states (K, n, B).
    batch = z.shape[2:]
    H, eye = pb.H, np.eye(n)
    xf, Pf = np.empty((K_n, n) + batch), np.empty((K_n, n, n))
    xp, Pp = np.empty((K_n, n) + batch), np.empty((K_n, n, n))
    Pi, gains = np.empty((K_n, n, n)), np.empty((K_n, n, H.shape[0]))
    P, Pi_prev = pb.P0, np.zeros((n, n))
    x = pb.x0.reshape((n,) + (1,) * len(batch)) + np.zeros(batch)
    for k in range(K_n):
        F = pb.F[k]
        if k:
            x = F @ x
            P = F @ P @ F.T + q * pb.Q1[k]
        xp[k], Pp[k] = x, P
        S = H @ P @ H.T + pb.R[k]
        K = np.linalg.solve(S, H @ P).T
        x = x + K @ (z[k] - H @ x)
        IKH = eye - K @ H
        KRK = K @ pb.R[k] @ K.T
        P = IKH @ P @ IKH.T + KRK
        # The prior mean is data-free, so the noise enters through K only.
        Pi[k] = IKH @ F @ Pi_prev @ F.T @ IKH.T + KRK
        Pi_prev = Pi[k]
        xf[k], Pf[k], gains[k] = x, P, K
    xs, Ps = xf.copy(), Pf.copy()
    Sn = np.empty_like(Pi)
    Sn[-1] = Pi[-1]
    B = eye
    for k in range(K_n - 2, -1, -1):
        F = pb.F[k + 1]
        C = np.linalg.solve(Pp[k + 1], F @ Pf[k]).T
        xs[k] = xf[k] + C @ (xs[k + 1] - xp[k + 1])
        Ps[k] = Pf[k] + C @ (Ps[k + 1] - Pp[k + 1]) @ C.T
        if noise:
            A = eye - C @ F
            Phi = (eye - gains[k + 1] @ H) @ F
            X = B @ Phi @ Pi[k]
            Sn[k] = A @ Pi[k] @ A.T + C @ Sn[k + 1] @ C.T + A @ X.T @ C.T + C @ X @ A.T
            B = A + C @ B @ Phi
    return xs, Ps, (Sn if noise else None)


def _max_likelihood(pb: _Problem, grid, what):
    """The jerk density [m^2/s^5] of largest innovation likelihood on `grid`,
    refined by a parabola in log q through the best grid point and its
    neighbours; warns when the best is the largest on the grid."""
    grid = np.asarray(grid, dtype=np.float64)
    ll = _log_likelihood(pb, grid)
    i = int(np.argmax(ll))
    if i == len(grid) - 1:
        warnings.warn(
            f"the most likely {what} jerk density is the largest on the grid "
            f"({grid[i]:.3g} m^2/s^5); widen `jerk_grid` or give `jerk_psd`.",
            UserWarning,
            stacklevel=3,
        )
    if i in (0, len(grid) - 1):
        # At the low end the data show no jerk at all (e.g. a constant
        # height): the smallest density is then the answer, not a failure.
        return float(grid[i]), float(ll[i])
    u = np.log(grid[i - 1 : i + 2])
    a, b, c = np.polyfit(u - u[1], ll[i - 1 : i + 2], 2)
    du = -b / (2 * a) if a < 0 else 0.0
    du = float(np.clip(du, u[0] - u[1], u[2] - u[1]))
    q = float(grid[i] * math.exp(du))
    return q, float(_log_likelihood(pb, [q])[0])


def _smoothed_axes(pb, q, grid, what):
    if q is None:
        q, _ = _max_likelihood(pb, grid, what)
    xs, Ps, Sn = _smooth(pb, q)
    assert Sn is not None  # `noise=True` (the default) returns it
    # Plug-in smoothing bias (S - I) x: the smoother S applied to a
    # noise-free track, minus that track, for the track x = (2 - S) xs
    # ("twicing": S xs alone is smoothed twice and shows only (S - I) S of
    # the bias, too little where a turn starts).
    xb, _, _ = _smooth(pb, q, z=xs @ pb.H.T, noise=False)
    x2 = 2 * xs - xb
    xb2, _, _ = _smooth(pb, q, z=x2 @ pb.H.T, noise=False)
    return q, xs, Ps, Sn, xb2 - x2


def _horizontal_observation(m):
    """Observation matrix of the horizontal state (E, vE, aE, N, vN, aN): plane
    positions (m = 2), then velocities (m = 4)."""
    H = np.zeros((m, 6))
    H[0, 0] = H[1, 3] = 1.0
    if m == 4:
        H[2, 1] = H[3, 4] = 1.0
    return H


class WhiteJerkSmoothing(NamedTuple):
    """The result of `white_jerk_smoother` (NumPy arrays; K measurements,
    n = 3 x axes state entries).

    - `states`: (K, n), or (K, n, B) for a batch of measurement sets, the
        smoothed states (per axis: position, velocity, acceleration) [m, m/s,
        m/s^2].
    - `covariances`: (K, n, n), the posterior covariances of the white-jerk
        model (the Bayesian error bar, prior wander included).
    - `noise_covariances`: (K, n, n), the exact covariance of the smoothed
        states' response to the measurement noise alone, or None when not
        asked for.
    """

    states: np.ndarray
    covariances: np.ndarray
    noise_covariances: np.ndarray | None


def white_jerk_smoother(
    times,
    measurements,
    noise_cov,
    observation,
    jerk_psd: float,
    *,
    noise_response: bool = True,
) -> WhiteJerkSmoothing:
    """Rauch-Tung-Striebel smoother of the white-jerk model (module docstring)
    at a given jerk density, on the host (Rauch, Tung & Striebel 1965; the
    model of Bar-Shalom et al. 2001, sec. 6.2). The smoother is linear in
    the measurements; its noise response is the covariance of that linear
    map applied to the noise, $M R M^T$, computed by a backward recursion
    (no K x K matrix).

    **Arguments:**

    - `times`: strictly increasing measurement times [s] (at least 2).
    - `measurements`: (K, m), or (K, m, B) for B measurement sets smoothed
        with the same gains [m, or m/s for velocity rows].
    - `noise_cov`: (K, m, m) measurement noise covariances, symmetric
        positive definite [m^2, m^2/s^2].
    - `observation`: the (m, 3 x axes) matrix H of $z = Hx$ + noise, state
        ordered axis by axis (position, velocity, acceleration).
    - `jerk_psd`: the jerk's two-sided spectral density $q$ [m^2/s^5], > 0,
        the same for every axis.
    - `noise_response`: also compute the noise-response covariance.

    **Returns:** a `WhiteJerkSmoothing` (`states`, `covariances`,
    `noise_covariances`).
    """
    times = _host("times", times)
    if times.ndim != 1 or times.shape[0] < 2:
        raise ValueError(f"`times` must be 1-d with >= 2 values, got {times.shape}.")
    _in_range("times", times, lambda a: np.ones_like(a, bool), "real [s]")
    if not np.all(np.diff(times) > 0):
        raise ValueError("`times` must be strictly increasing.")
    H = _host("observation", observation)
    if H.ndim != 2 or H.shape[1] == 0 or H.shape[1] % 3:
        raise ValueError(f"`observation` must be (m, 3 x axes), got shape {H.shape}.")
    K, m = times.shape[0], H.shape[0]
    z = _host("measurements", measurements)
    if z.shape[:2] != (K, m) or z.ndim > 3:
        raise ValueError(
            f"`measurements` must have shape ({K}, {m}) or ({K}, {m}, B), "
            f"got {z.shape}."
        )
    _in_range("measurements", z, np.isfinite, "real")
    R = _host("noise_cov", noise_cov, (K, m, m))
    _in_range("noise_cov", R, np.isfinite, "real")
    q = _positive_scalar("jerk_psd", jerk_psd, "m^2/s^5")
    pb = _Problem(times, z, R, H, H.shape[1] // 3)
    return WhiteJerkSmoothing(*_smooth(pb, q, noise=bool(noise_response)))


__all__ = ["DEFAULT_JERK_GRID", "WhiteJerkSmoothing", "white_jerk_smoother"]
