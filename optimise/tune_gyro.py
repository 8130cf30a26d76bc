"""The main job: optimise a gyro vertical against a mixed ship spectrum.

Run from the repository root: `python optimise/tune_gyro.py` (no arguments
needed; `--help` lists the options). It tunes the centre-of-mass distance z_M
and the rotor's angular momentum H0 of a floated gyro vertical with optax,
minimising the mean-square acceleration-induced deviation (Magnus 1966, the
acceleration terms of (24)) over a 4-hour horizon under the default ship
spectrum (manoeuvres, roll, vibration), and compares the optimum with the
classical Schuler tunings. It shows progress, checkpoints (and resumes after an
interruption), and writes `results.json` and three figures atomically into the
output folder.

`--model nonlinear` (or `linear-time`) tunes against the time-domain objective
instead (`TimeObjective`: mean square of the acceleration-induced deviation,
simulated with diffrax, through the nonlinear model (8) or the linear model
(17), both with the FastGyro solver at a constant step), on two short
scenarios: a deterministic manoeuvre (a closed-form `GreatCircleCourse`
speeding up) and a seeded realisation of the roll band (`DisturbedRest`),
each measured against its undisturbed carrier (see `time_objective`). These
runs take 2-3 minutes on 2 cores (compiling the simulation's forward-mode
gradient takes about half); the landscape figure then shows the
frequency-domain landscape with the time-domain optimiser's path.
"""

import argparse
import math
import os
import sys
import time

import jax

# Physics in float64: z_M is tens of micrometres, deviations micro-radians.
jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import schuler_jax as sj  # noqa: E402
from schuler_jax import (  # noqa: E402  # noqa: E402  # noqa: E402
    DesignSpace,
    FrequencyObjective,
    LogObjective,
    MixedSpectrum,
    atomic_write_json,
    default_ship_spectrum,
    optimise,
    transfer_function,  # noqa: E402
)

ARCSEC = math.pi / (180 * 3600)
# J and its terms from one computation (for a TimeObjective, one compile).
_evaluate = eqx.filter_jit(lambda objective, design: objective.evaluate(design))


def parse(argv):
    p = argparse.ArgumentParser(
        prog="python optimise/tune_gyro.py",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--bands",
        default="manoeuvre,roll,vibration",
        help="spectrum bands to include, comma-separated (%(default)s)",
    )
    p.add_argument(
        "--weights",
        default="",
        help="band weights, e.g. 'manoeuvre=1,roll=10' (default: all 1)",
    )
    p.add_argument(
        "--horizon-h",
        type=float,
        default=4.0,
        help="averaging horizon [h] (%(default)s)",
    )
    p.add_argument(
        "--model",
        choices=("linear", "linear-time", "nonlinear"),
        default="linear",
        help="objective: 'linear' (default), the linear model (17) in the frequency "
        "domain (exact, fast); 'linear-time', (17) simulated with diffrax on a "
        "manoeuvre and a seeded roll realisation; 'nonlinear', the nonlinear model "
        "(8) (FastGyro) on the same scenarios (minutes; see --span, --seed)",
    )
    p.add_argument(
        "--span",
        type=float,
        default=20.0,
        help="time-domain models: simulated span of each scenario [s] (%(default)s)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="time-domain models: seed of the roll realisation (%(default)s)",
    )
    p.add_argument("--optimiser", choices=("lbfgs", "adam"), default="lbfgs")
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="optimiser steps (default 40; 8 for the time-domain models)",
    )
    p.add_argument("--lr", type=float, default=0.05, help="Adam learning rate")
    p.add_argument(
        "--z0", type=float, default=1.0e-4, help="initial z_M [m] (%(default)s)"
    )
    p.add_argument(
        "--h0-bounds",
        default="0.5,10",
        help="bounds on H0 [kg m^2/s] (rotor spin 500-10000 rad/s) (%(default)s)",
    )
    p.add_argument(
        "--z-ratio-bounds",
        default="0.01,100",
        help="bounds on z_M relative to the fast-gyro tuning (26) (%(default)s)",
    )
    p.add_argument(
        "--grid", type=int, default=31, help="landscape grid size (%(default)s)"
    )
    p.add_argument("--out", default="results/tune_gyro", help="output folder")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint")
    return p.parse_args(argv)


def _pair(s, name):
    try:
        lo, hi = (float(x) for x in s.split(","))
    except ValueError:
        raise SystemExit(f"--{name} must be 'lower,upper', got {s!r}") from None
    return lo, hi


