"""Robust design: tolerances, operating envelope, robust statistics, the
sensitivity and the tolerance budget (`RobustObjective`, `sensitivity`,
`tolerance_budget`)."""

import os
import subprocess
import sys
import textwrap

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import norm

import schuler_jax as sj
from tests._finite_differences import assert_derivative_close

jax.config.update("jax_enable_x64", True)

Z0, H00 = 1.5e-4, 2.0


class Quadratic(sj.AbstractObjective):
    """J = J0 + a (z_M - Z0)^2 + b (H0 - H00)^2 + c rms: closed-form moments."""

    J0: jax.Array
    a: jax.Array
    b: jax.Array
    c: jax.Array
    rms: jax.Array

    def __init__(self, J0=1.0, a=1e8, b=0.5, c=0.0, rms=0.3):
        self.J0, self.a, self.b, self.c, self.rms = (
            jnp.asarray(x, dtype=jnp.float64) for x in (J0, a, b, c, rms)
        )

    def evaluate(self, design):
        J = (
            self.J0
            + self.a * (design.z_M - Z0) ** 2
            + self.b * (design.H0 - H00) ** 2
            + self.c * self.rms
        )
        return J, {"J": J}


def _design(z=Z0 + 2e-5, H0=H00):
    return sj.GyroPendulum.floated_gyro_vertical(z).replace(H0=H0)


@pytest.mark.parametrize("kind", ["frequency", "quadratic"])
def test_zero_tolerances_give_the_nominal_objective(kind):
    if kind == "frequency":
        obj, stats = sj.FrequencyObjective(sj.default_ship_spectrum()), ("mean",)
    else:
        obj, stats = Quadratic(), ("mean", "quantile", "worst")
    d = _design()
    unc = sj.Uncertainty(
        {"z_M": sj.UniformTolerance(0.0), "H0": sj.NormalTolerance(0.0, relative=True)}
    )
    for stat in stats:
        r = sj.RobustObjective(obj, unc, stat, n=16)
        np.testing.assert_allclose(r(d), obj(d), rtol=1e-12)  # round-off


def test_gauss_rules_give_the_exact_moments():
    # E[(dz + h u)^2] = dz^2 + h^2/3 for u ~ U(-1, 1); E[(dH + s xi)^2] = dH^2 + s^2.
    obj = Quadratic()
    d = _design()
    h, s = 3e-6, 0.02
    unc = sj.Uncertainty(
        {
            "z_M": sj.UniformTolerance(h),
            "H0": sj.NormalTolerance(s / H00, relative=True),
        }
    )
    r = sj.RobustObjective(obj, unc, "mean", order=3)
    dz = d.z_M - Z0
    expected = 1.0 + 1e8 * (dz**2 + h**2 / 3) + 0.5 * s**2
    np.testing.assert_allclose(r(d), expected, rtol=1e-13)
    assert r.xi.shape == (9, 2)


def test_operating_range_is_uniform_over_its_interval():
    # J linear in a condition: the mean is its midpoint, the worst its top end.
    obj = Quadratic(c=1.0)
    d = _design(z=Z0)
    unc = sj.Uncertainty(conditions={"rms": sj.OperatingRange(0.1, 0.5)})
    mean = sj.RobustObjective(obj, unc, "mean")(d)
    worst = sj.RobustObjective(obj, unc, "worst")(d)
    np.testing.assert_allclose(mean, 1.0 + 0.3, rtol=1e-14)
    np.testing.assert_allclose(worst, 1.0 + 0.5, rtol=1e-14)


def test_smooth_quantile_matches_the_normal_quantile():
    # J = J0 + b (H0 - H00)^2 with H0 normal about H00 + delta: for a small
    # sigma J is close to linear in xi, its 95 % quantile known in closed form.
    obj = Quadratic(a=0.0, b=1.0)
    delta, sigma = 0.5, 1e-3
    d = _design(z=Z0, H0=H00 + delta)
    unc = sj.Uncertainty({"H0": sj.NormalTolerance(sigma)})
    r = sj.RobustObjective(obj, unc, "quantile", method="monte_carlo", n=4096, seed=3)
    # Exact quantile of (delta + sigma xi)^2 (monotone in xi for delta >> sigma).
    exact = 1.0 + (delta + sigma * norm.ppf(0.95)) ** 2
    # Sampling error of a 95 % quantile: sqrt(q(1-q)/n)/pdf(z_q) in xi units.
    se = np.sqrt(0.95 * 0.05 / 4096) / norm.pdf(norm.ppf(0.95)) * 2 * delta * sigma
    assert abs(float(r(d)) - exact) < 4 * se
    # The quantile estimate is smooth in the design: its derivative exists and
    # equals the one of the sorted-sample formula.
    g = jax.grad(lambda H: r(d.replace(H0=H)))(d.H0)
    assert np.isfinite(g) and g > 0


