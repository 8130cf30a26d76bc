"""The exact frequency objective (issue #15) and damped designs in the
objective and the design space (issue #14 item 4): the damped kernel against
a direct time-domain solution, the exact band integral against a slow
adaptive reference, unstable designs, gradients, batches, design spaces with
the torques."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
from _finite_differences import assert_derivative_close
from _frequency_reference import band_mean_squares as reference

import schuler_jax as sj

T4H = 4 * 3600.0
BASE = sj.GyroPendulum.floated_gyro_vertical(1e-4)

# A grid of designs with resonances inside the bands: the undamped nutation
# (10 ms) in the vibration band, the precession (about 1e-3 rad/s) in or near
# the manoeuvre band, a slow rotor whose nutation sits at the roll peak;
# undamped, lightly and heavily damped, erected, velocity-corrected.
DESIGNS = {
    "undamped": BASE,
    "schuler nu=2": BASE.replace(z_M=float(sj.tuning(BASE).z_M_nu2)),
    "roll nutation": BASE.replace(H0=2.5e-3, z_M=1e-5),
    "roll nutation, damped": BASE.replace(H0=2.5e-3, z_M=1e-5, damping=1e-4),
    "light damping and erection": BASE.replace(damping=1e-4, erection=1e-5),
    "heavy damping and erection": BASE.replace(damping=1.0, erection=0.05),
    "corrected": BASE.replace(damping=1e-3, erection=1e-3, velocity_correction=1.0),
    "precession damped": BASE.replace(
        z_M=1.7e-4, damping=2e-2, erection=2e-3, velocity_correction=0.5
    ),
}


@pytest.fixture(scope="module")
def spectrum():
    return sj.default_ship_spectrum()


def rel(a, b):
    return abs(float(a) / float(b) - 1)


# --- the damped kernel against the equation of motion ------------------------


@pytest.mark.parametrize("W", [-0.3, 0.05, "nutation", "precession"])
def test_damped_kernel_is_the_time_average_of_the_solution(W):
    # The complete linear equation of physics.md 1b for vdot = e^{iWt},
    # v = e^{iWt}/(iW), solved by DOP853 from the quasi-steady start
    # (d = velocity term, d' = 0), minus the velocity term: the acceleration
    # deviation a(t), whose e^{-t/T}/T-weighted mean of |a|^2 is integrated
    # as an extra state. Slow rotor (nutation 3 rad/s) so the solve is cheap.
    d = sj.GyroPendulum(
        m=2.0,
        A=4e-3,
        C=2e-3,
        z_M=1.7e-4,
        H0=0.012,
        damping=4e-4,
        erection=2e-4,
        velocity_correction=0.3,
    )
    e = sj.Earth()
    R, g = float(e.R), float(e.g)
    k = float(sj.stiffness(d, e))
    w1, w2, _, _ = (complex(x) for x in sj.modal_coefficients(d))
    W = {"nutation": w1.real, "precession": w2.real}.get(W, W)
    T = 40.0
    A, H0, c, kap, s = 4e-3, 0.012, 4e-4, 2e-4, 0.3
    pend = 2.0 * 1.7e-4 - A / R
    q = (1 - s) * H0
    vel = 1j * q / (R * (k - 1j * kap))  # velocity term per unit v

    def rhs(t, y):
        dd, dv = y[0] + 1j * y[1], y[2] + 1j * y[3]
        acc = np.exp(1j * W * t)
        v = acc / (1j * W)
        f = (pend - 1j * kap / g) * acc + 1j * q / R * v
        ddd = (f - (c - 1j * H0) * dv - (k - 1j * kap) * dd) / A
        a = dd - vel * v
        return [dv.real, dv.imag, ddd.real, ddd.imag, np.exp(-t / T) * abs(a) ** 2 / T]

    d0 = vel / (1j * W)
    sol = scipy.integrate.solve_ivp(
        rhs,
        (0, 40 * T),
        [d0.real, d0.imag, 0.0, 0.0, 0.0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-30,
    )
    brute = sol.y[4, -1]
    assert float(sj.horizon_kernel(d, W, T)) == pytest.approx(brute, rel=1e-9)


def test_undamped_kernel_unchanged():
    # The undamped kernel is Magnus's real Lorentzians and cross term.
    d = sj.GyroPendulum(m=2.0, A=4e-3, C=2e-3, z_M=1.7e-4, H0=2.513274)
    w1, w2, c1, c2 = (float(x.real) for x in sj.modal_coefficients(d))
    T = 3000.0
    for W in (w1, w2, w1 + 1e-3, 0.5 * w2, 3.0):
        u1, u2 = (W - w1) * T, (W - w2) * T
        k11, k22 = 2 * T**2 / (1 + u1**2), 2 * T**2 / (1 + u2**2)
        DT = (w1 - w2) * T
        num = 1 / (1 + 1j * u1) + 1 / (1 - 1j * u2)
        k12 = (T**2 * num / (1 - 1j * DT)).real
        want = c1**2 * k11 + c2**2 * k22 + 2 * c1 * c2 * k12
        assert float(sj.horizon_kernel(d, W, T)) == pytest.approx(want, rel=1e-12)


def test_damped_residues_give_the_transfer_function():
    d = DESIGNS["precession damped"]
    w1, w2, c1, c2 = sj.modal_coefficients(d)
    assert float(w1.imag) > 0 and float(w2.imag) > 0
    for W in (-3.0, -1e-3, 2e-4, 0.7, 900.0):
        pf = complex(c1 / (W - w1) + c2 / (W - w2))
        G = complex(sj.transfer_function(d, W).acceleration)
        assert abs(pf - G) <= 1e-11 * abs(G)


# --- the exact band integral against the reference ---------------------------


@pytest.mark.parametrize("name", list(DESIGNS))
def test_exact_matches_the_adaptive_reference(spectrum, name):
    d = DESIGNS[name]
    got = sj.horizon_mean_squares(d, spectrum, horizon=T4H)
    ref = reference(d, spectrum, T4H)
    for b in spectrum.bands:
        # The reference's own error is about 1e-10 (two break-point grids).
        assert rel(got[b], ref[b]) < 1e-8, (name, b, float(got[b]), ref[b])


def test_stationary_variance_of_a_damped_design(spectrum):
    d = DESIGNS["heavy damping and erection"]
    got = sj.horizon_mean_squares(d, spectrum, horizon=None)
    ref = reference(d, spectrum, None)
    for b in spectrum.bands:
        assert rel(got[b], ref[b]) < 1e-8, b
    # The long-horizon limit: T -> inf approaches the stationary variance.
    long = sj.horizon_mean_squares(d, spectrum, horizon=1e9)
    for b in spectrum.bands:
        assert rel(long[b], got[b]) < 1e-4, b


def test_asymmetric_and_tabulated_bands():
    om = np.geomspace(0.2, 3.0, 40)
    dens = 0.02 * np.exp(-(np.log(om / 0.7) ** 2))
    spec = sj.MixedSpectrum(
        {
            "table": sj.TabulatedBand(om, dens, asymmetry=0.4),
            "roll": sj.WaveBand(0.3, 8.0, 2.0, asymmetry=-0.6),
            "vib": sj.LogNormalBand(0.2, 0.02, 0.3, asymmetry=0.8),
        }
    )
    for name in (
        "roll nutation",
        "roll nutation, damped",
        "light damping and erection",
    ):
        d = DESIGNS[name]
        got = sj.horizon_mean_squares(d, spec, horizon=T4H)
        ref = reference(d, spec, T4H)
        for b in spec.bands:
            assert rel(got[b], ref[b]) < 1e-8, (name, b)


def test_quadrature_method_agrees_to_its_own_accuracy(spectrum):
    # The graded panels resolve peaks of width 1/T: 1e-5 undamped, but a
    # lightly damped nutation (width Im w1 = 0.025 rad/s) only to ~1e-3.
    tolerances = {"undamped": 1e-5, "light damping and erection": 5e-3}
    for name, tol in tolerances.items():
        d = DESIGNS[name]
        ex = sj.horizon_mean_squares(d, spectrum)
        q = sj.horizon_mean_squares(d, spectrum, method="quadrature", n=32)
        for b in spectrum.bands:
            assert rel(q[b], ex[b]) < tol, (name, b)
        assert rel(q["vibration"], ex["vibration"]) > 1e-7  # not the same method
    with pytest.raises(ValueError, match="`method`"):
        sj.FrequencyObjective(spectrum, method="fast")


# --- unstable designs --------------------------------------------------------


def test_unstable_design_is_infinite_never_nan(spectrum):
    # Erection without nutation damping: the nutation grows.
    d = BASE.replace(erection=1e-2)
    assert not bool(sj.modes(d).stable)
    obj = sj.FrequencyObjective(spectrum)
    assert float(obj(d)) == math.inf
    assert all(float(v) == math.inf for v in obj.bands(d).values())
    g = jax.grad(obj)(d)
    assert all(np.isfinite(float(x)) for x in jax.tree.leaves(g))
    assert float(sj.horizon_kernel(d, 600.0, T4H)) == math.inf
    # A band of weight 0 adds nothing, also when infinite.
    only = sj.FrequencyObjective(spectrum, {"roll": 1.0})
    assert float(only(d)) == math.inf
    stable = BASE.replace(damping=1.0, erection=1e-2)
    assert math.isfinite(float(obj(stable)))


# --- gradients ---------------------------------------------------------------


@pytest.mark.parametrize(
    "field", ["z_M", "H0", "damping", "erection", "velocity_correction"]
)
def test_exact_gradient_matches_finite_differences(spectrum, field):
    obj = sj.FrequencyObjective(
        spectrum, {"manoeuvre": 1.0, "roll": 3.0, "vibration": 0.5}
    )
    f = eqx.filter_jit(obj)
    base = DESIGNS["precession damped"]
    g = jax.grad(f)(base)
    x0 = float(getattr(base, field))
    assert_derivative_close(
        float(getattr(g, field)), lambda x: f(base.replace(**{field: x})), x0, 1e-2 * x0
    )


@pytest.mark.parametrize(
    "path",
    ["roll.rms", "roll.peak_period", "vibration.period", "manoeuvre.width"],
)
def test_gradient_wrt_the_spectrum_matches_finite_differences(spectrum, path):
    # The band transform's own derivative rule (`_cauchy_sums`) carries the
    # tangents of the poles; those of a traced spectrum (its nodes and
    # weights) take another branch of the rule, checked here.
    band, field = path.split(".")
    obj = sj.FrequencyObjective(spectrum, {"manoeuvre": 1.0, "roll": 3.0})
    design = DESIGNS["precession damped"]

    def with_value(x):
        return eqx.tree_at(lambda o: getattr(o.spectrum.bands[band], field), obj, x)

    f = jax.jit(lambda x: with_value(x)(design))
    x0 = float(getattr(spectrum.bands[band], field))
    g = jax.grad(f)(jnp.asarray(x0))
    assert_derivative_close(float(g), f, x0, 1e-2 * x0)
    # Reverse mode and forward mode through the rule agree.
    np.testing.assert_allclose(jax.jacfwd(f)(jnp.asarray(x0)), g, rtol=1e-10)


# --- batches -----------------------------------------------------------------


def test_batch_in_chunks_equals_vmap(spectrum):
    obj = sj.FrequencyObjective(spectrum)
    z = jnp.linspace(1.2e-4, 2e-4, 7)
    c = jnp.linspace(0.0, 1e-2, 7)
    designs = jax.vmap(lambda z, c: BASE.replace(z_M=z, damping=c, erection=c / 10))(
        z, c
    )
    J = obj.batch(designs, chunk=3)
    np.testing.assert_allclose(J, jax.vmap(obj)(designs), rtol=1e-13)
    J2, g = obj.batch(designs, chunk=4, gradient=True)
    _, g_ref = jax.vmap(jax.value_and_grad(obj))(designs)
    np.testing.assert_allclose(J2, J, rtol=1e-13)
    np.testing.assert_allclose(g.z_M, g_ref.z_M, rtol=1e-12)
    with pytest.raises(ValueError, match="`chunk`"):
        obj.batch(designs, chunk=0)


# --- design spaces with the torques ------------------------------------------


TORQUE_SPACE = {
    "z_M/z_26": (0.5, 2.0),
    "H0": (0.5, 10.0),
    "damping": (1e-2, 1.0),
    "erection": (0.0, 1e-3),
    "velocity_correction": (0.0, 2.0),
}


def test_design_space_with_torques_round_trips():
    space = sj.DesignSpace(BASE, TORQUE_SPACE)
    assert space.linear == (False, False, False, True, True)
    theta = jnp.array([0.3, -1.2, 0.7, -0.4, 2.1])
    d = space.to_design(theta)
    assert 1e-2 < float(d.damping) < 1.0 and 0 < float(d.erection) < 1e-3
    assert 0 < float(d.velocity_correction) < 2
    np.testing.assert_allclose(space.from_design(d), theta, rtol=1e-11, atol=1e-12)
    # Linear map where the lower bound is 0: sigmoid(0) is the middle.
    mid = space.to_design(jnp.zeros(5))
    assert float(mid.erection) == pytest.approx(5e-4, rel=1e-14)
    assert float(mid.velocity_correction) == pytest.approx(1.0, rel=1e-14)
    assert float(mid.damping) == pytest.approx(0.1, rel=1e-12)  # log map


def test_gradient_through_a_torque_design_space(spectrum):
    space = sj.DesignSpace(BASE, TORQUE_SPACE)
    loss = sj.LogObjective(sj.FrequencyObjective(spectrum), space)
    f = eqx.filter_jit(loss)
    theta = jnp.array([0.3, -1.2, 0.7, -0.4, 0.1])
    g = jax.grad(f)(theta)
    for i in range(5):
        e = np.zeros(5)
        e[i] = 1.0
        assert_derivative_close(
            float(g[i]), lambda x, e=e: f(theta + (x - 0.5) * e), 0.5, 0.1
        )


def test_design_space_refuses_erection_without_damping():
    with pytest.raises(ValueError, match="nutation GROWS") as err:
        sj.DesignSpace(BASE, {"damping": (0.0, 1.0), "erection": (0.0, 1e-2)})
    assert "`damping`" in str(err.value) and "`erection`" in str(err.value)
    with pytest.raises(ValueError, match="velocity_correction"):
        sj.DesignSpace(BASE, {"velocity_correction": (0.0, 3.0)})
    with pytest.raises(ValueError, match="0 <= lower < upper"):
        sj.DesignSpace(BASE, {"damping": (-1.0, 1.0)})
    with pytest.raises(ValueError, match="0 < lower < upper"):
        sj.DesignSpace(BASE, {"H0": (0.0, 1.0)})
    # Damping alone from 0 is fine (undamped corner: neutral, not growing).
    sj.DesignSpace(BASE, {"damping": (0.0, 1.0)})
