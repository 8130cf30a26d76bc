"""The main job: optimise a gyro vertical against a mixed ship spectrum.

Run from the repository root: `python optimise/tune_gyro.py` (no arguments
needed; `--help` lists the options). It tunes the centre-of-mass distance z_M
and the rotor's angular momentum H0 of a floated gyro vertical with optax,
minimising the mean-square acceleration-induced deviation (Magnus 1966, the
acceleration terms of (24)) over a 4-hour horizon under the default ship
spectrum (`FrequencyObjective`), and compares the optimum with the classical
Schuler tunings. It shows progress, checkpoints (and resumes after an
interruption), and writes `results.json` and three figures atomically into the
output folder. `--model nonlinear` (or `linear-time`) tunes against the
time-domain objective of (8) (or (17)) instead, on a manoeuvre and a seeded
roll realisation (`default_time_objective`; 2-3 minutes on 2 cores); the
landscape figure then shows the frequency-domain landscape with the
time-domain optimiser's path.
"""

import argparse
import math
import os
import sys
import time

try:
    import jax

    # Physics in float64: z_M is tens of micrometres, deviations micro-radians.
    jax.config.update("jax_enable_x64", True)

    import numpy as np

    import schuler_jax as sj

    # A persistent compilation cache and faster-compiling XLA emitters: most
    # of a run is compilation (schuler_jax.configure_compilation).
    sj.configure_compilation()
    from schuler_jax.cli import join_negative_values
except KeyboardInterrupt:  # Ctrl-C while the libraries load: nothing to save
    print("tune_gyro: interrupted", file=sys.stderr)
    sys.exit(130)

# The help of each option (`--help`).
HELP = {
    "bands": "spectrum bands to include, comma-separated (%(default)s)",
    "weights": "band weights, e.g. 'manoeuvre=1,roll=10' (default: all 1)",
    "horizon_h": "averaging horizon [h] (%(default)s)",
    "model": "objective: 'linear' (default), the linear model (17) in the frequency "
    "domain (exact, fast); 'linear-time', (17) simulated with diffrax on a "
    "manoeuvre and a seeded roll realisation; 'nonlinear', the nonlinear model "
    "(8) (FastGyro) on the same scenarios (minutes; see --span, --seed)",
    "span": "time-domain models: simulated span of each scenario [s] (%(default)s)",
    "seed": "time-domain models: seed of the roll realisation (%(default)s)",
    "steps": "optimiser steps (default 40; 8 for the time-domain models)",
    "h0_bounds": "bounds on H0 [kg m^2/s] (rotor spin 500-10000 rad/s) (%(default)s)",
    "z_ratio_bounds": "bounds on z_M relative to the fast-gyro tuning (26) "
    "(%(default)s; every corner must be a rigid body, C <= 2 (A - m z_M^2): at "
    "H0 = 10 kg m^2/s this design allows up to 63)",
    "classical": "the classical problem: z_M and H0 only, undamped, nominal "
    "(the main job before robust design; its numbers unchanged)",
    "spin_bounds": "robust design: rotor spin bounds [rad/s] of the rotor "
    "(C_R = 1e-3 kg m^2; 30 000 rpm at most) (%(default)s)",
    "damping_bounds": "robust design: damping bounds [N m s] (%(default)s)",
    "erection_bounds": "robust design: erection gain bounds [N m/rad] (%(default)s)",
    "samples": "robust design: Monte Carlo points of the tolerances and the "
    "operating envelope (%(default)s; common random numbers, seeded by --seed)",
    "quantile": "robust design: the quantile optimised (%(default)s)",
    "initial_tilt": "robust design: rms tilt [rad] left by start-up or a shock, "
    "whose settling the objective adds (SettlingObjective; %(default)s)",
}


