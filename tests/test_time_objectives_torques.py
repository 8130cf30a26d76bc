"""Time-domain objectives with the torques of real instruments (issue 14,
physics.md 1b): damping, erection (its acceleration feed-back) and velocity
correction with a measured velocity's bias and noise, in `TimeObjective` for
(17) and (8).

- with all torques zero, a declared measurement error changes nothing, and J
  is the closed form's (22) (the independent reference);
- a damped, erected, corrected design's J with a measurement error equals
  the one computed from `linear_closed_form` (quadrature, complex modes);
- Magnus's impossibility lifted: z_M = A/(mR) with s = 1 sees no deviation,
  the measurement error's response is all that is left, quadratic in it;
- gradients w.r.t. damping, erection and s against Ridders' differences;
- (8) against (17) with the torques on, at the order (17) drops.

Compilation dominates: one scenario structure (a `DisturbedRest` and its
`undisturbed()` reference in one batch, one measurement error), one jitted
value-and-gradient and one vmapped forward for the linear model.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import (
    assert_matches_reference,
    central_steps,
    ridders_extrapolate,
)

import schuler_jax as sj
from schuler_jax import (
    DisturbedRest,
    LogNormalBand,
    MixedSpectrum,
    TimeObjective,
    TimeScenario,
    VelocityMeasurementError,
    realise_lines,
    soft_peak,
)

pytestmark = pytest.mark.filterwarnings("ignore:Complex dtype support in Diffrax")

LAT = 45.0
BAND = MixedSpectrum({"swell": LogNormalBand(rms=0.05, period=8.0, width=0.15)})
SPAN = 20.0  # window (0, SPAN) [s], from the quasi-steady start at t0 = 0
N = int(8 * SPAN) + 1  # 8 samples per second, >= 10 per nutation period (1.3 s)
DT = 0.05  # Tsit5's constant step [s] (h w_nut = 0.25)
FIELDS = ("damping", "erection", "velocity_correction")
# Damped (nutation decays in ~2 s), erected (precession ~25 s, above the
# damping threshold kappa/w1 = 2e-4 N m s) and 60 % corrected.
TORQUES = np.array([2e-3, 1e-3, 0.6])
# A log's bias and a 0.05 m/s rms Gauss-Markov noise (2 s correlation).
ERROR = VelocityMeasurementError.gauss_markov(
    0.05, 2.0, jax.random.PRNGKey(3), bias=0.1 - 0.05j, n_lines=8, max_frequency=2.0
)


def slow_gyro():
    # As in test_time_objectives: nutation 5 rad/s, Schuler-tuned (nu = 2).
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.02)
    return g.replace(z_M=sj.tuning(g).z_M_nu2)


def with_torques(x, base=None):
    base = slow_gyro() if base is None else base
    return eqx.tree_at(
        lambda d: (d.damping, d.erection, d.velocity_correction), base, tuple(x)
    )


def scenario(error=ERROR):
    motion = DisturbedRest(LAT, realise_lines(BAND, jax.random.PRNGKey(11), n_lines=24))
    return TimeScenario(
        motion,
        (0.0, SPAN),
        n=N,
        memory=10.0,
        reference=motion.undisturbed(),
        measurement_error=error,
    )


def objective(error=ERROR, model="linear", **kw):
    kw = {"dt": DT, "max_steps": 1000} | kw
    return TimeObjective(
        {"swell": scenario(error)}, peak_weights={"swell": 0.5}, model=model, **kw
    )


_value_and_grad = eqx.filter_jit(
    jax.value_and_grad(lambda x, o, b: o(with_torques(x, b)))
)
# J alone (the error-free objective, without compiling its gradient).
_value = eqx.filter_jit(lambda x, o, b: o(with_torques(x, b)))
_batch = eqx.filter_jit(
    eqx.filter_vmap(lambda x, o, b: o(with_torques(x, b)), in_axes=(0, None, None))
)


@pytest.fixture(scope="module")
def linear_problem():
    return objective()


@eqx.filter_jit
def _closed_form_a(design, motion, ts, err):
    cf = sj.linear_closed_form(design, motion, ts, panels=4, measurement_error=err)
    return cf.d - cf.velocity_term - cf.free_term


def closed_form_J(design, sc: TimeScenario, peak_weight=0.5, error=ERROR):
    """J from `linear_closed_form` (22): a = d - velocity term - free term of
    the motion's run (with the measurement error) minus the reference's."""
    ts = sc.ts
    # One structure for every call: no error is the zero one.
    zero = ERROR.zero()
    err = zero if error is None else error
    a_ = _closed_form_a(design, sc.motion, ts, err)
    a_ = a_ - _closed_form_a(design, sc.reference, ts, zero)
    x2 = jnp.abs(a_) ** 2
    w = jnp.ones(ts.shape).at[0].set(0.5).at[-1].set(0.5)
    peak = soft_peak(x2, w / jnp.sum(w), 16)
    return float(jnp.sum(sc.mean_weights() * x2) + peak_weight * peak**2)


# --------------------------------------------------------------------------
# Zero torques: nothing changes; agreement with the closed form
# --------------------------------------------------------------------------


def test_zero_torques_an_unused_measurement_error_changes_nothing(linear_problem):
    # s = 0: the measurement error enters as -i s (H0/R) dv = exact zeros, so
    # J is the error-free objective's (its compiled form differs: round-off).
    x = jnp.zeros(3)
    J_err = float(_value_and_grad(x, linear_problem, slow_gyro())[0])
    J_none = float(_value(x, objective(error=None), slow_gyro()))
    assert J_err == pytest.approx(J_none, rel=1e-13)
    # ...and it is Magnus's undamped J, as the closed form (22) gives it.
    J_cf = closed_form_J(slow_gyro(), scenario(), error=None)
    assert J_none == pytest.approx(J_cf, rel=1e-6)
    assert J_none > 0


def test_damped_erected_corrected_objective_agrees_with_the_closed_form():
    # Adaptive Tsit5 at tight tolerance against (22) with the complex modes
    # and the measurement error's response: two independent methods.
    d = with_torques(TORQUES)
    obj = objective(dt=None, rtol=1e-11, atol=1e-15, max_steps=20_000)
    J = float(obj(d))
    J_cf = closed_form_J(d, scenario())
    assert J == pytest.approx(J_cf, rel=1e-7)
    # The torques and the error matter (the check has teeth). The erection
    # feeds the acceleration back (-i kappa vdot/g): the erected gyro follows
    # the apparent vertical, its J 1e4 times the Schuler-tuned undamped one's.
    # The measurement error adds 3e-5 of J over 20 s (bias b: d grows at
    # s b/R), far above the agreement.
    J0 = closed_form_J(slow_gyro(), scenario(), error=None)
    J_exact = closed_form_J(d, scenario(), error=None)
    assert J / J0 > 1e3
    assert abs(J / J_exact - 1) > 100 * 1e-7


def test_the_constant_step_objective_is_the_adaptive_one(linear_problem):
    # What the gradient test differentiates (Tsit5 at 0.05 s) is the
    # objective: within 1e-5 of the tight adaptive run.
    d = with_torques(TORQUES)
    J = float(_value_and_grad(jnp.asarray(TORQUES), linear_problem, slow_gyro())[0])
    J_tight = float(objective(dt=None, rtol=1e-11, atol=1e-15, max_steps=20_000)(d))
    assert J == pytest.approx(J_tight, rel=1e-5)


# --------------------------------------------------------------------------
# Magnus's impossibility lifted by an external velocity
# --------------------------------------------------------------------------


def test_perfect_corrector_at_the_body_tuning_sees_only_the_measurement_error(
    linear_problem,
):
    # z_M = A/(mR), s = 1: the forcing of (17), (m z_M - A/R) vdot +
    # i(1 - s)(H0/R) v, vanishes for ANY motion, damped or not, so J = 0 up
    # to the round-off of m z_M - A/R; what is left is the response to the
    # measurement error, -i (H0/R) dv, linear in dv: J scales as its square.
    g = slow_gyro()
    body = g.replace(z_M=g.A / (g.m * 6.371e6))
    x = jnp.array([2e-3, 0.0, 1.0])
    J_uncorrected = float(_value_and_grad(jnp.zeros(3), linear_problem, body)[0])
    J_exact = float(_value(x, objective(error=None), body))
    assert J_exact < 1e-20 * J_uncorrected
    J_err = float(_value_and_grad(x, linear_problem, body)[0])
    double = eqx.tree_at(lambda e: (e.bias, e.c), ERROR, (2 * ERROR.bias, 2 * ERROR.c))
    J_double = float(_value_and_grad(x, objective(error=double), body)[0])
    assert J_err > 1e6 * J_exact
    assert J_double == pytest.approx(4 * J_err, rel=1e-9)
    assert J_err == pytest.approx(closed_form_J(with_torques(x, body), scenario()))


# --------------------------------------------------------------------------
# Gradients with respect to the torques
# --------------------------------------------------------------------------

LEVELS = 6


def test_gradients_wrt_damping_erection_and_correction(linear_problem):
    x = jnp.asarray(TORQUES)
    base = slow_gyro()
    value, grad = _value_and_grad(x, linear_problem, base)
    h = 2e-2 * TORQUES
    steps = central_steps(h, levels=LEVELS)  # (3, LEVELS)
    E = np.eye(3)[:, None, :] * steps[:, :, None]  # (3, LEVELS, 3)
    X = np.asarray(x)[None, None, :]
    pts = np.concatenate([(X + E).reshape(-1, 3), (X - E).reshape(-1, 3)])
    J = np.asarray(_batch(jnp.asarray(pts), linear_problem, base))
    J = J.reshape(2, 3, LEVELS)
    for i in range(3):
        diffs = (J[0, i] - J[1, i]) / (2 * steps[i])
        assert_matches_reference(grad[i], *ridders_extrapolate(diffs))
        # Each torque matters: a gradient that could vanish checks nothing.
        # (s acts through the measurement error and the (1 - s) H0/(R W)
        # bracket, both small at swell frequencies: relative 7e-4.)
        assert abs(float(grad[i])) * TORQUES[i] > 1e-4 * float(value), FIELDS[i]


# --------------------------------------------------------------------------
# The nonlinear model (8) with the torques
# --------------------------------------------------------------------------


def test_nonlinear_objective_with_the_torques_agrees_with_the_linear():
    # FastGyro (8) against (17) for the damped, erected, corrected design with
    # its measurement error: they differ at relative order |d|^2 + |v|^2/(gR)
    # (1.7e-3 here, the Earth rate's speed: the velocity term is 60 %
    # corrected and the erection shrinks the rest to 4e-4 rad).
    d = with_torques(TORQUES)
    nl = objective(model="nonlinear", dt=0.1, solver=sj.FastGyro())
    J_nl = float(eqx.filter_jit(lambda o, d: o(d))(nl, d))
    J_lin = closed_form_J(d, scenario())
    earth = sj.Earth()
    v = float(earth.Omega * earth.R) * np.cos(np.radians(LAT))
    d_vel = abs(complex(sj.velocity_term(d, earth, v + 0j)))
    order = d_vel**2 + v**2 / (float(earth.g) * float(earth.R))
    assert abs(J_nl / J_lin - 1) < 4 * order + 1e-5, (J_nl / J_lin - 1, order)


# --------------------------------------------------------------------------
# Bad input, and what counts as a disturbance
# --------------------------------------------------------------------------


def test_measurement_error_is_a_disturbance_and_bad_ones_are_refused():
    rest = sj.AtRest(LAT)
    # At rest with itself as reference: the deviation the error alone causes.
    TimeObjective(
        {"s": TimeScenario(rest, (0.0, 5.0), reference=rest, measurement_error=ERROR)}
    )
    with pytest.raises(ValueError, match="no disturbance"):
        TimeObjective(
            {
                "s": TimeScenario(
                    rest, (0.0, 5.0), reference=rest, measurement_error=ERROR.zero()
                )
            }
        )
    with pytest.raises(ValueError, match="`measurement_error` must be"):
        TimeScenario(rest, (0.0, 5.0), measurement_error=0.1)  # pyright: ignore
    assert ERROR.zero().is_zero() and not ERROR.is_zero()
    # The default scenarios pass it to both.
    sc = sj.default_time_scenarios(20.0, measurement_error=ERROR)
    assert all(s.measurement_error is ERROR for s in sc.values())
