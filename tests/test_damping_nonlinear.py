"""Damping, erection and velocity correction (physics.md 1b) in the nonlinear
model (8) with the fast-gyro solver: invariants over a day, the exact
solution a perfect corrector admits, saturating erection, the energy
integral, the modes' decay and growth, and gradients with respect to the
torques."""

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

import schuler_jax as sj
from schuler_jax import FastGyro, NonlinearResults, simulate_nonlinear

N_SAVE = 201
R = 6.371e6


def _gyro(earth, z_M=None, **torques):
    """Nutation ~30 rad/s (A = 4e-3, H0 = 0.12); Schuler-tuned (exact nu = 2
    root of (25)) unless `z_M` is given."""
    d = sj.GyroPendulum(2.0, 4e-3, 3e-3, 0.0, 0.12)
    z = sj.tuning(d, earth).z_M_nu2 if z_M is None else z_M
    return d.replace(z_M=z, **torques)


@eqx.filter_jit
def _fast(design, motion, t1, h, e0, edot0, ts):
    return simulate_nonlinear(
        design,
        motion,
        ts[0],
        t1,
        solver=FastGyro(),
        stepsize_controller=dfx.ConstantStepSize(),
        dt0=h,
        saveat=dfx.SaveAt(ts=ts),
        e0=e0,
        edot0=edot0,
        max_steps=100_000,
        allow_unstable=True,
    )


def fast(design, motion, t1, h, e0, edot0):
    """FastGyro at a constant step `h` [s], N_SAVE saves over [0, t1]: one
    compilation for every test on a carrier at rest."""
    ts = jnp.linspace(0.0, t1, N_SAVE)
    return _fast(design, motion, jnp.asarray(t1), jnp.asarray(h), e0, edot0, ts)


def _east(motion):
    n = motion.n(0.0)
    east = jnp.cross(jnp.array([0.0, 0.0, 1.0]), n)
    return n, east / jnp.linalg.norm(east)


def _mode_state(motion, omega, amp):
    """On one circular mode of (17), d = amp e^{i omega t} (real `omega`)."""
    n, east = _east(motion)
    d0 = amp * east
    return n + d0, omega * jnp.cross(n, d0)


@pytest.fixture(scope="module")
def still():
    return sj.Earth(Omega=0.0)


# --------------------------------------------------------------------------
# Invariants, and the exact solution of a perfect corrector
# --------------------------------------------------------------------------


def test_invariants_over_24_hours_with_damping_erection_and_correction(earth):
    motion = sj.AtRest(45.0, earth=earth)
    design = _gyro(earth, damping=2e-3, erection=3e-3, velocity_correction=0.5)
    assert bool(sj.modes(design, earth).stable)
    day = 86400.0
    # A 20 s step spans 100 nutation periods; the nutation decays in 2 s.
    sol = fast(
        design, motion, day, 20.0, *sj.vertical_initial_state(design, motion, 0.0)
    )
    assert sol.result == NonlinearResults.successful
    assert float(jnp.max(jnp.abs(sol.norm_drift))) < 1e-12
    assert float(jnp.max(jnp.abs(sol.H_axial - design.H0))) < 1e-13 * float(design.H0)
    # After a day every transient has decayed (precession time constant 40 s):
    # the axis rests where (17) puts it. At rest the forcing is an East/North
    # constant v0 and vdot0 = i w_z v0 (the centripetal acceleration), i.e. in
    # the transported frame a circular acceleration vdot0 e^{i w_z t}: the
    # steady East/North deviation is G(w_z) vdot0, corrected velocity term,
    # erection to the apparent vertical and pendulum term together.
    vdot0 = complex(motion.horizontal(0.0).vdot)
    w_z = float(motion.twist(0.0))
    steady = complex(sj.transfer_function(design, w_z, earth).total) * vdot0
    # (17) drops terms of relative size |v|^2/(gR) = 1.7e-3 here (the speed
    # effect of the Earth's rotation: stiffness, and the apparent vertical's
    # radial part g - |v|^2/R).
    late = np.asarray(sol.deviation[-20:])
    assert np.max(np.abs(late - steady)) < 3e-3 * abs(steady)


