"""Plots of the linear model (17): deviations in time, and Bode plots of the
transfer function for both senses of circular polarisation.

matplotlib is imported lazily (without a display pyplot falls back to Agg), and
every function returns the `Figure`, whose axes carry units, legends and a title.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..carrier import Earth
from ..gyro import GyroPendulum, modes, transfer_function

# Conversion factors from rad, with the axis label of each unit.
_UNITS = {
    "arcsec": (180 * 3600 / np.pi, "arcsec"),
    "urad": (1e6, "µrad"),
}
_FRAMES = ("east_north", "transported")

# Module level, so repeated plots compile once (eager evaluation of these
# closed forms is a few hundred small dispatches per call).
_psi_many = jax.jit(jax.vmap(lambda m, t: m.horizontal(t).psi, (None, 0)))
_transfer = eqx.filter_jit(transfer_function)
_modes = eqx.filter_jit(modes)


def _figure(nrows, ncols, **kw):
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, ncols, squeeze=False, **kw)


def _check_choice(name, value, choices):
    if value not in choices:
        raise ValueError(
            f"`{name}` must be one of {', '.join(map(repr, choices))}; got {value!r}."
        )


def _rotation_to_east_north(solution, motion):
    """$e^{i\\psi(t)}$ at the save times: multiplies a transported-frame deviation
    into East + i North."""
    if motion is not None:
        return np.exp(1j * np.asarray(_psi_many(motion, jnp.asarray(solution.ts))))
    d_en = getattr(solution, "d_east_north", None)
    if d_en is None:
        raise ValueError(
            f"`solution` ({type(solution).__name__}) has no East/North deviation: "
            "pass the `motion` it was computed for, or use `frame='transported'`."
        )
    d, d_en = np.asarray(solution.d), np.asarray(d_en)
    # d_east_north = e^{i psi} d exactly; recover psi where d != 0 and
    # interpolate its (unwrapped) angle across any zeros of d.
    ok = np.abs(d) > 0
    if not ok.any():
        return np.ones_like(d)
    t = np.asarray(solution.ts)
    psi = np.unwrap(np.angle(d_en[ok] / d[ok]))
    return np.exp(1j * np.interp(t, t[ok], psi))


def plot_linear_solution(
    solution,
    *,
    units: str = "arcsec",
    frame: str = "east_north",
    split: bool = True,
    motion=None,
    title: str | None = None,
):
    """One solution of the linear model (17): the deviation of the indicated
    vertical against time [min], East and North components, with the terms of
    (24) that make it up (Magnus (1966), eqs. (17), (24)). For several runs'
    deviations on common axes (e.g. the nonlinear model beside the linear
    one), `plot_deviation_curves`.

    **Arguments:**

    - `solution`: a `LinearSolution` (`simulate_linear`) or a
        `ClosedFormSolution` (`linear_closed_form`).
    - `units`: `"arcsec"` or `"urad"`.
    - `frame`: `"east_north"` (geographic axes, $d_E + i d_N$) or
        `"transported"` (the non-twisting frame (17) is solved in, which
        coincides with East/North at the start).
    - `split`: also plot the terms of (24): the velocity term (Earth rate and
        speed) beside the total, and the acceleration term(s) and the free
        oscillation on their own axes (they are often 1e3 times smaller).
    - `motion`: the motion the solution was computed for; needed only for
        `frame="east_north"` with a `ClosedFormSolution` (its $\\psi$ rotates
        the transported frame into East/North).
    - `title`: figure title (default: says what is plotted).

    **Returns:** the matplotlib `Figure`; its axes are `fig.axes`, row by row
    (East, then North; total beside the terms when `split`).

    `plot_deviation` is its former name, kept as an alias.
    """
    _check_choice("units", units, tuple(_UNITS))
    _check_choice("frame", frame, _FRAMES)
    scale, ulabel = _UNITS[units]
    rot = (
        _rotation_to_east_north(solution, motion)
        if frame == "east_north"
        else np.ones(np.shape(solution.ts))
    )

    def series(x):
        return np.asarray(x) * rot * scale

    t = np.asarray(solution.ts) / 60.0
    left = {"total $d$": series(solution.d)}
    right = {}
    if split:
        left["velocity term $iH_0v/(Rk)$"] = series(solution.velocity_term)
        if hasattr(solution, "acceleration_term_1"):
            right["acceleration term 1 (nutation)"] = series(
                solution.acceleration_term_1
            )
            right["acceleration term 2 (precession)"] = series(
                solution.acceleration_term_2
            )
        right["acceleration term (sum)"] = series(solution.acceleration_term)
        free = series(solution.free_term)
        if np.any(np.abs(free) > 0):
            right["free oscillation"] = free
    ncols = 2 if split else 1
    fig, axes = _figure(2, ncols, figsize=(6 * ncols, 6), sharex=True)
    names = (
        ("East", "North")
        if frame == "east_north"
        else ("transported x (East at $t_0$)", "transported y (North at $t_0$)")
    )
    styles = ["-", "--", "-.", ":", (0, (5, 1, 1, 1))]
    for row, (name, part) in enumerate(zip(names, (np.real, np.imag), strict=True)):
        for col, curves in enumerate((left, right)[:ncols]):
            ax = axes[row, col]
            for i, (label, z) in enumerate(curves.items()):
                ax.plot(t, part(z), ls=styles[i % len(styles)], label=label)
            ax.set_ylabel(f"{name} deviation [{ulabel}]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize="small")
            if row == 1:
                ax.set_xlabel("time [min]")
    if split:
        axes[0, 0].set_title("total and velocity term")
        axes[0, 1].set_title("acceleration-induced terms")
    where = "East/North axes" if frame == "east_north" else "transported frame"
    fig.suptitle(title or f"Deviation of the indicated vertical, eq. (17), {where}")
    fig.tight_layout()
    return fig


def _bode_data(design, W, earth):
    tf = _transfer(design, jnp.asarray(W), Earth() if earth is None else earth)
    return {
        "total": np.asarray(tf.total),
        "velocity": np.asarray(tf.velocity),
        "acceleration": np.asarray(tf.acceleration),
    }


def plot_bode(
    design: GyroPendulum,
    *,
    periods=None,
    earth: Earth | None = None,
    compare: GyroPendulum | None = None,
    labels: tuple[str, str] = ("design", "compare"),
    parts: tuple[str, ...] = ("total", "velocity", "acceleration"),
    title: str | None = None,
):
    """Bode plot of the transfer function of (17) from horizontal acceleration
    to deviation, $G(W) = [m z_M - A/R + H_0/(RW)]/(k + H_0W - AW^2)$, against
    the period $2\\pi/|W|$, for both senses of circular polarisation.

    Magnitude $|G|$ [rad/(m/s^2)] on log-log axes and phase [deg] below (the
    undamped model is real: the phase is 0 or ±180 deg). Colours tell the part
    (total, velocity part $H_0/(RkW)$, acceleration part), line styles the
    sense: solid $W > 0$ (anticlockwise seen from above), dashed $W < 0$
    (clockwise; the precession mode, $\\omega_2 < 0$, lives here). Vertical
    lines mark the nutation and precession periods (dotted: of `compare`).

    **Arguments:**

    - `design`: the gyro-pendulum.
    - `periods`: periods [s] (positive); default 1e-3 s to 1e6 s.
    - `earth`: the `Earth` (default `Earth()`).
    - `compare`: a second design, drawn thinner in other colours.
    - `labels`: legend names of `design` and `compare`.
    - `parts`: which of "total", "velocity", "acceleration" to draw.
    - `title`: figure title.

    **Returns:** the matplotlib `Figure` with axes (magnitude, phase). Each
    line's label reads "<label> <part>, W > 0" or "... W < 0" and its y-data
    are $|G|$ (or the phase) at `periods`, so a caller can read values back.
    """
    for p in parts:
        _check_choice("parts", p, ("total", "velocity", "acceleration"))
    T = np.logspace(-3, 6, 721) if periods is None else np.asarray(periods, float)
    if T.ndim != 1 or T.size < 2 or not np.all(T > 0):
        raise ValueError("`periods` must be a 1-D array of at least 2 periods > 0 [s].")
    W = 2 * np.pi / T
    fig, axes = _figure(2, 1, figsize=(10.5, 7.5), sharex=True)
    ax_m, ax_p = axes[:, 0]
    designs = [(design, labels[0], 0, 1.6)]
    if compare is not None:
        designs.append((compare, labels[1], 3, 0.9))
    for dsg, label, c0, lw in designs:
        for sense, sign, ls in (("W > 0", 1.0, "-"), ("W < 0", -1.0, "--")):
            data = _bode_data(dsg, sign * W, earth)
            for j, part in enumerate(("total", "velocity", "acceleration")):
                if part not in parts:
                    continue
                G = data[part]
                kw = dict(color=f"C{c0 + j}", ls=ls, lw=lw)
                name = f"{label} {part}, {sense}"
                ax_m.plot(T, np.abs(G), label=name, **kw)
                ax_p.plot(T, np.angle(G, deg=True), label=name, **kw)
        md = _modes(dsg, Earth() if earth is None else earth)
        for which, Tm in (
            ("nutation", md.period_nutation),
            ("precession", md.period_precession),
        ):
            Tm = float(Tm)
            if np.isfinite(Tm) and T.min() <= Tm <= T.max():
                for ax in (ax_m, ax_p):
                    ax.axvline(
                        Tm, color="0.4", lw=0.8, ls="-" if c0 == 0 else ":", zorder=0
                    )
                ax_m.annotate(
                    f"{which} ({label})\n{_fmt_period(Tm)}",
                    (Tm, 1.0 if c0 == 0 else 0.12),
                    xycoords=("data", "axes fraction"),
                    xytext=(3, -3),
                    textcoords="offset points",
                    va="top",
                    fontsize="x-small",
                    color="0.3",
                )
    ax_m.set_xscale("log")
    ax_m.set_yscale("log")
    ax_m.set_ylabel("|G| [rad/(m/s$^2$)]")
    ax_m.grid(True, which="both", alpha=0.3)
    # Outside the axes: up to 12 curves, and the mode labels sit at the top.
    ax_m.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_p.set_ylabel("phase of G [deg]")
    ax_p.set_yticks([-180, -90, 0, 90, 180])
    ax_p.set_xlabel("period $2\\pi/|W|$ [s]")
    ax_p.grid(True, which="both", alpha=0.3)
    ax_m.set_title(
        title or "Transfer function of (17), acceleration to deviation, both senses"
    )
    fig.tight_layout()
    return fig


def _fmt_period(T: float) -> str:
    if T >= 120:
        return f"{T / 60:.4g} min"
    return f"{T:.3g} s"


# The name before `plot_linear_solution`.
plot_deviation = plot_linear_solution


__all__ = ["plot_bode", "plot_deviation", "plot_linear_solution"]
