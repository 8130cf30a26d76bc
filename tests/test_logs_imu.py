"""Accelerometer replay: a carrier's exact specific force, replayed along its
track, gives back its acceleration and the position-driven simulation."""

import os

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj
from schuler_jax.voyage import (
    LogFormatError,
    SmoothedTrack,
    SpecificForceReplay,
    body_to_level,
    earth_relative_kinematics,
    read_csv,
    read_specific_force,
    specific_force,
)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VOYAGES = os.path.join(ROOT, "examples", "voyages")
DT = 0.05  # s between accelerometer samples
SPAN = 100.0  # s
# Earth-relative kinematics at many times, one compilation per motion type.
_kinematics_at = jax.jit(jax.vmap(earth_relative_kinematics, in_axes=(None, 0)))


@pytest.fixture(scope="module")
def carrier():
    # 10 m/s on 030 at 45 N, +5 m/s from t = 30 s over 60 s (closed form).
    return sj.GreatCircleCourse(
        45.0, 0.0, 30.0, 10.0, (sj.SpeedChange(30.0, 5.0, 60.0),)
    )


@pytest.fixture(scope="module")
def replay(carrier):
    tk = jnp.arange(0.0, SPAN + 5.0, DT)
    f = jax.jit(jax.vmap(lambda t: specific_force(carrier, t)))(tk)
    return SpecificForceReplay(carrier, tk, f, degree=5, reference="model")


def test_specific_force_sign_at_rest():
    f = np.asarray(specific_force(sj.AtRest(0.0), 0.0))
    # On the equator at rest: g up less the centripetal Omega^2 R.
    e = sj.Earth()
    np.testing.assert_allclose(f, [0.0, 0.0, e.g - e.Omega**2 * e.R], atol=1e-12)


def test_replay_reproduces_the_acceleration(carrier, replay):
    at = jnp.asarray(replay.times[::50])
    between = at[:-1] + DT / 3
    exact = jax.vmap(carrier.acceleration)
    got = jax.jit(jax.vmap(replay.acceleration))
    # At the samples: f + g undoes f = a - g to round-off.
    np.testing.assert_allclose(got(at), exact(at), rtol=0, atol=1e-13)
    # Between them, the quintic spline's error (the speed profile's quintic
    # smoothstep has a jump in its third derivative, so ~DT^2).
    assert float(jnp.max(jnp.abs(got(between) - exact(between)))) < 1e-7
    np.testing.assert_array_equal(replay.velocity(12.3), carrier.velocity(12.3))


def test_replay_drives_the_linear_model(carrier, replay):
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.03)
    design = g.replace(z_M=1.2 * sj.tuning(g).z_M_nu2)  # mistuned: v' matters
    save = diffrax.SaveAt(ts=jnp.linspace(0.0, SPAN, 21))
    # Tolerances well below the 1e-9 asked (the default's rtol is 1e-8).
    tight = diffrax.PIDController(rtol=1e-11, atol=1e-13)
    kw = dict(saveat=save, stepsize_controller=tight)
    by_position = sj.simulate_linear(design, carrier, 0.0, SPAN, **kw)
    by_force = sj.simulate_linear(design, replay, 0.0, SPAN, **kw)

    def rel(x, y):
        return float(jnp.max(jnp.abs(x - y)) / jnp.max(jnp.abs(x)))

    print(
        f"replay vs position-driven: d {rel(by_position.d, by_force.d):.1e}, "
        "acceleration term "
        f"{rel(by_position.acceleration_term, by_force.acceleration_term):.1e}"
    )
    assert rel(by_position.d, by_force.d) < 1e-9
    assert rel(by_position.acceleration_term, by_force.acceleration_term) < 1e-9
    # The acceleration term is not negligible in d (the comparison has teeth).
    assert float(jnp.max(jnp.abs(by_position.acceleration_term))) > 1e-3 * float(
        jnp.max(jnp.abs(by_position.d))
    )