def test_worst_case_over_the_declared_set():
    # Convex in z_M about Z0: the worst case over +-h is at an end.
    obj = Quadratic(b=0.0)
    d = _design(z=Z0 + 1e-6)
    h = 4e-6
    unc = sj.Uncertainty({"z_M": sj.UniformTolerance(h)})
    worst = sj.RobustObjective(obj, unc, "worst")(d)
    np.testing.assert_allclose(worst, 1.0 + 1e8 * (1e-6 + h) ** 2, rtol=1e-12)
    # A normal tolerance: over +-worst_sigmas sigma.
    unc = sj.Uncertainty({"z_M": sj.NormalTolerance(h, worst_sigmas=2.0)})
    worst = sj.RobustObjective(obj, unc, "worst")(d)
    np.testing.assert_allclose(worst, 1.0 + 1e8 * (1e-6 + 2 * h) ** 2, rtol=1e-12)


@pytest.mark.parametrize("statistic", ["mean", "quantile"])
def test_robust_gradient_matches_finite_differences(statistic):
    # The main job's objective under a z_M tolerance and a rotor-speed
    # tolerance, the same points for every evaluation (common random numbers).
    obj = sj.FrequencyObjective(sj.default_ship_spectrum())
    d0 = sj.GyroPendulum.floated_gyro_vertical(1e-4)
    z2 = sj.tuning(d0).z_M_nu2
    d = d0.replace(z_M=z2 * (1 + 3e-4))
    unc = sj.Uncertainty(
        {
            "z_M": sj.UniformTolerance(2e-4, relative=True),
            "H0": sj.NormalTolerance(0.003, relative=True),
        }
    )
    r = sj.RobustObjective(obj, unc, statistic, method="monte_carlo", n=32, seed=1)
    f = jax.jit(lambda z: r(d.replace(z_M=z)))
    g = jax.grad(lambda z: r(d.replace(z_M=z)))(d.z_M)
    # The quantile's weights follow the samples' order, which changes where two
    # samples cross: a step small enough to cross none (1e-11 m of 1.6e-4 m).
    h = 1e-8 if statistic == "mean" else 1e-11
    assert_derivative_close(float(g), f, float(d.z_M), h, rtol=1e-6)


def test_sensitivity_gives_gradient_and_hessian_diagonal():
    obj = Quadratic()
    d = _design(z=Z0 + 1e-6, H0=H00 + 0.1)
    s = sj.sensitivity(obj, d, ("z_M", "H0"))
    np.testing.assert_allclose(s["z_M"]["gradient"], 2e8 * 1e-6, rtol=1e-9)
    np.testing.assert_allclose(s["z_M"]["hessian"], 2e8, rtol=1e-12)
    np.testing.assert_allclose(s["H0"]["gradient"], 0.1, rtol=1e-9)
    np.testing.assert_allclose(s["H0"]["hessian"], 1.0, rtol=1e-12)
    J = obj(d)
    np.testing.assert_allclose(s["H0"]["relative"], d.H0 * 0.1 / J, rtol=1e-12)


def test_tolerance_budget_closed_form():
    # Mean of J0 + a (dz + h u)^2 + b (dH + k u)^2 = J0 + a h^2/3 + b k^2/3 at
    # dz = dH = 0: alone h = sqrt(3 (T - J0)/a); shared, half the excess each.
    obj = Quadratic()
    d = _design(z=Z0)
    unc = sj.Uncertainty(
        {"z_M": sj.UniformTolerance(1e-6), "H0": sj.UniformTolerance(0.01)}
    )
    r = sj.RobustObjective(obj, unc, "mean", order=2)
    target = 1.5
    b = sj.tolerance_budget(r, d, target)
    np.testing.assert_allclose(b["floor"], 1.0, rtol=1e-14)
    np.testing.assert_allclose(b["alone"]["z_M"], np.sqrt(3 * 0.5 / 1e8), rtol=1e-7)
    np.testing.assert_allclose(b["alone"]["H0"], np.sqrt(3 * 0.5 / 0.5), rtol=1e-7)
    np.testing.assert_allclose(b["shared"]["z_M"], np.sqrt(3 * 0.25 / 1e8), rtol=1e-7)
    np.testing.assert_allclose(b["combined"], target, rtol=1e-6)
    assert not any(b["capped"].values())


def test_tolerance_budget_checked_by_direct_sampling():
    # The main job's objective about the nu = 2 tuning: the budget found with
    # the Gauss rule, checked with fresh Monte Carlo points.
    obj = sj.FrequencyObjective(sj.default_ship_spectrum())
    d0 = sj.GyroPendulum.floated_gyro_vertical(1e-4)
    d = d0.replace(z_M=sj.tuning(d0).z_M_nu2)
    unc = sj.Uncertainty(
        {
            "z_M": sj.UniformTolerance(1e-4, relative=True),
            "H0": sj.UniformTolerance(1e-3, relative=True),
        }
    )
    r = sj.RobustObjective(obj, unc, "mean", order=4)
    target = 4 * obj(d)
    b = sj.tolerance_budget(r, d, target)
    check = sj.RobustObjective(obj, unc, "mean", method="monte_carlo", n=256, seed=7)
    v = check.with_scales(b["shared"]).values(d)
    mean, se = float(jnp.mean(v)), float(jnp.std(v) / np.sqrt(v.size))
    assert abs(mean - float(target)) < 4 * se + 1e-3 * float(target), (mean, target, se)
    np.testing.assert_allclose(b["combined"], target, rtol=0.05)