@pytest.mark.parametrize("damping", [0.0, 2e-3])
def test_perfect_corrector_keeps_the_body_tuned_gyro_on_the_vertical(earth, damping):
    # z_M = A/(mR), s = 1: e = n solves (8) exactly on a sphere |R| = R for
    # any H0 (the corrector supplies the torque H0 ndot that turns H with
    # the vertical), damped or not. Without the corrector the same gyro
    # swings about the Earth-rate offset.
    motion = sj.AtRest(45.0, earth=earth)
    design = _gyro(
        earth, z_M=4e-3 / (2.0 * R), damping=damping, velocity_correction=1.0
    )
    e0, edot0 = sj.vertical_initial_state(design, motion, 0.0)
    sol = fast(design, motion, 1800.0, 5.0, e0, edot0)
    assert float(jnp.max(jnp.abs(sol.deviation))) < 1e-12
    off = fast(design.replace(velocity_correction=0.0), motion, 1800.0, 5.0, e0, edot0)
    assert float(jnp.max(jnp.abs(off.deviation))) > 1e-3


# --------------------------------------------------------------------------
# Saturating erection
# --------------------------------------------------------------------------


def test_saturating_erection_is_linear_for_small_tilts_and_constant_rate_for_large(
    still,
):
    motion = sj.AtRest(45.0, earth=still)
    kappa, limit = 0.012, 0.01
    design = _gyro(still, damping=2e-3, erection=kappa)
    n, east = _east(motion)
    # Small: a 1 mrad start never reaches the limit; the saturating and the
    # linear erection give the same run, bit for bit.
    e_small = jnp.cos(1e-3) * n + jnp.sin(1e-3) * east
    lin = fast(design, motion, 60.0, 0.25, e_small, jnp.zeros(3))
    sat = fast(
        design.replace(erection_limit=limit), motion, 60.0, 0.25, e_small, jnp.zeros(3)
    )
    assert float(jnp.max(sat.deviation_angle)) < limit
    np.testing.assert_array_equal(np.asarray(sat.e), np.asarray(lin.e))
    # Large: 0.1 rad, ten times the limit. The torque has the constant size
    # kappa * limit, so a fast gyro erects at the constant rate
    # kappa * limit / H0 = 1 mrad/s (the linear gain would close the 0.1 rad
    # exponentially, at kappa/H0 = 0.1/s).
    e_big = jnp.cos(0.1) * n + jnp.sin(0.1) * east
    sol = fast(
        design.replace(erection_limit=limit), motion, 60.0, 0.25, e_big, jnp.zeros(3)
    )
    t = np.asarray(sol.ts)
    ang = np.asarray(sol.deviation_angle)
    late = t > 10.0  # after the nutation excited at the start has decayed
    rate = -np.polyfit(t[late], ang[late], 1)[0]
    assert rate == pytest.approx(kappa * limit / float(design.H0), rel=2e-3)
    # ...and the linear model (17) carries the same saturation.
    lsol = sj.simulate_linear(
        design.replace(erection_limit=limit),
        motion,
        0.0,
        60.0,
        saveat=dfx.SaveAt(ts=sol.ts),
        d0=jnp.asarray(0.1 + 0j),
        d0_dot=jnp.asarray(0j),
    )
    lrate = -np.polyfit(t[late], np.abs(np.asarray(lsol.d))[late], 1)[0]
    assert lrate == pytest.approx(kappa * limit / float(design.H0), rel=2e-3)


# --------------------------------------------------------------------------
# Energy with damping alone
# --------------------------------------------------------------------------


def test_energy_decreases_monotonically_with_damping_alone(still):
    # At rest on a non-rotating Earth, (8) conserves E = A|edot|^2/2 + V(e),
    # V = -m g z_M (e.n) + (3g/2R)(C - A)(e.n)^2 (the gyroscopic and
    # constraint forces do no work). Damping dissipates at c |e x edot|^2:
    # E falls at every step. A stiff design (precession ~0.16 rad/s) with
    # both modes excited, so |e x edot| never vanishes.
    motion = sj.AtRest(45.0, earth=still)
    design = _gyro(still, z_M=1e-3, damping=1e-3)
    m0 = sj.modes(design.replace(damping=0.0), still)
    n, east = _east(motion)
    d = 0.02 * east
    edot0 = float(m0.omega_precession) * jnp.cross(n, d) + 0.3 * jnp.cross(
        n, jnp.cross(n, d)
    )
    sol = fast(design, motion, 600.0, 0.5, n + d, edot0)
    en = sol.e @ n
    g = 9.81
    E = (
        0.5 * 4e-3 * jnp.sum(sol.edot**2, axis=-1)
        - 2.0 * g * float(design.z_M) * en
        + 1.5 * g / R * (3e-3 - 4e-3) * en**2
    )
    dE = np.diff(np.asarray(E))
    assert np.all(dE < 0), dE.max()
    # ...and it is the damping that does it: without, E is conserved (to the
    # solver's drift, 2e-4 of what the damping removes at this step).
    free = fast(design.replace(damping=0.0), motion, 600.0, 0.5, n + d, edot0)
    en0 = free.e @ n
    E0 = (
        0.5 * 4e-3 * jnp.sum(free.edot**2, axis=-1)
        - 2.0 * g * float(design.z_M) * en0
        + 1.5 * g / R * (3e-3 - 4e-3) * en0**2
    )
    lost = float(E[0] - E[-1])
    assert float(jnp.max(jnp.abs(E0 - E0[0]))) < 1e-3 * lost


