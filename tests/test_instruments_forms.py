"""The two forms of the nonlinear model (8) with every torque of real
instruments on (issue 14, "in both its forms"): `SphereField` (state
(e, edot), Dopri8 at tight tolerance) and `GyroField` (state (e, H),
`FastGyro`) integrate the same physics, with damping, saturating erection
(the limit active) and velocity correction from a measured velocity with a
bias and noise. Each form is tested elsewhere against (17); this checks them
against each other where (17) does not reach: the saturation and the full
nonlinear apparent vertical."""

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj

pytestmark = pytest.mark.filterwarnings("ignore:Complex dtype support in Diffrax")

T1 = 20.0  # [s]
TS = jnp.linspace(0.0, T1, 81)


def design():
    # Nutation ~30 rad/s; erection limited to 2 mrad, below the apparent
    # vertical's swing in the swell (vdot/g ~ 5 mrad): the limit is active.
    g = sj.GyroPendulum(2.0, 4e-3, 3e-3, 0.0, 0.12)
    return g.replace(
        z_M=sj.tuning(g).z_M_nu2,
        damping=2e-3,
        erection=3e-3,
        erection_limit=2e-3,
        velocity_correction=0.5,
    )


def motion():
    band = sj.MixedSpectrum(
        {"swell": sj.LogNormalBand(rms=0.05, period=8.0, width=0.15)}
    )
    return sj.DisturbedRest(
        45.0, sj.realise_lines(band, jax.random.PRNGKey(5), n_lines=12)
    )


ERROR = sj.VelocityMeasurementError(bias=0.5 - 0.2j, W=[0.3, -1.1], c=[0.2, 0.1j])


def test_sphere_and_angular_momentum_forms_agree_with_all_torques():
    d, m = design(), motion()
    kw = dict(saveat=dfx.SaveAt(ts=TS), measurement_error=ERROR, max_steps=100_000)
    sphere = sj.simulate_nonlinear(
        d,
        m,
        0.0,
        T1,
        solver=dfx.Dopri8(),
        stepsize_controller=dfx.PIDController(rtol=1e-12, atol=1e-14),
        **kw,
    )
    gyro = sj.simulate_nonlinear(
        d,
        m,
        0.0,
        T1,
        solver=sj.FastGyro(),
        stepsize_controller=dfx.ConstantStepSize(),
        dt0=0.01,
        **kw,
    )
    dev_s, dev_g = np.asarray(sphere.deviation), np.asarray(gyro.deviation)
    scale = np.max(np.abs(dev_s))
    assert np.max(np.abs(dev_s - dev_g)) < 1e-6 * scale
    # The invariants of the (e, H) form hold with the torques perpendicular
    # to e; the (e, edot) form keeps them to its tolerance.
    assert float(jnp.max(jnp.abs(gyro.norm_drift))) < 1e-14
    assert float(jnp.max(jnp.abs(gyro.H_axial - d.H0))) < 1e-13 * float(d.H0)
    # The check has teeth: the saturation and the measurement error both
    # change the run by far more than the forms differ.
    for other in (
        d.replace(erection_limit=jnp.inf),
        d.replace(velocity_correction=0.0),
    ):
        alt = sj.simulate_nonlinear(
            other,
            m,
            0.0,
            T1,
            solver=sj.FastGyro(),
            stepsize_controller=dfx.ConstantStepSize(),
            dt0=0.01,
            **kw,
        )
        assert np.max(np.abs(np.asarray(alt.deviation) - dev_g)) > 1e-3 * scale
