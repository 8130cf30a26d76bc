"""Noise-aware reconstruction: the smoothed carrier against the known truth of
the shipped synthetic voyage (1 Hz, ~3 m noise, two turns, a speed change),
the exact spline through the same fixes, and the plausibility warning."""

import os
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj
from schuler_jax.voyage import (
    ImplausibleAccelerationWarning,
    SmoothedTrack,
    check_acceleration,
    earth_relative_kinematics,
    read_csv,
    white_jerk_smoother,
)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VOYAGES = os.path.join(ROOT, "examples", "voyages")
EDGE = 60  # samples left out at each end (the smoother's end transients)
BAND = 0.05  # Hz
# Earth-relative kinematics at many times, one compilation per motion type.
_kinematics_at = jax.jit(jax.vmap(earth_relative_kinematics, in_axes=(None, 0)))


def _truth():
    with open(os.path.join(VOYAGES, "truth.csv")) as fh:
        names = [h.split(" [")[0] for h in fh.readline().strip().split(",")]
    data = np.loadtxt(os.path.join(VOYAGES, "truth.csv"), delimiter=",", skiprows=1)
    return {n: data[:, i] for i, n in enumerate(names)}


@pytest.fixture(scope="module")
def voyage():
    truth = _truth()
    log = read_csv(os.path.join(VOYAGES, "voyage.csv"))
    positions = SmoothedTrack.from_log(log, use_velocity=False)
    with_velocity = SmoothedTrack.from_log(log)
    return truth, log, positions, with_velocity


def _errors(track, truth):
    kin = np.asarray(_kinematics_at(track, jnp.asarray(truth["time"])))
    true_a = np.stack([truth["a_east"], truth["a_north"]], axis=1)
    return kin[:, 1, :2] - true_a, kin


def _in_band_rms(err):
    """rms of |error| (East, North) below BAND over the interior: FFT mask."""
    e = err[EDGE:-EDGE]
    f = np.fft.rfftfreq(e.shape[0], d=1.0)
    spectrum = np.fft.rfft(e, axis=0)
    spectrum[f > BAND] = 0.0
    low = np.fft.irfft(spectrum, n=e.shape[0], axis=0)
    return float(np.sqrt(np.mean(np.sum(low**2, axis=1))))


def test_in_band_acceleration_error_from_positions_only(voyage):
    truth, _, positions, _ = voyage
    err, kin = _errors(positions, truth)
    rms = _in_band_rms(err)
    print(f"in-band rms acceleration error, positions only: {rms:.2e} m/s^2")
    assert rms <= 0.01
    # The test has teeth: the true acceleration is several times larger.
    true_rms = np.sqrt(np.mean(truth["a_east"] ** 2 + truth["a_north"] ** 2))
    assert true_rms > 3 * rms
    # The velocity follows the truth to a few cm/s.
    dv = kin[EDGE:-EDGE, 0, 0] - truth["v_east"][EDGE:-EDGE]
    assert np.sqrt(np.mean(dv**2)) < 0.1


def test_speed_and_course_sharpen_the_acceleration(voyage):
    truth, _, positions, with_velocity = voyage
    rms_pos = _in_band_rms(_errors(positions, truth)[0])
    rms_vel = _in_band_rms(_errors(with_velocity, truth)[0])
    print(f"in-band rms, positions + speed/course: {rms_vel:.2e} m/s^2")
    assert rms_vel < 0.7 * rms_pos