def build_problem(args):
    full = default_ship_spectrum()
    names = [b.strip() for b in args.bands.split(",") if b.strip()]
    unknown = [b for b in names if b not in full.bands]
    if not names or unknown:
        raise ValueError(
            f"`--bands`: unknown {unknown}; choose from {list(full.bands)}."
        )
    spectrum = MixedSpectrum({b: full.bands[b] for b in names})
    weights = {b: 1.0 for b in names}
    for item in filter(None, args.weights.split(",")):
        k, _, v = item.partition("=")
        weights[k.strip()] = float(v)
    objective = FrequencyObjective(spectrum, weights, horizon=args.horizon_h * 3600.0)
    base = sj.GyroPendulum.floated_gyro_vertical(args.z0)
    if args.model != "linear":
        objective = (objective, time_objective(args, full))
    # z_M is optimised relative to the fast-gyro tuning (26), |H0|/(m sqrt(gR)):
    # in these coordinates the narrow Schuler valley is nearly straight.
    space = DesignSpace(
        base,
        {
            "z_M/z_26": _pair(args.z_ratio_bounds, "z-ratio-bounds"),
            "H0": _pair(args.h0_bounds, "h0-bounds"),
        },
        earth=sj.Earth(),
    )
    return objective, space, base


# Time-domain models: constant step [s] of the exponential Rosenbrock solver
# FastGyro, which integrates the linear part (nutation, precession) exactly,
# so the step is set by the forcing (the fastest line kept, ROLL_W_MAX: h W =
# 0.6), not by the nutation (0.6-2.5 krad/s over the H0 bounds). At the start
# design, log J moves by < 1e-8 from 0.05 s to 0.01 s for both models, and (17)
# this way agrees with adaptive Tsit5 at rtol 1e-10 to 1e-5 in J. The roll
# realisation's lines above ROLL_W_MAX [rad/s] (the JONSWAP tail, < 1e-4 of
# its power) are dropped so that the step and the samples resolve every line.
TIME_DT = 0.05
ROLL_W_MAX = 12.0
# Samples per second of the window: >= 5 per period of the fastest line kept.
TIME_RATE = 10.0


def time_objective(args, spectrum):
    """The time-domain objective of `--model linear-time/nonlinear`: two short
    scenarios at 45 deg N over [0, span], each against its undisturbed carrier
    (simulated in one batch with it):

    - `manoeuvre`: a `GreatCircleCourse` (closed form) heading North at
      10 m/s that speeds up by 3 m/s over 0.3 span from 0.1 span (peak
      along-track acceleration 1.875 x 3/(0.3 span): 0.94 m/s^2 for 20 s),
      against the same course at constant speed (`steady()`);
    - `roll`: a seeded realisation of the roll band (16 lines per sense, those
      below ROLL_W_MAX) at rest (`DisturbedRest`), against the point at rest
      (`undisturbed()`).

    Both models run FastGyro with the constant step TIME_DT (for (17) as a plain
    exponential Rosenbrock method, `FastGyro(project=False)`), and the
    gradient is taken in forward mode (`TimeObjective(gradient="forward")`).
    """
    from schuler_jax import DisturbedRest, TimeObjective, TimeScenario, realise_lines

    if not (args.span > 0 and math.isfinite(args.span)):
        raise ValueError(f"`--span` must be > 0 s, got {args.span}.")
    T = args.span
    manoeuvre = sj.GreatCircleCourse(
        lat=45.0,
        heading=0.0,
        speed=10.0,
        speed_changes=(sj.SpeedChange(0.1 * T, 3.0, 0.3 * T),),
    )
    roll = MixedSpectrum({"roll": spectrum.bands["roll"]})
    lines = realise_lines(roll, jax.random.PRNGKey(args.seed), n_lines=16)
    keep = np.abs(np.asarray(lines.W)) <= ROLL_W_MAX
    lines = eqx.tree_at(lambda m: (m.W, m.c), lines, (lines.W[keep], lines.c[keep]))
    rest = DisturbedRest(45.0, lines)
    n = int(TIME_RATE * T) + 1
    scenarios = {
        "manoeuvre": TimeScenario(
            manoeuvre, (0.0, T), n=n, reference=manoeuvre.steady()
        ),
        "roll": TimeScenario(rest, (0.0, T), n=n, reference=rest.undisturbed()),
    }
    nonlinear = args.model == "nonlinear"
    return TimeObjective(
        scenarios,
        model="nonlinear" if nonlinear else "linear",
        solver=sj.FastGyro(project=nonlinear),
        dt=TIME_DT,
        max_steps=int(T / TIME_DT) + 16,
    )


