"""The corrector's velocity measurement error in the frequency-domain
objectives (issue #14: `VelocityErrorSpectrum`, `velocity_error_mean_square`,
`FrequencyObjective(velocity_error=...)`): the kernel against a direct
solution of (17), the noise bands against an adaptive quadrature, the
static limit, and the erection's interior optimum on a corrected design."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
from _finite_differences import assert_derivative_close

import schuler_jax as sj

EARTH = sj.Earth()
BASE = sj.GyroPendulum.floated_gyro_vertical(1e-4)
# A velocity-corrected design (s = 1 at z_M = A/(mR): insensitive to every
# acceleration but through its erection), damped and erected.
CORRECTED = BASE.replace(
    z_M=float(BASE.A / (BASE.m * EARTH.R)),
    H0=3.0,
    damping=1e-2,
    erection=1e-4,
    velocity_correction=1.0,
)
# A slow rotor (nutation about 0.25 rad/s) for the direct solutions below.
SLOW = BASE.replace(
    H0=1e-3, z_M=1e-5, damping=1e-4, erection=2e-6, velocity_correction=0.7
)
GNSS = sj.MixedSpectrum({"gnss": sj.LogNormalBand(0.05, 600.0, 1.0)})


def weighted_mean_square_from_rest(design, W0, T):
    """$\\int_0^\\infty e^{-t/T}/T\\,|d|^2 dt$ for (17) driven by the corrector's
    error $\\delta v = e^{iW_0t}$ from rest: $A d'' + (c - iH_0)d' + (k -
    i\\kappa)d = -is(H_0/R)\\delta v$, by DOP853 at rtol 1e-12 (solved for a
    unit right-hand side, scaled by $|sH_0/R|^2$: the equation is linear, and
    so the absolute tolerance is set against values of order one)."""
    A, H0, c, kap = (
        float(getattr(design, f)) for f in ("A", "H0", "damping", "erection")
    )
    s = float(design.velocity_correction)
    k = float(sj.stiffness(design, EARTH))

    def rhs(t, y):
        d, dd = y[0] + 1j * y[1], y[2] + 1j * y[3]
        ddd = (np.exp(1j * W0 * t) - (c - 1j * H0) * dd - (k - 1j * kap) * d) / A
        return [
            dd.real,
            dd.imag,
            ddd.real,
            ddd.imag,
            math.exp(-t / T) / T * abs(d) ** 2,
        ]

    sol = scipy.integrate.solve_ivp(
        rhs, (0.0, 36 * T), np.zeros(5), method="DOP853", rtol=1e-12, atol=1e-9
    )
    assert sol.success
    return (s * H0 / float(EARTH.R)) ** 2 * sol.y[4, -1]


@pytest.mark.parametrize("W0", [0.0, 0.03, -0.03, "nutation"])
def test_kernel_is_the_weighted_mean_square_of_the_direct_solution(W0):
    T = 300.0
    if W0 == "nutation":
        W0 = float(sj.complex_roots(SLOW, EARTH)[0].real)
    K = sj.horizon_kernel(SLOW, W0, T, EARTH, forcing="measurement")
    ref = weighted_mean_square_from_rest(SLOW, W0, T)
    assert ref > 0
    assert float(K) == pytest.approx(ref, rel=1e-8, abs=0)


def test_noise_band_matches_an_adaptive_quadrature():
    T = 4 * 3600.0
    band = GNSS.bands["gnss"]
    ve = sj.VelocityErrorSpectrum(0.0, GNSS)
    got = float(sj.velocity_error_mean_square(CORRECTED, ve, EARTH, horizon=T))
    kernel = jax.jit(
        lambda W: sj.horizon_kernel(CORRECTED, W, T, EARTH, forcing="measurement")
    )
    w1, w2 = (float(w.real) for w in sj.complex_roots(CORRECTED, EARTH))
    edges = np.exp(np.asarray(band._log_panels()))
    total = 0.0
    for sign in (1.0, -1.0):
        # |W| panels of the band, split at the poles of this sense.
        cuts = sorted({*edges, *(abs(p) for p in (w1, w2) if sign * p > 0)})
        cuts = [x for x in cuts if edges[0] <= x <= edges[-1]]
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            val, _ = scipy.integrate.quad(
                lambda x, s=sign: float(kernel(s * x) * band.psd(jnp.asarray(s * x))),
                a,
                b,
                epsabs=0.0,
                epsrel=1e-13,
                limit=400,
            )
            total += val
    assert got == pytest.approx(total, rel=1e-8, abs=0)


def test_bias_tends_to_the_static_offset():
    b = 0.1
    ve = sj.VelocityErrorSpectrum(b)
    k = sj.stiffness(CORRECTED, EARTH)
    s, H0 = CORRECTED.velocity_correction, CORRECTED.H0
    offset2 = (s * H0 * b / EARTH.R) ** 2 / (k**2 + CORRECTED.erection**2)
    stationary = sj.velocity_error_mean_square(CORRECTED, ve, EARTH, horizon=None)
    assert float(stationary) == pytest.approx(float(offset2), rel=1e-12, abs=0)
    # With a long memory the start's transient fades like 1/T.
    long = sj.velocity_error_mean_square(CORRECTED, ve, EARTH, horizon=1e9)
    assert float(long) == pytest.approx(float(offset2), rel=1e-4, abs=0)


def test_no_corrector_no_effect_and_validation():
    ve = sj.VelocityErrorSpectrum(0.1, GNSS)
    uncorrected = CORRECTED.replace(velocity_correction=0.0)
    assert float(sj.velocity_error_mean_square(uncorrected, ve, EARTH)) == 0.0
    spectrum = sj.default_ship_spectrum()
    plain = sj.FrequencyObjective(spectrum)
    with_ve = sj.FrequencyObjective(spectrum, velocity_error=ve)
    J0, b0 = plain.evaluate(CORRECTED)
    J1, b1 = with_ve.evaluate(CORRECTED)
    assert float(J1 - J0) == pytest.approx(
        float(b1["velocity error"]), rel=1e-12, abs=0
    )
    assert float(b1["velocity error"]) > 0
    assert set(b1) == {*b0, "velocity error"}
    zero_weight = sj.FrequencyObjective(
        spectrum, {"roll": 1.0, "velocity error": 0.0}, velocity_error=ve
    )
    assert float(zero_weight(CORRECTED)) == pytest.approx(
        float(b1["roll"]), rel=1e-12, abs=0
    )
    with pytest.raises(ValueError, match="`bias`"):
        sj.VelocityErrorSpectrum(-0.1)
    with pytest.raises(ValueError, match="`bias`"):
        sj.VelocityErrorSpectrum(float("nan"))
    with pytest.raises(ValueError, match="`noise`"):
        sj.VelocityErrorSpectrum(0.1, GNSS.bands["gnss"])
    with pytest.raises(ValueError, match="`velocity_error`"):
        sj.FrequencyObjective(spectrum, velocity_error=0.1)
    with pytest.raises(ValueError, match="`forcing`"):
        sj.horizon_kernel(CORRECTED, 0.1, 100.0, EARTH, forcing="velocity")


def corrected_objective():
    ve = sj.VelocityErrorSpectrum(0.05, GNSS)
    inner = sj.FrequencyObjective(sj.default_ship_spectrum(), velocity_error=ve)
    return sj.SettlingObjective(inner, 1e-4)


def test_erection_has_an_interior_optimum_on_a_corrected_design():
    # Without erection the corrected gyro drifts with the velocity error; with
    # too much it follows the apparent vertical in manoeuvres.
    obj = eqx.filter_jit(corrected_objective())
    kappas = np.geomspace(1e-6, 1e-2, 9)
    J = np.array([float(obj(CORRECTED.replace(erection=k))) for k in kappas])
    i = int(np.argmin(J))
    assert 0 < i < len(kappas) - 1
    assert J[i] < 0.6 * J[0] and J[i] < 0.1 * J[-1]
    dJ = jax.grad(lambda k: obj(CORRECTED.replace(erection=k)))
    assert float(dJ(kappas[i - 1])) < 0 < float(dJ(kappas[i + 1]))


@pytest.mark.parametrize("field", ["erection", "velocity_correction"])
def test_gradient_matches_finite_differences(field):
    ve = sj.VelocityErrorSpectrum(0.05, GNSS)
    f = jax.jit(
        lambda x: sj.velocity_error_mean_square(
            CORRECTED.replace(**{field: x}), ve, EARTH
        )
    )
    x0 = float(getattr(CORRECTED, field))
    g = jax.grad(f)(jnp.asarray(x0))
    assert_derivative_close(float(g), lambda x: f(jnp.asarray(x)), x0, 1e-2 * x0)