def test_example_accelerometer_log_along_smoothed_track():
    flog = read_specific_force(os.path.join(VOYAGES, "imu.csv"))
    assert flog.frame == "level" and flog.force.shape == (1201, 3)
    # The generator wrote the model's own axes and says so in the file.
    assert flog.reference == "model"
    track = SmoothedTrack.from_log(
        read_csv(os.path.join(VOYAGES, "voyage.csv")),
        jerk_psd=1e-5,
        vertical_jerk_psd=1e-10,
    )
    rep = SpecificForceReplay.from_log(track, flog)
    truth = np.loadtxt(os.path.join(VOYAGES, "truth.csv"), delimiter=",", skiprows=1)
    ts = jnp.asarray(truth[10:-10:7, 0])
    kin = np.asarray(_kinematics_at(rep, ts))
    # The log's acceleration, less the Earth-rate terms of the track: the
    # truth to the written 1e-6 m/s^2 and the track's few-metre position
    # error in the direction of gravity (~1e-5 m/s^2).
    np.testing.assert_allclose(kin[:, 1, 0], truth[10:-10:7, 5], atol=3e-5)
    np.testing.assert_allclose(kin[:, 1, 1], truth[10:-10:7, 6], atol=3e-5)


def test_body_frame_attitude():
    # Heading 090, no roll or pitch: forward is East, left is North.
    C = body_to_level([0.0, 0.0, 90.0])
    np.testing.assert_allclose(C @ [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(C @ [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    # Pitch +10 deg (bow down) on heading 000: forward dips below the horizon.
    f = body_to_level([0.0, 10.0, 0.0]) @ [1.0, 0.0, 0.0]
    assert f[2] < 0 and f[1] > 0
    # Roll +10 deg (port up) on heading 000: the left axis (West) rises.
    left = body_to_level([10.0, 0.0, 0.0]) @ [0.0, 1.0, 0.0]
    assert left[2] > 0 and left[0] < 0
    # A body-frame log is the same level force.
    att = np.array(
        [[3.0, -2.0, 40.0], [5.0, 1.0, 45.0], [4.0, 0.0, 50.0], [2.0, 2.0, 55.0]]
    )
    level = np.array([[0.1, 0.2, 9.8]] * 4)
    body = np.einsum("kji,kj->ki", body_to_level(att), level)
    track = sj.AtRest(45.0)
    a = SpecificForceReplay(track, np.arange(4.0), body, attitude=att, degree=3)
    b = SpecificForceReplay(track, np.arange(4.0), level, degree=3)
    np.testing.assert_allclose(a.specific_force(1.5), b.specific_force(1.5), atol=1e-14)


def test_bad_input(tmp_path):
    track = sj.AtRest(45.0)
    with pytest.raises(ValueError, match="`force`"):
        SpecificForceReplay(track, np.arange(5.0), np.zeros((5, 2)))
    with pytest.raises(ValueError, match="`times`"):
        SpecificForceReplay(track, [0.0, 2.0, 1.0, 3.0], np.zeros((4, 3)))
    with pytest.raises(ValueError, match="`degree`"):
        SpecificForceReplay(track, np.arange(5.0), np.zeros((5, 3)), degree=2)
    p = tmp_path / "imu.csv"
    p.write_text(
        "time [s],f_east [m/s^2],f_north [m/s^2],f_up [m/s^2]\n0,0,0,9.8\n1,0,0\n"
    )
    with pytest.raises(LogFormatError, match="line 3: 3 fields"):
        read_specific_force(p)
    p.write_text("time [s],f_east,f_forward,f_up\n0,0,0,9.8\n1,0,0,9.8\n")
    with pytest.raises(LogFormatError, match="level frame"):
        read_specific_force(p)


# -- which vertical: a levelled IMU reads against the plumb line -------------------


def _plumb_reading_at_rest(lat_deg, earth):
    """What a perfect IMU levelled to the plumb line reads at rest on the
    model's sphere, in closed form: (0, 0, |g(R) - Omega x (Omega x R)|)."""
    phi = np.deg2rad(lat_deg)
    g = float(earth.mu) / float(earth.R) ** 2
    centrifugal = float(earth.Omega) ** 2 * float(earth.R)
    up = g - centrifugal * np.cos(phi) ** 2
    north = centrifugal * np.sin(phi) * np.cos(phi)
    return np.array([0.0, 0.0, np.hypot(up, north)]), north


def test_plumb_and_model_references_at_rest():
    earth = sj.Earth()
    rest = sj.AtRest(63.0, 20.0)
    plumb, north = _plumb_reading_at_rest(63.0, earth)
    assert north == pytest.approx(0.0137, abs=1e-4)  # physics.md 1c at 63 deg
    np.testing.assert_allclose(specific_force(rest, 7.0, "plumb"), plumb, atol=1e-12)
    model = np.asarray(specific_force(rest, 7.0))
    assert model[1] == pytest.approx(north, rel=1e-12)
    # A levelled IMU's log, replayed as "plumb" (the default), gives the
    # motion's acceleration back; read as model axes it would not (by the
    # whole horizontal term, a 1.4 mrad tilt).
    tk = np.arange(0.0, 3601.0, 600.0)
    log = np.tile(plumb, (tk.size, 1))
    as_plumb = SpecificForceReplay(rest, tk, log)
    as_model = SpecificForceReplay(rest, tk, log, reference="model")
    for t in (0.0, 1234.5, 3600.0):
        exact = np.asarray(rest.acceleration(t))
        np.testing.assert_allclose(as_plumb.acceleration(t), exact, rtol=0, atol=1e-12)
        miss = np.linalg.norm(np.asarray(as_model.acceleration(t)) - exact)
        assert miss == pytest.approx(north, rel=1e-3)
    with pytest.raises(ValueError, match="`reference` must be 'plumb'"):
        SpecificForceReplay(rest, tk, log, reference="geodetic")


def test_levelled_imu_at_rest_for_an_hour_is_the_models_answer():
    """physics.md 1c: a perfect levelled IMU at rest, replayed for an hour,
    within 1 arcsec of the model driven by the motion itself."""
    earth = sj.Earth()
    rest = sj.AtRest(63.0)
    plumb, _ = _plumb_reading_at_rest(63.0, earth)
    tk = np.arange(0.0, 3601.0, 60.0)
    replay = SpecificForceReplay(rest, tk, np.tile(plumb, (tk.size, 1)))
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.03)
    design = g.replace(z_M=1.2 * sj.tuning(g).z_M_nu2)
    save = diffrax.SaveAt(ts=jnp.linspace(0.0, 3600.0, 61))
    by_motion = sj.simulate_linear(design, rest, 0.0, 3600.0, saveat=save)
    by_imu = sj.simulate_linear(design, replay, 0.0, 3600.0, saveat=save)
    arcsec = np.deg2rad(1.0 / 3600.0)
    gap = float(jnp.max(jnp.abs(by_imu.d - by_motion.d))) / arcsec
    print(f"levelled IMU at rest, 1 h: {gap:.2e} arcsec from the model's answer")
    assert gap < 1.0
    # The at-rest answer is not trivially small (the comparison has teeth).
    assert float(jnp.max(jnp.abs(by_motion.d))) / arcsec > 10.0


def test_reference_declared_in_the_file(tmp_path):
    head = (
        "time [s],f_east [m/s^2],f_north [m/s^2],f_up [m/s^2]\n0,0,0,9.8\n1,0,0,9.8\n"
    )
    p = tmp_path / "imu.csv"
    p.write_text(head)
    assert read_specific_force(p).reference == "plumb"  # a real IMU's, by default
    assert read_specific_force(p, reference="model").reference == "model"
    p.write_text("# logged by the simulator\n# reference: model\n" + head)
    assert read_specific_force(p).reference == "model"
    p.write_text("# reference: geoid\n" + head)
    with pytest.raises(LogFormatError, match=r"line 1: reference 'geoid' is not"):
        read_specific_force(p)