@pytest.mark.parametrize("which", [2, 3])
def test_uncertainty_is_consistent(voyage, which):
    truth = voyage[0]
    track = voyage[which]
    err, _ = _errors(track, truth)
    sd = np.asarray(track.acceleration_sigma)[:, :2]
    inside = np.abs(err[EDGE:-EDGE]) < 2 * sd[EDGE:-EDGE]
    fraction = float(np.mean(inside))
    print(
        f"2-sigma coverage ({'positions' if which == 2 else 'with velocity'}): {fraction:.3f}"
    )
    # ~95 % expected; the errors are correlated over tens of seconds, so the
    # range is loose, but a sigma off by a factor 1.5 either way fails it.
    assert 0.88 <= fraction <= 0.99
    # The model's posterior sigma is wider by ~sqrt(6) for a smooth track.
    post = np.asarray(track.posterior_acceleration_sigma)[EDGE:-EDGE, :2]
    assert np.median(post / sd[EDGE:-EDGE]) > 1.5


def test_raw_spline_is_noise_and_warns(voyage):
    truth, log, positions, _ = voyage
    raw = log.recorded_track()
    with pytest.warns(ImplausibleAccelerationWarning, match=r"at t = .* s \(line "):
        magnitude = check_acceleration(log)
    err = _errors(raw, truth)[0]
    raw_rms = float(np.sqrt(np.mean(np.sum(err[EDGE:-EDGE] ** 2, axis=1))))
    smooth_rms = float(
        np.sqrt(np.mean(np.sum(_errors(positions, truth)[0][EDGE:-EDGE] ** 2, axis=1)))
    )
    print(
        f"spurious acceleration: raw spline rms {raw_rms:.3g} m/s^2 "
        f"(max {magnitude.max():.3g}); smoothed {smooth_rms:.2e} m/s^2"
    )
    assert raw_rms > 1.0 and raw_rms > 300 * smooth_rms
    # The smoothed track passes the same check silently.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = check_acceleration(positions, truth["time"])
    assert ok.max() < 0.2
    # A lower limit is a parameter, and the message says which sample.
    with pytest.warns(ImplausibleAccelerationWarning, match="limit of 0.01"):
        check_acceleration(positions, truth["time"], limit=0.01)


def test_c2_between_and_at_fixes(voyage):
    track = voyage[2]
    t_knot = float(track.times[300])
    eps = 1e-6
    below, above = (
        np.asarray(track.local_states(t_knot - eps)),
        np.asarray(track.local_states(t_knot + eps)),
    )
    # Position, velocity, acceleration continuous across a fix (jerk jumps).
    np.testing.assert_allclose(below, above, atol=1e-5)
    # At the fixes the interpolant reproduces the smoothed states.
    np.testing.assert_allclose(
        np.asarray(track.local_states(t_knot)), np.asarray(track.states[300]), atol=1e-9
    )
    # The closed-form inertial kinematics are the derivatives of the position
    # (central differences, step 1e-3 s: truncation ~1e-9, round-off ~1e-12).
    h = 1e-3
    ts = jnp.asarray(t_knot + 0.37) + jnp.array([-h, 0.0, h])
    pos = jax.vmap(track.position)(ts)
    vel = jax.vmap(track.velocity)(ts)
    acc = track.acceleration(ts[1])
    np.testing.assert_allclose((pos[2] - pos[0]) / (2 * h), vel[1], atol=1e-6)
    np.testing.assert_allclose((vel[2] - vel[0]) / (2 * h), acc, atol=1e-8)


def test_jit_vmap_and_linear_model(voyage):
    track = voyage[2]
    ts = jnp.linspace(100.0, 200.0, 7)
    eager = np.stack([np.asarray(track.acceleration(t)) for t in ts])
    jitted = jax.jit(jax.vmap(lambda m, t: m.acceleration(t), in_axes=(None, 0)))
    # Equal up to round-off in |R| ~ 6.4e6 m (XLA fuses what eager does op by op).
    np.testing.assert_allclose(jitted(track, ts), eager, rtol=0, atol=1e-11)
    h = jax.jit(lambda m, t: m.horizontal(t))(track, jnp.asarray(150.0))
    assert np.isfinite(complex(h.vdot)) and abs(h.vdot) < 0.2