def parse(argv):
    p = argparse.ArgumentParser(
        prog="python optimise/tune_gyro.py", description=__doc__.split("\n\n")[0]
    )
    a = p.add_argument
    a("--bands", default="manoeuvre,roll,vibration", help=HELP["bands"])
    a("--weights", default="", help=HELP["weights"])
    a("--horizon-h", type=float, default=4.0, help=HELP["horizon_h"])
    models = ("linear", "linear-time", "nonlinear")
    a("--model", choices=models, default="linear", help=HELP["model"])
    a("--span", type=float, default=20.0, help=HELP["span"])
    a("--seed", type=int, default=0, help=HELP["seed"])
    a("--optimiser", choices=("lbfgs", "adam"), default="lbfgs")
    a("--steps", type=int, default=None, help=HELP["steps"])
    a("--lr", type=float, default=0.05, help="Adam learning rate")
    a("--z0", type=float, default=1.0e-4, help="initial z_M [m] (%(default)s)")
    a("--h0-bounds", default="0.5,10", help=HELP["h0_bounds"])
    a("--z-ratio-bounds", default="0.01,50", help=HELP["z_ratio_bounds"])
    a("--grid", type=int, default=31, help="landscape grid size (%(default)s)")
    a("--classical", action="store_true", help=HELP["classical"])
    a("--spin-bounds", default="500,3141.6", help=HELP["spin_bounds"])
    a("--damping-bounds", default="1e-3,1", help=HELP["damping_bounds"])
    a("--erection-bounds", default="0,1e-2", help=HELP["erection_bounds"])
    a("--samples", type=int, default=64, help=HELP["samples"])
    a("--quantile", type=float, default=0.95, help=HELP["quantile"])
    a("--initial-tilt", type=float, default=1e-4, help=HELP["initial_tilt"])
    a("--out", default="results/tune_gyro", help="output folder")
    a("--no-figures", action="store_true", help="skip the figures")
    a("--fresh", action="store_true", help="ignore an existing checkpoint")
    # `--lr -1e-3`: a negative number is the option's value (then range-checked).
    return p.parse_args(join_negative_values(sys.argv[1:] if argv is None else argv))


def _pair(s, name):
    try:
        lo, hi = (float(x) for x in s.split(","))
    except ValueError:
        raise ValueError(f"`--{name}` must be 'lower,upper', got {s!r}.") from None
    return lo, hi


def check_args(args):
    """Refuse options outside their range before any work, naming each."""
    if args.steps < 1:
        raise ValueError(f"`--steps` must be an integer >= 1, got {args.steps}.")
    if not (math.isfinite(args.lr) and args.lr > 0):
        raise ValueError(f"`--lr` must be finite and > 0, got {args.lr}.")
    if not (math.isfinite(args.z0) and args.z0 > 0):
        raise ValueError(f"`--z0` must be finite and > 0 m, got {args.z0}.")
    if not args.no_figures and args.grid < 2:
        raise ValueError(f"`--grid` must be an integer >= 2, got {args.grid}.")
    if not (math.isfinite(args.horizon_h) and args.horizon_h > 0):
        raise ValueError(
            f"`--horizon-h` must be finite and > 0 h, got {args.horizon_h}."
        )


def build_problem(args):
    """The frequency-domain objective (the landscape's), the objective optimised
    (the same, or the time-domain one of `--model`), the design space and the
    start design."""
    full = sj.default_ship_spectrum()
    names = [b.strip() for b in args.bands.split(",") if b.strip()]
    unknown = [b for b in names if b not in full.bands]
    if not names or unknown:
        raise ValueError(
            f"`--bands`: unknown {unknown}; choose from {list(full.bands)}."
        )
    spectrum = sj.MixedSpectrum({b: full.bands[b] for b in names})
    weights = {b: 1.0 for b in names}
    for item in filter(None, args.weights.split(",")):
        k, _, v = item.partition("=")
        try:
            w = float(v)
        except ValueError:
            w = math.nan
        if k.strip() not in weights or not (math.isfinite(w) and w >= 0):
            raise ValueError(
                f"`--weights`: {item!r} must be 'band=weight' with a band of "
                f"{names} and a finite weight >= 0."
            )
        weights[k.strip()] = w
    frequency = sj.FrequencyObjective(
        spectrum, weights, horizon=args.horizon_h * 3600.0
    )
    base = sj.GyroPendulum.floated_gyro_vertical(args.z0)
    objective = frequency
    if args.model != "linear":
        if not (args.span > 0 and math.isfinite(args.span)):
            raise ValueError(f"`--span` must be > 0 s, got {args.span}.")
        model = "nonlinear" if args.model == "nonlinear" else "linear"
        objective = sj.default_time_objective(
            model, span=args.span, seed=args.seed, spectrum=full
        )
    # z_M is optimised relative to the fast-gyro tuning (26), |H0|/(m sqrt(gR)):
    # in these coordinates the narrow Schuler valley is nearly straight.
    space = sj.DesignSpace(
        base,
        {
            "z_M/z_26": _pair(args.z_ratio_bounds, "z-ratio-bounds"),
            "H0": _pair(args.h0_bounds, "h0-bounds"),
        },
        earth=sj.Earth(),
    )
    return frequency, objective, space, base


def main(argv=None) -> int:
    """Run the main job; errors and Ctrl-C end in one line on stderr (exit 2
    and 130), never a traceback."""
    args = parse(argv)
    try:
        return run(args)
    except (ValueError, FloatingPointError) as err:
        print(f"tune_gyro: error: {err}", file=sys.stderr)
        return 2
    except sj.OptimisationInterrupted as stop:
        print(
            f"tune_gyro: interrupted; rerun the same command to resume from step "
            f"{stop.step} ({stop.checkpoint})",
            file=sys.stderr,
        )
        return 130
    except KeyboardInterrupt:
        print("tune_gyro: interrupted", file=sys.stderr)
        return 130


