"""Plots of carrier tracks and disturbance spectra (matplotlib, Agg-safe)."""

import jax
import jax.numpy as jnp
import numpy as np

from ..carrier import AbstractMotion, MixedSpectrum

# Module level, so repeated plots of the same kind of motion compile once.
_horizontal_many = jax.jit(jax.vmap(lambda m, t: m.horizontal(t), (None, 0)))


def _axes(ax):
    if ax is not None:
        return ax
    # Imported lazily: without a display pyplot falls back to Agg by itself.
    import matplotlib.pyplot as plt

    _, ax = plt.subplots(figsize=(6, 4.5))
    return ax


def plot_track(motions, times, labels=None, ax=None):
    """Track(s) of A on a latitude/longitude plot.

    **Arguments:**

    - `motions`: an `AbstractMotion` or a sequence of them.
    - `times`: sample times [s].
    - `labels`: legend labels (default: class names).
    - `ax`: matplotlib axes (default: a new figure).

    **Returns:** the axes.
    """
    if isinstance(motions, AbstractMotion):
        motions = [motions]
    labels = labels or [type(m).__name__ for m in motions]
    ax = _axes(ax)
    times = jnp.asarray(times, dtype=float)
    for m, label in zip(motions, labels, strict=True):
        h = _horizontal_many(m, times)
        lon = np.rad2deg(np.unwrap(np.asarray(h.lon)))
        lat = np.rad2deg(np.asarray(h.lat))
        ax.plot(lon, lat, label=label)
        ax.plot(lon[:1], lat[:1], "o", color=ax.lines[-1].get_color())
    ax.set_xlabel("longitude [deg E]")
    ax.set_ylabel("latitude [deg N]")
    ax.set_title("Track of the suspension point (start: dot)")
    # Equal ground distances at the mean latitude.
    lat_mean = float(np.mean([np.asarray(ln.get_ydata()).mean() for ln in ax.lines]))
    ax.set_aspect(1 / max(np.cos(np.deg2rad(lat_mean)), 1e-3), adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return ax


def plot_spectrum(spectrum: MixedSpectrum, n: int = 400, ax=None):
    """Two-sided circular acceleration PSD on log-log axes, both senses of
    polarisation (W > 0 anticlockwise, W < 0 clockwise) against |W|.

    **Arguments:**

    - `spectrum`: a spectrum of named `bands`, a `MixedSpectrum` (each band's
        support sets the plotted range and carries its name).
    - `n`: points per band.
    - `ax`: matplotlib axes (default: a new figure).

    **Returns:** the axes.
    """
    ax = _axes(ax)
    lows, highs = [], []
    for band in spectrum.bands.values():
        e = np.asarray(band._log_panels())
        lows.append(e[0])
        highs.append(e[-1])
    w = np.exp(np.linspace(min(lows), max(highs), n * len(lows)))
    wj = jnp.asarray(w)
    pos = np.asarray(spectrum.psd(wj))
    neg = np.asarray(spectrum.psd(-wj))
    ax.loglog(w, np.where(pos > 0, pos, np.nan), label="W > 0 (anticlockwise)")
    ax.loglog(w, np.where(neg > 0, neg, np.nan), "--", label="W < 0 (clockwise)")
    for name, band in spectrum.bands.items():
        e = np.exp(np.asarray(band._log_panels()))
        wc = float(np.sqrt(e[0] * e[-1]))
        ax.annotate(name, (wc, float(np.nanmax(pos[(w > e[0]) & (w < e[-1])]))))
    ax.set_xlabel("angular frequency |W| [rad/s]")
    ax.set_ylabel("PSD of horizontal acceleration [(m/s$^2$)$^2$/(rad/s)]")
    ax.set_title(
        f"Disturbance spectrum (rms {float(jnp.sqrt(spectrum.variance())):.3g} m/s$^2$)"
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return ax


__all__ = ["plot_spectrum", "plot_track"]