def test_noise_covariance_is_exact():
    """The smoother's noise-response covariance equals M R M^T of its linear
    map M, built column by column (small problem)."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.5, 1.5, 25))
    R = (2.0 + rng.uniform(size=25))[:, None, None] ** 2 * np.eye(2)
    H = np.zeros((2, 6))
    H[0, 0] = H[1, 3] = 1.0
    _, _, Sn = white_jerk_smoother(t, np.zeros((25, 2)), R, H, 1e-3)
    columns = []
    for j in range(50):
        z = np.zeros(50)
        z[j] = 1.0
        smoothed = white_jerk_smoother(
            t, z.reshape(25, 2), R, H, 1e-3, noise_response=False
        )
        columns.append(smoothed.states.ravel())
    M = np.array(columns).T
    big_R = np.zeros((50, 50))
    for k in range(25):
        big_R[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = R[k]
    cov = M @ big_R @ M.T
    for k in (0, 11, 24):
        np.testing.assert_allclose(
            Sn[k], cov[6 * k : 6 * k + 6, 6 * k : 6 * k + 6], rtol=1e-9, atol=1e-12
        )


def test_white_jerk_smoother_refuses_bad_input_naming_it():
    t = np.arange(5.0)
    R = np.broadcast_to(np.eye(2), (5, 2, 2))
    H = np.zeros((2, 6))
    H[0, 0] = H[1, 3] = 1.0
    z = np.zeros((5, 2))
    cases = [
        ((t[::-1], z, R, H, 1e-3), "`times` must be strictly increasing"),
        ((t, z[:4], R, H, 1e-3), "`measurements` must have shape"),
        ((t, z, R[:, :1, :1], H, 1e-3), "`noise_cov` must have shape"),
        ((t, z, R, H[:, :5], 1e-3), "`observation` must be"),
        ((t, z, R, H, 0.0), "`jerk_psd` must be finite and > 0"),
    ]
    for args, message in cases:
        with pytest.raises(ValueError, match=message):
            white_jerk_smoother(*args)


def test_earth_relative_kinematics_closed_form():
    course = sj.GreatCircleCourse(40.0, 5.0, 30.0, 10.0)
    kin = np.asarray(earth_relative_kinematics(course, 0.0))
    np.testing.assert_allclose(
        kin[0], [10 * np.sin(np.pi / 6), 10 * np.cos(np.pi / 6), 0.0], atol=1e-12
    )
    # A great circle at constant speed: no horizontal acceleration, -V^2/R up.
    np.testing.assert_allclose(kin[1], [0.0, 0.0, -100.0 / 6.371e6], atol=1e-12)
    rest = np.asarray(earth_relative_kinematics(sj.AtRest(60.0), 123.0))
    np.testing.assert_allclose(rest, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(lat=[0.0, 91.0, 0.0]), "lat"),
        (dict(times=[0.0, 2.0, 1.0]), "times"),
        (dict(sigma=-1.0), "sigma"),
        (dict(sigma=None), "sigma"),
        (dict(speed=[1.0, 1.0, 1.0]), "speed"),
        (dict(jerk_psd=0.0), "jerk_psd"),
        (dict(lon=[0.0, np.nan, 0.0]), "lon"),
        (dict(times=[0.0, 1.0]), "times"),
    ],
)
def test_bad_input_names_argument(kwargs, name):
    args = dict(
        times=[0.0, 1.0, 2.0], lat=[0.0, 0.0, 0.0], lon=[0.0, 0.0, 0.0], sigma=3.0
    )
    args.update(kwargs)
    if len(args["times"]) == 2:
        args["lat"] = args["lon"] = [0.0, 0.0]
    with pytest.raises(ValueError, match=f"`{name}`"):
        SmoothedTrack(**args)


def test_built_outside_jit():
    with pytest.raises(ValueError, match="`lat` is traced"):
        jax.jit(
            lambda lat: SmoothedTrack([0.0, 1.0, 2.0], lat, [0.0] * 3, sigma=3.0).times
        )(jnp.zeros(3))