def describe(name, design, objective, earth):
    md = sj.modes(design, earth)
    J, terms = _evaluate(objective, design)
    bands = {k: float(jnp.sqrt(v)) for k, v in terms.items()}
    total = float(jnp.sqrt(J))
    return {
        "design": name,
        "z_M_m": float(design.z_M),
        "H0_kgm2_s": float(design.H0),
        "period_nutation_s": float(md.period_nutation),
        "period_precession_min": float(md.period_precession) / 60,
        "rms_by_band_arcsec": {k: v / ARCSEC for k, v in bands.items()},
        "rms_total_arcsec": total / ARCSEC,
    }


def print_table(rows, bands):
    head = (
        f"{'design':<22}{'z_M [um]':>12}{'H0 [kg m2/s]':>14}{'T_nut [ms]':>11}"
        f"{'T_prec [min]':>13}"
        + "".join(f"{b + ' [as]':>16}" for b in bands)
        + f"{'total [as]':>13}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['design']:<22}{r['z_M_m'] * 1e6:>12.6f}{r['H0_kgm2_s']:>14.5f}"
            f"{r['period_nutation_s'] * 1e3:>11.4f}{r['period_precession_min']:>13.3f}"
            + "".join(f"{r['rms_by_band_arcsec'][b]:>16.6g}" for b in bands)
            + f"{r['rms_total_arcsec']:>13.6g}"
        )
    print(
        "(rms of the acceleration-induced deviation over the horizon; 1 as = 4.85 urad)"
    )


def main(argv=None) -> int:
    args = parse(argv)
    t_start = time.time()
    if args.steps is None:
        args.steps = 40 if args.model == "linear" else 8
    try:
        objective, space, base = build_problem(args)
    except ValueError as err:
        print(f"tune_gyro: error: {err}", file=sys.stderr)
        return 2
    # The frequency-domain objective draws the landscape in every case.
    landscape = objective
    if isinstance(objective, tuple):
        landscape, objective = objective
    earth = space.earth
    os.makedirs(args.out, exist_ok=True)

    # Optimise log-objective in log-parameters: the objective spans decades and
    # the Schuler valley is narrow; L-BFGS's curvature model follows it.
    loss = LogObjective(objective, space)

    ckpt = os.path.join(args.out, "checkpoint.eqx")
    if args.fresh and os.path.exists(ckpt):
        os.remove(ckpt)
    config = {
        k: v
        for k, v in vars(args).items()
        if k not in ("out", "no_figures", "fresh", "grid")
        # The frequency-domain run's key stays what it was before these options.
        and not (args.model == "linear" and k in ("span", "seed"))
    }
    res = optimise(
        loss,
        space.from_design(base),
        optimiser=args.optimiser,
        steps=args.steps,
        learning_rate=args.lr,
        checkpoint=ckpt,
        config=config,
    )
    best = space.to_design(res.theta)
    path = jax.vmap(space.to_design)(res.path)

    tn = sj.tuning(base, earth)
    schuler = base.replace(z_M=tn.z_M_nu2)
    fast = base.replace(z_M=tn.z_M_fast_gyro)
    tn_best = sj.tuning(best, earth)
    rows = [
        describe("initial", base, objective, earth),
        describe("Schuler exact nu=2", schuler, objective, earth),
        describe("fast gyro (26)", fast, objective, earth),
        describe("optax optimum", best, objective, earth),
    ]
    print()
    print_table(rows, list(rows[0]["rms_by_band_arcsec"]))
    rel = float(best.z_M / tn_best.z_M_nu2 - 1)
    print(
        f"\noptimum z_M vs the exact nu=2 tuning at its own H0: {rel:+.3e} relative; "
        f"{res.steps} steps, {time.time() - t_start:.1f} s"
    )
    results = {
        "rows": rows,
        "optimum_vs_nu2_relative": rel,
        "steps": res.steps,
        "resumed_from_step": res.resumed_from,
        "loss_path": np.asarray(res.values).tolist(),
        "path_z_M_m": np.asarray(path.z_M).tolist(),
        "path_H0_kgm2_s": np.asarray(path.H0).tolist(),
        "config": config,
    }
    atomic_write_json(os.path.join(args.out, "results.json"), results)
    if not args.no_figures:
        figures(args, landscape, space, base, best, schuler, path, earth)
    print(
        f"wrote {args.out}/results.json" + ("" if args.no_figures else " and figures")
    )
    return 0


def _save(fig, path):
    sj.atomic_write(
        path, lambda f: fig.savefig(f, format="png", dpi=130, bbox_inches="tight")
    )