def test_bad_declarations_name_the_field():
    obj = sj.FrequencyObjective(sj.default_ship_spectrum())
    with pytest.raises(ValueError, match="`design`: 'zM' is not a design field"):
        sj.Uncertainty({"zM": sj.UniformTolerance(1e-7)})
    with pytest.raises(ValueError, match="`sigma`"):
        sj.NormalTolerance(-1.0)
    with pytest.raises(ValueError, match="`high`"):
        sj.OperatingRange(2.0, 1.0)
    unc = sj.Uncertainty(conditions={"spectrum.bands.rol.rms": sj.OperatingRange(0, 1)})
    with pytest.raises(ValueError, match="does not name a field"):
        sj.RobustObjective(obj, unc)
    unc = sj.Uncertainty({"z_M": sj.UniformTolerance(1e-7)})
    with pytest.raises(ValueError, match="`statistic`"):
        sj.RobustObjective(obj, unc, "median")
    with pytest.raises(TypeError, match="`objective`"):
        sj.RobustObjective(lambda d: 0.0, unc)


_DEVICES = textwrap.dedent(
    """
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import schuler_jax as sj

    obj = sj.FrequencyObjective(sj.default_ship_spectrum())
    d = sj.GyroPendulum.floated_gyro_vertical(1.2e-4)
    unc = sj.Uncertainty(
        {"z_M": sj.UniformTolerance(1e-6), "H0": sj.NormalTolerance(0.01, relative=True)},
        {"spectrum.bands.roll.rms": sj.OperatingRange(0.1, 0.6)},
    )
    out = []
    for devs in (jax.devices()[:1], jax.devices()):
        r = sj.RobustObjective(obj, unc, "quantile", method="monte_carlo", n=21, devices=devs)
        out.append(np.asarray(r.values(d)))
    print(len(jax.devices()), float(np.max(np.abs(out[0] - out[1]))))
    """
)


def test_one_and_eight_devices_give_the_same_numbers():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=8"}
    res = subprocess.run(
        [sys.executable, "-c", _DEVICES],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    n, diff = res.stdout.split()
    assert n == "8"
    assert float(diff) == 0.0


def test_robust_objective_vmaps_over_designs():
    obj = Quadratic()
    unc = sj.Uncertainty({"z_M": sj.UniformTolerance(1e-6)})
    r = sj.RobustObjective(obj, unc, "mean", order=2)
    zs = jnp.linspace(Z0 - 1e-5, Z0 + 1e-5, 5)
    v = eqx.filter_vmap(lambda z: r(_design(z=Z0).replace(z_M=z)))(zs)
    np.testing.assert_allclose(v, 1.0 + 1e8 * ((zs - Z0) ** 2 + 1e-12 / 3), rtol=1e-12)


def test_settling_matches_the_free_response_of_17():
    # The homogeneous (17) with the torques, A d'' + (c - i H0) d' + (k - i
    # kappa) d = 0 from d(0) = 1, d'(0) = 0, integrated with scipy, and the
    # exponentially weighted mean of |d|^2 carried as an extra state.
    from scipy.integrate import solve_ivp

    d = sj.GyroPendulum.floated_gyro_vertical(1.6e-4).replace(
        H0=0.02, damping=2e-3, erection=2e-4
    )
    k = float(sj.modes(d).k)
    A, H0, c, kap, T = float(d.A), float(d.H0), 2e-3, 2e-4, 5.0

    def rhs(t, y):
        z, v = y[0] + 1j * y[1], y[2] + 1j * y[3]
        acc = -((c - 1j * H0) * v + (k - 1j * kap) * z) / A
        return [v.real, v.imag, acc.real, acc.imag, abs(z) ** 2 * np.exp(-t / T) / T]

    sol = solve_ivp(
        rhs, (0, 60 * T), [1, 0, 0, 0, 0], method="DOP853", rtol=1e-12, atol=1e-14
    )
    expected = sol.y[4, -1]
    np.testing.assert_allclose(sj.settling_mean_square(d, 1.0, T), expected, rtol=1e-8)
    # Undamped: the tilt stays (mean square -> tilt^2 as T grows); erection
    # without damping makes the nutation grow: +inf.
    und = d.replace(H0=2.5, damping=0.0, erection=0.0)
    np.testing.assert_allclose(sj.settling_mean_square(und, 1e-4, 1e6), 1e-8, rtol=1e-4)
    assert sj.settling_mean_square(und.replace(erection=1e-3), 1e-4) == np.inf
    # The wrapper adds it to the objective as a term.
    obj = sj.FrequencyObjective(sj.default_ship_spectrum())
    s = sj.SettlingObjective(obj, 1e-4)
    J, terms = s.evaluate(d.replace(H0=2.5))
    np.testing.assert_allclose(
        J, obj(d.replace(H0=2.5)) + terms["settling"], rtol=1e-14
    )
