"""Plots of the linear model: labelled axes with units, and plotted data equal
to the library's values (not snapshots)."""

import functools

import diffrax
import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

import schuler_jax as sj  # noqa: E402
from schuler_jax import (  # noqa: E402  # noqa: E402
    linear_closed_form,
    plot_bode,
    plot_linear_solution,
    quasi_steady_state,
    simulate_linear,
    transfer_function,
)

ARCSEC = 180 * 3600 / np.pi
_transfer = jax.jit(transfer_function)


@functools.cache
def gyro(mistune=0.0, omega=30.0):
    """A gyro with nutation `omega` [rad/s], tuned at nu = 2 unless mistuned."""
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=4e-3 * omega)
    return g.replace(z_M=jax.jit(sj.tuning)(g).z_M_nu2 * (1 + mistune))


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _line(ax, label):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(found) == 1, [ln.get_label() for ln in ax.get_lines()]
    return found[0]


# --- Bode ---------------------------------------------------------------------


def test_bode_data_are_the_transfer_function():
    d, other = gyro(), gyro(mistune=0.1)
    T = np.logspace(-2, 5, 57)
    fig = plot_bode(d, periods=T, compare=other, labels=("tuned", "mistuned"))
    assert isinstance(fig, matplotlib.figure.Figure)
    ax_m, ax_p = fig.axes
    W = 2 * np.pi / T
    for dsg, label in ((d, "tuned"), (other, "mistuned")):
        for sense, sign in (("W > 0", 1.0), ("W < 0", -1.0)):
            tf = _transfer(dsg, jnp.asarray(sign * W))
            for part in ("total", "velocity", "acceleration"):
                G = np.asarray(getattr(tf, part))
                ln = _line(ax_m, f"{label} {part}, {sense}")
                np.testing.assert_array_equal(ln.get_xdata(), T)
                np.testing.assert_allclose(ln.get_ydata(), np.abs(G), rtol=1e-9)
                ph = _line(ax_p, f"{label} {part}, {sense}").get_ydata()
                np.testing.assert_allclose(ph, np.angle(G, deg=True), atol=1e-12)
    # The two senses really differ for a gyro (a swap would be caught).
    pos = _line(ax_m, "tuned acceleration, W > 0").get_ydata()
    neg = _line(ax_m, "tuned acceleration, W < 0").get_ydata()
    assert np.max(np.abs(np.log(pos / neg))) > 1.0


def test_bode_axes_and_mode_markers():
    d = gyro()
    fig = plot_bode(d)
    ax_m, ax_p = fig.axes
    assert ax_m.get_xscale() == "log" and ax_m.get_yscale() == "log"
    assert "[rad/(m/s$^2$)]" in ax_m.get_ylabel()
    assert "[deg]" in ax_p.get_ylabel()
    assert "[s]" in ax_p.get_xlabel()
    assert ax_m.get_title()
    assert ax_m.get_legend() is not None
    md = sj.modes(d)
    # Vertical lines: x-data constant at the two mode periods.
    vx = sorted(
        float(ln.get_xdata()[0])
        for ln in ax_m.get_lines()
        if len(set(np.asarray(ln.get_xdata(), float))) == 1
    )
    np.testing.assert_allclose(
        vx, sorted([float(md.period_nutation), float(md.period_precession)])
    )
    # Tuned at nu = 2: no resonance of the acceleration part at the precession
    # period on the clockwise side, unlike the 10 % mistuned design.
    T = np.asarray([float(md.period_precession)])
    fig = plot_bode(d, periods=np.r_[T * 0.999, T * 1.001], parts=("acceleration",))
    near = _line(fig.axes[0], "design acceleration, W < 0").get_ydata()
    assert np.all(np.isfinite(near)) and np.ptp(np.log(near)) < 1e-2


def test_bode_bad_input():
    with pytest.raises(ValueError, match="`periods`"):
        plot_bode(gyro(), periods=[-1.0, 2.0])
    with pytest.raises(ValueError, match="`parts`"):
        plot_bode(gyro(), parts=("phase",))


# --- deviations ---------------------------------------------------------------


@pytest.fixture(scope="module")
def at_rest():
    return sj.AtRest(lat=45.0)