def figures(args, objective, space, base, best, schuler, path, earth):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    # 1. Landscape over (z_M, H0) with the optimiser path and the tuning curves.
    H = np.geomspace(
        float(jnp.exp(space.lower[1])), float(jnp.exp(space.upper[1])), args.grid
    )
    # All tuning curves at once, vmapped over H0 (used by figures 1 and 2).
    tns = jax.jit(jax.vmap(lambda h: sj.tuning(eqx_replace(base, base.z_M, h), earth)))(
        jnp.asarray(H)
    )
    zs_nu2 = np.asarray(tns.z_M_nu2)
    Z = np.geomspace(zs_nu2.min() / 3, zs_nu2.max() * 3, args.grid)

    @jax.jit
    def grid_rms(z, h):
        d = eqx_replace(base, z, h)
        return objective.rms(d)

    vals = jax.vmap(jax.vmap(grid_rms, in_axes=(0, None)), in_axes=(None, 0))(
        jnp.asarray(Z), jnp.asarray(H)
    )
    vals = np.asarray(vals) / ARCSEC
    fig, ax = plt.subplots(figsize=(7, 5))
    pc = ax.pcolormesh(Z * 1e6, H, vals, norm=LogNorm(), shading="auto", cmap="viridis")
    fig.colorbar(pc, ax=ax, label="rms acceleration-induced deviation [arcsec]")
    ax.plot(zs_nu2 * 1e6, H, "w-", lw=1.5, label="exact Schuler tuning (25), nu = 2")
    ax.plot(
        np.asarray(tns.z_M_fast_gyro) * 1e6,
        H,
        "w:",
        lw=1.2,
        label="fast-gyro tuning (26)",
    )
    pz = np.asarray(path.z_M) * 1e6
    ph = np.asarray(path.H0)
    ax.plot(pz, ph, "r.-", ms=4, lw=1, label=f"optax {args.optimiser} path")
    ax.plot(pz[-1], ph[-1], "r*", ms=14, label="optimum")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("centre-of-mass distance below suspension z_M [um]")
    ax.set_ylabel("rotor angular momentum H0 [kg m^2/s]")
    ax.set_title(
        f"Objective landscape ({', '.join(objective.spectrum.bands)}; "
        f"{args.horizon_h:g} h horizon)"
    )
    ax.legend(loc="lower right", fontsize=8)
    _save(fig, os.path.join(args.out, "landscape.png"))
    plt.close(fig)

    # 2. Tuning curves z_M(H0).
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.loglog(H, zs_nu2 * 1e6, label="exact nu = 2 root of (25)")
    ax.loglog(H, np.asarray(tns.z_M_quadratic) * 1e6, "--", label="paper's quadratic")
    ax.loglog(H, np.asarray(tns.z_M_fast_gyro) * 1e6, ":", label="fast gyro (26)")
    ax.axhline(
        float(sj.body_pendulum_tuning(base, earth)) * 1e6,
        color="k",
        lw=0.8,
        label="body pendulum (11), A/(mR)",
    )
    ax.plot(float(best.H0), float(best.z_M) * 1e6, "r*", ms=12, label="optax optimum")
    ax.set_xlabel("rotor angular momentum H0 [kg m^2/s]")
    ax.set_ylabel("tuned z_M [um]")
    ax.set_title("Schuler tuning curves of the default gyro vertical")
    ax.legend(fontsize=8)
    _save(fig, os.path.join(args.out, "tuning_curves.png"))
    plt.close(fig)

    # 3. Bode: |G_acc| of the optimum vs the Schuler design, both senses.
    periods = np.geomspace(1e-3, 3e4, 800)
    W = 2 * np.pi / periods
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for d, name, c in (
        (schuler, "Schuler nu = 2", "C0"),
        (best, "optax optimum", "C3"),
    ):
        for sgn, ls in ((1, "-"), (-1, "--")):
            g = np.abs(np.asarray(transfer_function(d, sgn * W, earth).acceleration))
            sense = "anticlockwise (W > 0)" if sgn > 0 else "clockwise (W < 0)"
            ax.loglog(periods, g / ARCSEC, ls, color=c, lw=1, label=f"{name}, {sense}")
    ax.set_xlabel("period of the circular acceleration [s]")
    ax.set_ylabel("|G_acc| [arcsec per m/s^2]")
    ax.set_title("Acceleration transfer function, Magnus (1966) eq. (17)")
    ax.legend(fontsize=7)
    _save(fig, os.path.join(args.out, "bode.png"))
    plt.close(fig)


def eqx_replace(base, z, h):
    return eqx.tree_at(lambda d: (d.z_M, d.H0), base, (z, h))


if __name__ == "__main__":
    sys.exit(main())
