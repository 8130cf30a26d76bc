"""Disturbance spectra: normalisation, quadrature, realisations, batching."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj


@pytest.fixture(scope="module")
def ship():
    return sj.default_ship_spectrum()


def test_band_quadrature_reproduces_variance(ship):
    # Per-band log-frequency Gauss-Legendre integrates psd to the band variance,
    # over both senses of polarisation.
    for band in ship.bands.values():
        W, w = band.quadrature_nodes(32)
        assert jnp.all(W[: W.shape[0] // 2] > 0) and jnp.all(W[W.shape[0] // 2 :] < 0)
        assert abs(jnp.sum(w * band.psd(W)) / band.variance() - 1) < 1e-8
    W, w = sj.frequency_grid(ship, 32)
    total = sj.band_integral(ship, lambda W: jnp.ones_like(W))
    assert abs(total / ship.variance() - 1) < 1e-8
    assert abs(ship.variance() - (0.05**2 + 0.3**2 + 0.2**2)) < 1e-15
    # Realistic band placement [rad/s]: manoeuvres 5-60 min, roll 5-20 s,
    # vibration tens to hundreds of Hz.
    peak = lambda b: float(W[jnp.argmax(w * b.psd(W) / W)])
    W, w = ship.bands["manoeuvre"].quadrature_nodes(32)
    assert 2 * np.pi / 3600 < peak(ship.bands["manoeuvre"]) < 2 * np.pi / 300
    W, w = ship.bands["roll"].quadrature_nodes(32)
    assert 2 * np.pi / 20 < peak(ship.bands["roll"]) < 2 * np.pi / 5
    W, w = ship.bands["vibration"].quadrature_nodes(32)
    assert 2 * np.pi * 10 < peak(ship.bands["vibration"]) < 2 * np.pi * 500


def test_pierson_moskowitz_closed_form():
    # gamma = 1: the normalised shape's CDF is exp(-5/4 (w_p/w)^4).
    band = sj.WaveBand(1.0, peak_period=8.0, gamma=1.0)
    wp = 2 * np.pi / 8.0
    x, wt = np.polynomial.legendre.leggauss(64)
    for w_hi in (0.8 * wp, wp, 2 * wp):
        lo = 0.3 * wp
        nodes = 0.5 * (lo + w_hi) + 0.5 * (w_hi - lo) * x
        cdf = np.sum(
            0.5 * (w_hi - lo) * wt * np.asarray(band.shape(jnp.asarray(nodes)))
        )
        exact = np.exp(-1.25 * (wp / w_hi) ** 4) - np.exp(-1.25 / 0.3**4)
        assert abs(cdf - exact) < 1e-10
    # Two-sided symmetric: S(W) = S(-W) = p(|W|)/2 rms^2.
    assert band.psd(jnp.asarray(wp)) == band.psd(jnp.asarray(-wp))
    assert abs(band.psd(jnp.asarray(wp)) - 0.5 * band.shape(jnp.asarray(wp))) < 1e-15
    # Asymmetry moves power to one sense, total unchanged.
    lop = sj.LogNormalBand(1.0, 10.0, 0.3, asymmetry=0.5)
    W, w = lop.quadrature_nodes(32)
    half = W.shape[0] // 2
    s = w * lop.psd(W)
    assert abs(jnp.sum(s[:half]) - 0.75) < 1e-9 and abs(jnp.sum(s[half:]) - 0.25) < 1e-9


def test_tabulated_band_and_bad_density():
    om = jnp.linspace(0.5, 1.5, 11)
    band = sj.TabulatedBand(om, jnp.ones(11))
    assert abs(band.variance() - 1.0) < 1e-14
    W, w = band.quadrature_nodes()
    assert abs(jnp.sum(w * band.psd(W)) - 1.0) < 1e-14
    with pytest.raises(ValueError, match="`density`"):
        sj.TabulatedBand(om, jnp.ones(11).at[3].set(-1.0))
    with pytest.raises(ValueError, match="`omega`"):
        sj.TabulatedBand(om[::-1], jnp.ones(11))
    with pytest.raises(ValueError, match="`rms`"):
        sj.LogNormalBand(-0.1, 100.0)
    with pytest.raises(ValueError, match="`period`"):
        sj.LogNormalBand(0.1, -100.0)
    with pytest.raises(ValueError, match="`asymmetry`"):
        sj.WaveBand(0.1, asymmetry=2.0)


def test_realisation_variance_and_seed(ship):
    # Ensemble at fixed t: each |a(t)|^2 of a Gaussian multi-sine is
    # exponential with mean = integral of S, so M samples have sd mean/sqrt(M).
    M = 200
    keys = jax.random.split(jax.random.PRNGKey(1), M)
    t = jnp.asarray([0.0, 123.4])
    a = jax.jit(jax.vmap(lambda k: sj.realise(ship, k, t, n_lines=64)))(keys)
    mean = jnp.mean(jnp.abs(a) ** 2)
    var = ship.variance()
    # 2M (nearly independent) samples; 4 standard errors
    assert abs(mean - var) < 4 * var / np.sqrt(2 * M)
    # One long record of the roll band: the time average equals sum |c_k|^2
    # (up to cross terms), which matches the band variance within its own
    # statistical error sqrt(sum (S dW)^2).
    roll = sj.MixedSpectrum({"roll": ship.bands["roll"]})
    ms = sj.realise_lines(roll, jax.random.PRNGKey(7), n_lines=256)
    times = jnp.linspace(0.0, 20000.0, 20001)
    x = jax.jit(jax.vmap(ms.acceleration))(times)
    sample = jnp.mean(jnp.abs(x) ** 2)
    lines = jnp.abs(ms.c) ** 2
    assert abs(sample / jnp.sum(lines) - 1) < 0.03
    err = jnp.sqrt(jnp.sum(lines**2))
    assert abs(sample - roll.variance()) < 4 * err
    # Same seed, same realisation; another seed, another.
    a1 = sj.realise(ship, jax.random.PRNGKey(3), t)
    a2 = sj.realise(ship, jax.random.PRNGKey(3), t)
    a3 = sj.realise(ship, jax.random.PRNGKey(4), t)
    assert jnp.all(a1 == a2) and not jnp.allclose(a1, a3)
    # Fixed amplitudes: the line power is the Riemann sum of S, exactly.
    fixed = sj.realise_lines(roll, jax.random.PRNGKey(7), 256, random_amplitudes=False)
    assert abs(jnp.sum(jnp.abs(fixed.c) ** 2) / roll.variance() - 1) < 0.05


def test_multisine_exact_integrals(ship):
    ms = sj.realise_lines(ship, jax.random.PRNGKey(0), n_lines=8)
    t = jnp.asarray(17.0)
    # d/dt velocity = acceleration, d/dt displacement = velocity (complex,
    # differentiated as real and imaginary parts).
    re = lambda f: lambda s: jnp.stack([jnp.real(f(s)), jnp.imag(f(s))])
    np.testing.assert_allclose(
        jax.jacfwd(re(ms.velocity))(t), re(ms.acceleration)(t), rtol=1e-10
    )
    np.testing.assert_allclose(
        jax.jacfwd(re(ms.displacement))(t), re(ms.velocity)(t), rtol=1e-10
    )
    # The realisation drives a motion: the Earth-relative displacement of A.
    m = sj.Composite(sj.AtRest(45.0), (sj.GeographicDisturbance(ms),))
    r = jax.jit(lambda m, t: m.position(t))(m, t)
    assert abs(jnp.linalg.norm(r) - m.earth.R) < 1e-6


def test_jit_vmap_grad_over_spectrum_parameters():
    rms = jnp.asarray([0.1, 0.2, 0.4])
    f = jax.jit(
        jax.vmap(
            lambda r: (
                sj.default_ship_spectrum(roll_rms=r).variance(),
                sj.default_ship_spectrum(roll_rms=r).psd(jnp.asarray([0.6, -0.6])),
            )
        )
    )
    var, psd = f(rms)
    np.testing.assert_allclose(var, 0.05**2 + rms**2 + 0.2**2, rtol=1e-14)
    np.testing.assert_allclose(
        psd[:, 0] / rms**2, psd[0, 0] / 0.01 * jnp.ones(3), rtol=1e-6
    )
    # Differentiable levels: d(total)/d(roll rms) = 2 rms; a shape parameter
    # too, against central differences.
    g = jax.jit(jax.grad(lambda r: sj.default_ship_spectrum(roll_rms=r).variance()))(
        0.3
    )
    assert abs(g - 0.6) < 1e-14
    p = jax.jit(lambda T: sj.WaveBand(0.3, T).psd(jnp.asarray(0.7)))
    gT = jax.jit(jax.grad(p))(10.0)
    fd = (p(10.0 + 1e-4) - p(10.0 - 1e-4)) / 2e-4
    assert abs(gT - fd) < 1e-6 * abs(fd)
    scaled = sj.default_ship_spectrum().scaled(vibration=2.0)
    assert abs(scaled.band_variances()["vibration"] - 0.16) < 1e-15


def test_plot_spectrum(tmp_path, ship):
    import matplotlib

    matplotlib.use("Agg")
    from schuler_jax import plot_spectrum

    ax = plot_spectrum(ship, n=50)
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert "[rad/s]" in ax.get_xlabel() and "(m/s" in ax.get_ylabel()
    ax.figure.savefig(tmp_path / "spectrum.png")
