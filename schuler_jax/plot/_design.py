"""Plots of a design optimisation: an objective's landscape over $(z_M, H_0)$
with the Schuler tunings and an optimiser's path, and the tuning curves
$z_M(H_0)$. Both read the dataset of `objective_landscape`.

matplotlib is imported lazily; every function returns the `Figure`.
"""

import numpy as np

# arcsec per rad.
_ARCSEC = 180 * 3600 / np.pi


def _figure(**kw):
    import matplotlib.pyplot as plt

    return plt.subplots(**kw)


def _path_points(path):
    """(z_M, H0) arrays of a pair of arrays, or of a batch of designs."""
    z, h = path if isinstance(path, tuple | list) else (path.z_M, path.H0)
    return np.asarray(z), np.asarray(h)


def plot_landscape(
    ds,
    variable: str = "objective_rms",
    *,
    path=None,
    path_label: str = "optimiser path",
    colorbar_label: str = "rms acceleration-induced deviation [arcsec]",
    title: str | None = None,
):
    """An objective's landscape over $(z_M, H_0)$ on log axes, in arc-seconds,
    with the exact Schuler tuning (25) for $\\nu = 2$ (white line), the
    fast-gyro tuning (26) (dotted) and an optimiser's path ending in a star.

    **Arguments:**

    - `ds`: the dataset of `objective_landscape` (dims `design.z_M`,
        `design.H0`, tunings `z_M_nu2`, `z_M_fast_gyro` along `design.H0`).
    - `variable`: the variable drawn [rad] (default `objective_rms`).
    - `path`: the optimiser's path, a batch of designs (fields `z_M`, `H0`) or
        a pair of arrays `(z_M [m], H0 [kg m^2/s])`; its last point is the
        optimum.
    - `path_label`: the path's legend entry.
    - `colorbar_label`, `title`: labels.

    **Returns:** the matplotlib `Figure`.
    """
    from matplotlib.colors import LogNorm

    Z = np.asarray(ds["design.z_M"])
    H = np.asarray(ds["design.H0"])
    # pcolormesh wants rows along H0.
    vals = np.asarray(ds[variable].transpose("design.H0", "design.z_M")) * _ARCSEC
    fig, ax = _figure(figsize=(7, 5))
    pc = ax.pcolormesh(Z * 1e6, H, vals, norm=LogNorm(), shading="auto", cmap="viridis")
    fig.colorbar(pc, ax=ax, label=colorbar_label)
    ax.plot(
        np.asarray(ds["z_M_nu2"]) * 1e6,
        H,
        "w-",
        lw=1.5,
        label="exact Schuler tuning (25), nu = 2",
    )
    ax.plot(
        np.asarray(ds["z_M_fast_gyro"]) * 1e6,
        H,
        "w:",
        lw=1.2,
        label="fast-gyro tuning (26)",
    )
    if path is not None:
        pz, ph = _path_points(path)
        ax.plot(pz * 1e6, ph, "r.-", ms=4, lw=1, label=path_label)
        ax.plot(pz[-1] * 1e6, ph[-1], "r*", ms=14, label="optimum")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("centre-of-mass distance below suspension z_M [um]")
    ax.set_ylabel("rotor angular momentum H0 [kg m^2/s]")
    ax.set_title(title or "Objective landscape")
    ax.legend(loc="lower right", fontsize=8)
    return fig


def plot_tuning_curves(
    ds,
    *,
    mark=None,
    mark_label: str = "optimum",
    title: str = "Schuler tuning curves",
):
    """The tunings $z_M(H_0)$ of a landscape's base design: the exact
    $\\nu = 2$ root of (25), the paper's quadratic, the fast-gyro tuning (26),
    and the body pendulum's $A/(mR)$ (11), on log axes.

    **Arguments:**

    - `ds`: the dataset of `objective_landscape`.
    - `mark`: a design (fields `z_M`, `H0`) to mark with a star, e.g. the
        optimum.
    - `mark_label`, `title`: labels.

    **Returns:** the matplotlib `Figure`.
    """
    H = np.asarray(ds["design.H0"])
    fig, ax = _figure(figsize=(6.5, 4.5))
    for k, style, label in (
        ("z_M_nu2", "-", "exact nu = 2 root of (25)"),
        ("z_M_quadratic", "--", "paper's quadratic"),
        ("z_M_fast_gyro", ":", "fast gyro (26)"),
    ):
        ax.loglog(H, np.asarray(ds[k]) * 1e6, style, label=label)
    ax.axhline(
        float(ds["z_M_body_pendulum"]) * 1e6,
        color="k",
        lw=0.8,
        label="body pendulum (11), A/(mR)",
    )
    if mark is not None:
        ax.plot(float(mark.H0), float(mark.z_M) * 1e6, "r*", ms=12, label=mark_label)
    ax.set_xlabel("rotor angular momentum H0 [kg m^2/s]")
    ax.set_ylabel("tuned z_M [um]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return fig


__all__ = ["plot_landscape", "plot_tuning_curves"]