def run(args) -> int:
    t_start = time.time()
    if args.steps is None:
        args.steps = 40 if args.model == "linear" else 8
    check_args(args)
    if args.model == "linear" and not args.classical:
        return run_robust(args, t_start)
    # Before any work: the results must have somewhere to go.
    sj.check_writable(args.out)
    sj.remove_stale_temporaries(args.out)  # left only by a killed run
    landscape, objective, space, base = build_problem(args)
    earth = space.earth

    # Optimise log-objective in log-parameters: the objective spans decades and
    # the Schuler valley is narrow; L-BFGS's curvature model follows it.
    loss = sj.LogObjective(objective, space)
    ckpt = os.path.join(args.out, "checkpoint.eqx")
    config = {
        k: v
        for k, v in vars(args).items()
        if k not in ("out", "no_figures", "fresh", "grid", *ROBUST_OPTIONS)
        # The frequency-domain run's key stays what it was before these options.
        and not (args.model == "linear" and k in ("span", "seed"))
    }
    res = sj.optimise(
        loss,
        space.from_design(base),
        optimiser=args.optimiser,
        steps=args.steps,
        learning_rate=args.lr,
        checkpoint=ckpt,
        config=config,
        fresh=args.fresh,
    )
    best = space.to_design(res.theta)
    path = jax.vmap(space.to_design)(res.path)

    tn = sj.tuning(base, earth)
    schuler = base.replace(z_M=tn.z_M_nu2)
    designs = {
        "initial": base,
        "Schuler exact nu=2": schuler,
        "fast gyro (26)": base.replace(z_M=tn.z_M_fast_gyro),
        "optax optimum": best,
    }
    rows = [sj.design_summary(k, d, objective, earth) for k, d in designs.items()]
    print()
    print(sj.summary_table(rows))
    rel = float(best.z_M / sj.tuning(best, earth).z_M_nu2 - 1)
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
    sj.atomic_write_json(os.path.join(args.out, "results.json"), results)
    if not args.no_figures:
        figures(args, landscape, base, best, schuler, path, earth)
    print(
        f"wrote {args.out}/results.json" + ("" if args.no_figures else " and figures")
    )
    return 0


# Options of the robust design only (not part of the classical run's key).
ROBUST_OPTIONS = (
    "classical",
    "spin_bounds",
    "damping_bounds",
    "erection_bounds",
    "samples",
    "quantile",
    "initial_tilt",
)
# The rotor of the built-in design (`GyroPendulum.floated_gyro_vertical`).
ROTOR_C = 1e-3


