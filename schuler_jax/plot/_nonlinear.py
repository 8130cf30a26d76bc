"""Plots of nonlinear solutions: the 3-D cone of the axis, and deviations
side by side (for the nonlinear-vs-linear comparison).

matplotlib is imported lazily, so the library does not need a display.
"""

import numpy as np


def _axes3d(ax):
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(6, 6))
        ax = fig.add_subplot(projection="3d")
    return ax


def plot_cone(
    sol, *, ax=None, magnify: float | None = None, spokes: int = 24, color="C0"
):
    """The cone swept by the axis e(t) about the local vertical, in local
    East/North/Up axes (the frame that follows the vertical, so nutation and
    precession are what is left).

    The tip of e is drawn at $(d_E, d_N) \\cdot$ `magnify` horizontally and at
    height 1; `spokes` lines from the suspension point (the origin) to the tip
    show the cone. Nutation appears as small loops on the precession circle.

    **Arguments:**

    - `sol`: a `NonlinearSolution`.
    - `ax`: a 3-D matplotlib axis (created if `None`).
    - `magnify`: horizontal magnification; default so that the largest
        deviation is drawn at 0.5.
    - `spokes`: number of cone generators drawn.
    - `color`: matplotlib colour.

    **Returns:** the axis.
    """
    ax = _axes3d(ax)
    d = np.asarray(sol.deviation)
    if magnify is None:
        peak = float(np.max(np.abs(d))) if d.size else 0.0
        magnify = 0.5 / peak if peak > 0 else 1.0
    x, y = magnify * np.real(d), magnify * np.imag(d)
    # Height: the vertical component of e, to second order 1 - |d|^2/2.
    z = np.asarray(np.sum(np.asarray(sol.e) * np.asarray(sol.n), axis=-1))
    ax.plot(x, y, z, color=color, lw=0.8)
    for i in np.linspace(0, len(x) - 1, min(spokes, len(x))).astype(int):
        ax.plot([0, x[i]], [0, y[i]], [0, z[i]], color=color, lw=0.4, alpha=0.5)
    ax.plot([0, 0], [0, 0], [0, 1], color="k", lw=1.0)  # the true vertical
    ax.set_xlabel(f"East deviation x {magnify:.3g}")
    ax.set_ylabel(f"North deviation x {magnify:.3g}")
    ax.set_zlabel("Up")
    ax.set_title("Axis cone about the local vertical")
    return ax


def plot_deviation_curves(
    curves: dict, *, ax=None, component: str = "both", unit="urad"
):
    """The horizontal deviations of several runs as curves on common axes
    (e.g. the nonlinear model (8) and the linear one (17) on one scenario,
    Magnus (1966)), from `(ts, deviation)` pairs of any model. For one linear
    solution with the terms of (24), `plot_linear_solution`.

    `plot_deviations` is its former name, kept as an alias.

    **Arguments:**

    - `curves`: `{label: (ts, deviation)}` with `deviation` complex
        $d_E + i d_N$ [rad] (e.g. `(sol.ts, sol.deviation)`).
    - `ax`: a matplotlib axis (created if `None`).
    - `component`: `"east"`, `"north"`, `"both"` or `"abs"`.
    - `unit`: `"rad"`, `"mrad"` or `"urad"`.

    **Returns:** the axis.
    """
    import matplotlib.pyplot as plt

    scale = {"rad": 1.0, "mrad": 1e3, "urad": 1e6}[unit]
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 4))
    for i, (label, (ts, dev)) in enumerate(curves.items()):
        t = np.asarray(ts) / 60.0
        dev = np.asarray(dev) * scale
        c = f"C{i}"
        if component in ("east", "both"):
            ax.plot(t, dev.real, color=c, label=f"{label}: east")
        if component in ("north", "both"):
            ax.plot(t, dev.imag, color=c, ls="--", label=f"{label}: north")
        if component == "abs":
            ax.plot(t, np.abs(dev), color=c, label=label)
    ax.set_xlabel("t [min]")
    ax.set_ylabel(f"deviation [{unit}]")
    ax.legend(fontsize="small")
    return ax


_TERMS = (
    ("difference", "(8) - (17), total", "k", "-"),
    ("speed", "stiffness change |v|^2/(gR)", "C0", "-"),
    ("heave", "heave modulation of k", "C1", "-"),
    ("higher_order", "terms of order |d|^2", "C2", "-"),
    ("frame_twist", "East/North frame twist (if mixed)", "C3", "--"),
)


def plot_comparison(cmp, *, unit: str = "urad", title: str | None = None):
    """The nonlinear-vs-linear comparison of `compare_models` in two panels:
    the East and North deviation of (8) and (17) against time, and the size of
    each effect (17) drops (Magnus 1966; physics.md) on a log scale, with the
    frame-twist error of using (17) in East/North axes dashed.

    **Arguments:**

    - `cmp`: a `ModelComparison`.
    - `unit`: `"rad"`, `"mrad"` or `"urad"` for the top panel.
    - `title`: figure title (default: a description of the panels).

    **Returns:** the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    scale = {"rad": 1.0, "mrad": 1e3, "urad": 1e6}[unit]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    t = np.asarray(cmp.ts) / 60.0
    for label, dev, c in (
        ("nonlinear (8)", cmp.nonlinear, "C0"),
        ("linear (17)", cmp.linear, "C1"),
    ):
        dev = np.asarray(dev) * scale
        top.plot(t, dev.real, color=c, label=f"{label}: east")
        top.plot(t, dev.imag, color=c, ls="--", label=f"{label}: north")
    top.set_ylabel(f"deviation [{unit}]")
    top.legend(fontsize="small", ncol=2)
    top.grid(alpha=0.3)
    floor = 1e-300
    for name, label, c, ls in _TERMS:
        mag = np.abs(np.asarray(getattr(cmp, name)))
        bottom.semilogy(t, np.maximum(mag, floor), color=c, ls=ls, label=label)
    peak = max(float(np.max(np.abs(np.asarray(cmp.linear)))), 1e-300)
    bottom.set_ylim(peak * 1e-12, peak * 2)
    bottom.set_xlabel("t [min]")
    bottom.set_ylabel("|term| [rad]")
    bottom.legend(fontsize="small")
    bottom.grid(alpha=0.3, which="both")
    fig.suptitle(
        title or "Nonlinear (8) vs linear (17): deviations (top), what (17) drops"
    )
    fig.tight_layout()
    return fig


# The name before `plot_deviation_curves`.
plot_deviations = plot_deviation_curves


__all__ = ["plot_comparison", "plot_cone", "plot_deviation_curves", "plot_deviations"]