@pytest.fixture(scope="module")
def closed(at_rest):
    # Start 1e-5 rad off the quasi-steady state, so the free term is non-zero.
    d0, _ = quasi_steady_state(gyro(), at_rest, 0.0)
    ts = jnp.linspace(0.0, 1200.0, 61)
    return linear_closed_form(gyro(), at_rest, ts, d0=d0 + 1e-5, panels=8)


def test_deviation_transported_data(closed):
    fig = plot_linear_solution(closed, frame="transported", units="urad")
    axes = np.asarray(fig.axes).reshape(2, 2)
    t = np.asarray(closed.ts) / 60
    for row, part in enumerate((np.real, np.imag)):
        ln = _line(axes[row, 0], "total $d$")
        np.testing.assert_allclose(ln.get_xdata(), t)
        np.testing.assert_allclose(
            ln.get_ydata(), part(np.asarray(closed.d)) * 1e6, rtol=1e-14
        )
        acc = _line(axes[row, 1], "acceleration term 2 (precession)").get_ydata()
        np.testing.assert_allclose(
            acc, part(np.asarray(closed.acceleration_term_2)) * 1e6, rtol=1e-14
        )
        assert "free oscillation" in [ln.get_label() for ln in axes[row, 1].lines]
        assert "[µrad]" in axes[row, 0].get_ylabel()
    assert axes[1, 0].get_xlabel() == "time [min]"
    assert fig._suptitle is not None


def test_deviation_east_north_rotates_by_psi(closed, at_rest):
    fig = plot_linear_solution(closed, motion=at_rest, split=False)
    (ax_e, ax_n) = fig.axes
    # AtRest: psi = -Omega t sin(lat), in closed form.
    psi = -float(sj.Earth().Omega) * np.asarray(closed.ts) * np.sin(np.pi / 4)
    d_en = np.exp(1j * psi) * np.asarray(closed.d) * ARCSEC
    np.testing.assert_allclose(_line(ax_e, "total $d$").get_ydata(), d_en.real)
    np.testing.assert_allclose(_line(ax_n, "total $d$").get_ydata(), d_en.imag)
    assert "East" in ax_e.get_ylabel() and "[arcsec]" in ax_e.get_ylabel()
    assert "North" in ax_n.get_ylabel()
    # Earth-rate error at rest, 45 deg: d_N ~ Omega cos(lat) / omega_S (0.0416
    # rad); the acceleration term adds 0.3 % (in the transported frame the
    # Earth-rate forcing turns at Omega sin(lat), 4 % of omega_S).
    earth = sj.Earth()
    expect = float(earth.Omega * np.cos(np.pi / 4) / earth.schuler_frequency)
    np.testing.assert_allclose(np.median(d_en.imag) / ARCSEC, expect, rtol=1e-2)


def test_deviation_linear_solution_east_north(at_rest):
    sol = simulate_linear(
        gyro(),
        at_rest,
        0.0,
        600.0,
        saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, 600.0, 31)),
    )
    fig = plot_linear_solution(sol)
    axes = np.asarray(fig.axes).reshape(2, 2)
    d_en = np.asarray(sol.d_east_north) * ARCSEC
    np.testing.assert_allclose(_line(axes[0, 0], "total $d$").get_ydata(), d_en.real)
    np.testing.assert_allclose(_line(axes[1, 0], "total $d$").get_ydata(), d_en.imag)
    # The split terms are rotated by the same psi: velocity + acceleration +
    # free = total, in East/North too.
    parts = [
        _line(axes[1, 0], "velocity term $iH_0v/(Rk)$").get_ydata(),
        _line(axes[1, 1], "acceleration term (sum)").get_ydata(),
    ]
    np.testing.assert_allclose(sum(parts), d_en.imag, rtol=1e-9)


def test_deviation_bad_input(closed):
    with pytest.raises(ValueError, match="`units`"):
        plot_linear_solution(closed, units="deg")
    with pytest.raises(ValueError, match="`frame`"):
        plot_linear_solution(closed, frame="ned")
    with pytest.raises(ValueError, match="`motion`"):
        plot_linear_solution(closed, frame="east_north")