def run_robust(args, t_start) -> int:
    """The default problem: z_M, the rotor spin (H0), damping and erection of
    a buildable gyro vertical, optimised nominally and robustly (the
    `--quantile` of the objective over the default tolerances and operating
    envelope, `default_uncertainty`), compared with the classical Schuler
    tuning, with the robust optimum's tolerance budget."""
    if not (0 < args.quantile < 1):
        raise ValueError(f"`--quantile` must be in (0, 1), got {args.quantile}.")
    if args.samples < 8:
        raise ValueError(f"`--samples` must be an integer >= 8, got {args.samples}.")
    sj.check_writable(args.out)
    sj.remove_stale_temporaries(args.out)
    if not (math.isfinite(args.initial_tilt) and args.initial_tilt > 0):
        raise ValueError(
            f"`--initial-tilt` must be finite and > 0 rad, got {args.initial_tilt}."
        )
    frequency, _, _, base = build_problem(args)
    # The acceleration-induced error and the settling of an initial tilt: the
    # error damping and erection add, and the one they remove.
    frequency = sj.SettlingObjective(frequency, args.initial_tilt)
    earth = sj.Earth()
    space = sj.DesignSpace(
        base,
        {
            "z_M/z_26": _pair(args.z_ratio_bounds, "z-ratio-bounds"),
            "spin": _pair(args.spin_bounds, "spin-bounds"),
            "damping": _pair(args.damping_bounds, "damping-bounds"),
            "erection": _pair(args.erection_bounds, "erection-bounds"),
        },
        earth=earth,
        rotor_C=ROTOR_C,
    )
    # The start: the built-in design with a mid-range damping and erection.
    lo = {f: float(np.exp(v)) for f, v in zip(space.fields, space.lower, strict=True)}
    start = base.replace(damping=(lo["damping"] * 1e1), erection=1e-3)
    uncertainty = sj.default_uncertainty(frequency)
    robust = sj.RobustObjective(
        frequency,
        uncertainty,
        "quantile",
        q=args.quantile,
        method="monte_carlo",
        n=args.samples,
        seed=args.seed,
    )
    # An independent check of every design: other points, four times as many.
    check = sj.RobustObjective(
        frequency,
        uncertainty,
        "quantile",
        q=args.quantile,
        method="monte_carlo",
        n=4 * args.samples,
        seed=args.seed + 1,
    )
    config = {
        k: v for k, v in vars(args).items() if k not in ("out", "no_figures", "fresh")
    }
    results = {}
    theta = space.from_design(start)
    for name, objective in (("nominal", frequency), ("robust", robust)):
        # The robust optimisation starts from the nominal optimum.
        print(f"== {name} optimum")
        results[name] = sj.optimise(
            sj.LogObjective(objective, space),
            theta,
            optimiser=args.optimiser,
            steps=args.steps,
            learning_rate=args.lr,
            checkpoint=os.path.join(args.out, f"checkpoint_{name}.eqx"),
            config={**config, "problem": name},
            fresh=args.fresh,
        )
        theta = results[name].theta
    nominal = space.to_design(results["nominal"].theta)
    best = space.to_design(results["robust"].theta)
    schuler = base.replace(z_M=sj.tuning(base, earth).z_M_nu2)
    designs = {
        "Schuler exact nu=2": schuler,
        "nominal optimum": nominal,
        "robust optimum": best,
    }
    rows = [sj.robust_summary(k, d, frequency, check) for k, d in designs.items()]
    print()
    print(sj.robust_table(rows, args.quantile))
    # The tolerance budget of the robust optimum, for 25 % more error than
    # under the declared tolerances.
    J_robust = robust(best)
    target = 1.25**2 * J_robust
    budget = sj.tolerance_budget(robust, best, target)
    declared = {f: d.scale for f, d in uncertainty.design.items()}
    print()
    print(sj.budget_table(budget, declared, target))
    print(f"\n{args.steps} steps per optimisation, {time.time() - t_start:.1f} s")
    out = {
        "rows": rows,
        "quantile": args.quantile,
        "samples": args.samples,
        "budget_target_arcsec": float(np.sqrt(target)) / ARCSEC,
        "budget": {
            key: {f: float(v) for f, v in budget[key].items()}
            for key in ("alone", "shared")
        },
        "budget_combined_arcsec": float(np.sqrt(budget["combined"])) / ARCSEC,
        "budget_not_limiting": budget["capped"],
        "declared": {f: float(v) for f, v in declared.items()},
        "steps": {k: r.steps for k, r in results.items()},
        "resumed_from_step": {k: r.resumed_from for k, r in results.items()},
        "loss_path": {k: np.asarray(r.values).tolist() for k, r in results.items()},
        "config": config,
    }
    sj.atomic_write_json(os.path.join(args.out, "results.json"), out)
    if not args.no_figures:
        import matplotlib

        matplotlib.use("Agg")
        fig = sj.plot_bode(
            best,
            periods=np.geomspace(1e-3, 3e4, 800),
            earth=earth,
            compare=schuler,
            labels=("robust optimum", "Schuler nu = 2"),
            parts=("acceleration",),
        )
        sj.save_figure(fig, os.path.join(args.out, "bode.png"), close=True)
    print(
        f"wrote {args.out}/results.json" + ("" if args.no_figures else " and bode.png")
    )
    return 0


ARCSEC = math.pi / (180 * 3600)


def figures(args, objective, base, best, schuler, path, earth):
    """The landscape (of the frequency-domain objective, with the optimiser's
    path), the tuning curves and the Bode plot, each written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    H0_range = _pair(args.h0_bounds, "h0-bounds")
    ds = sj.objective_landscape(objective, base, H0_range, args.grid, earth=earth)
    bands = ", ".join(objective.spectrum.bands)
    figs = {
        "landscape.png": sj.plot_landscape(
            ds,
            path=path,
            path_label=f"optax {args.optimiser} path",
            title=f"Objective landscape ({bands}; {args.horizon_h:g} h horizon)",
        ),
        "tuning_curves.png": sj.plot_tuning_curves(
            ds, mark=best, mark_label="optax optimum"
        ),
        "bode.png": sj.plot_bode(
            best,
            periods=np.geomspace(1e-3, 3e4, 800),
            earth=earth,
            compare=schuler,
            labels=("optax optimum", "Schuler nu = 2"),
            parts=("acceleration",),
        ),
    }
    for name, fig in figs.items():
        sj.save_figure(fig, os.path.join(args.out, name), close=True)


if __name__ == "__main__":
    sys.exit(main())