# --------------------------------------------------------------------------
# Modes: decay and growth in (8)
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "torques, mode",
    [
        (dict(damping=2e-3, erection=3e-3), "nutation"),
        (dict(damping=2e-3, erection=3e-3), "precession"),
        (dict(erection=3e-3), "nutation"),
    ],
)
def test_nonlinear_decay_and_growth_match_the_modes(still, torques, mode):
    motion = sj.AtRest(45.0, earth=still)
    design = _gyro(still, **torques)
    md = sj.modes(design, still)
    w = complex(md.root_nutation if mode == "nutation" else md.root_precession)
    t1 = 20.0 if mode == "nutation" else 200.0
    h = 0.05 if mode == "nutation" else 1.0
    amp = 1e-6
    n, east = _east(motion)
    d0 = amp * east
    # The complex mode d = amp e^{iwt}: edot = Re(iw) n x d - Im ... i.e.
    # ddot = i w d = i Re(w) d - Im(w) d.
    edot0 = w.real * jnp.cross(n, d0) - w.imag * d0
    sol = fast(design, motion, t1, h, n + d0, edot0)
    t = np.asarray(sol.ts)
    rate = np.polyfit(t, np.log(np.abs(np.asarray(sol.deviation))), 1)[0]
    assert rate == pytest.approx(-w.imag, rel=1e-4)
    stable = bool(md.nutation_stable if mode == "nutation" else md.precession_stable)
    assert (rate < 0) == stable
    if not stable:
        with pytest.raises(ValueError, match="nutation GROWS"):
            simulate_nonlinear(design, motion, 0.0, 1.0)


# --------------------------------------------------------------------------
# Gradients with respect to the torques
# --------------------------------------------------------------------------


def test_gradient_of_a_nonlinear_metric_matches_finite_differences(earth):
    # Mean square deviation over 20 s from the vertical at rest on the
    # rotating Earth (the Earth-rate offset, the transients): depends on all
    # three torques. Forward mode (three parameters; its compilation is a
    # third of reverse mode's through diffrax's checkpointed loop).
    motion = sj.AtRest(45.0, earth=earth)
    base = _gyro(earth, damping=2e-3, erection=3e-3, velocity_correction=0.5)
    e0, edot0 = sj.vertical_initial_state(base, motion, 0.0)
    fields = ("damping", "erection", "velocity_correction")
    ts = jnp.linspace(0.0, 20.0, N_SAVE)

    def design(p):
        return base.replace(**dict(zip(fields, p, strict=True)))

    def metric(p):
        sol = fast(design(p), motion, 20.0, 1.0, e0, edot0)
        return jnp.mean(jnp.abs(sol.deviation) ** 2)

    def metric_fwd(p):
        sol = simulate_nonlinear(
            design(p),
            motion,
            0.0,
            20.0,
            stepsize_controller=dfx.ConstantStepSize(),
            dt0=1.0,
            saveat=dfx.SaveAt(ts=ts),
            e0=e0,
            edot0=edot0,
            adjoint=dfx.ForwardMode(),
        )
        return jnp.mean(jnp.abs(sol.deviation) ** 2)

    p0 = jnp.stack([getattr(base, f) for f in fields])
    grad = eqx.filter_jit(jax.jacfwd(metric_fwd))(p0)
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1.0
        x0 = float(p0[i])
        assert_derivative_close(
            float(grad[i]),
            lambda x, e=e, x0=x0: metric(p0 + (x - x0) * e),
            x0,
            1e-2 * x0,
        )
    assert all(abs(float(g)) > 0 for g in grad)
