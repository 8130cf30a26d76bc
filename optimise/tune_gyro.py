"""The main job: the robust design of a gyro vertical against a mixed ship
spectrum.

Run from the repository root: `python optimise/tune_gyro.py` (no arguments
needed; `--help` lists the options). It tunes the centre-of-mass distance z_M,
the rotor spin (H0 = C_R Omega_R), the damping and the erection of a buildable
floated gyro vertical with optax, minimising the mean-square
acceleration-induced deviation (Magnus 1966, the acceleration terms of (24))
over a 4-hour horizon under the default ship spectrum (`FrequencyObjective`)
plus the settling of an initial tilt (`SettlingObjective`): first nominally,
then robustly (the `--quantile` of that objective over the default tolerances
and operating envelope, `default_uncertainty`, by Monte Carlo with common
random numbers). It prints the two optima beside the classical Schuler tuning,
each checked on four times as many independent points, and the robust
optimum's tolerance budget; it shows progress, checkpoints (and resumes after
an interruption), and writes `results.json` and a Bode plot atomically into
the output folder.

`--classical` (or `--model linear-time`/`nonlinear`) runs the classical
problem instead, z_M and H0 of the undamped design, nominal: the program
`tune_gyro_classical.py`.
"""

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
    # The shared command line (optimise/ is on the path when run as a script).
    from _tune_options import (
        ARCSEC,
        classical_space,
        frequency_objective,
        pair,
        parse,
        run_main,
    )
except KeyboardInterrupt:  # Ctrl-C while the libraries load: nothing to save
    print("tune_gyro: interrupted", file=sys.stderr)
    sys.exit(130)

# The rotor of the built-in design (`GyroPendulum.floated_gyro_vertical`).
ROTOR_C = 1e-3


def main(argv=None) -> int:
    """Run the main job (or, with `--classical` or a time-domain `--model`,
    the classical problem); errors and Ctrl-C end in one line on stderr
    (exit 2 and 130), never a traceback."""
    args = parse(argv, "tune_gyro", __doc__.split("\n\n")[0])
    if args.classical or args.model != "linear":
        import tune_gyro_classical

        return run_main(tune_gyro_classical.run, args)
    return run_main(run, args)


def run(args) -> int:
    """The robust design: z_M, the rotor spin (H0), damping and erection,
    optimised nominally and robustly, compared with the classical Schuler
    tuning, with the robust optimum's tolerance budget."""
    t_start = time.time()
    if not (0 < args.quantile < 1):
        raise ValueError(f"`--quantile` must be in (0, 1), got {args.quantile}.")
    if args.samples < 8:
        raise ValueError(f"`--samples` must be an integer >= 8, got {args.samples}.")
    sj.check_writable(args.out)
    sj.remove_stale_temporaries(args.out)  # left only by a killed run
    if not (np.isfinite(args.initial_tilt) and args.initial_tilt > 0):
        raise ValueError(
            f"`--initial-tilt` must be finite and > 0 rad, got {args.initial_tilt}."
        )
    frequency = frequency_objective(args)
    base = sj.GyroPendulum.floated_gyro_vertical(args.z0)
    # The classical problem's box is checked too: its options are this
    # program's, refused here as they always were.
    classical_space(args, base)
    # The acceleration-induced error and the settling of an initial tilt: the
    # error damping and erection add, and the one they remove.
    frequency = sj.SettlingObjective(frequency, args.initial_tilt)
    earth = sj.Earth()
    bounds = {
        "z_M/z_26": pair(args.z_ratio_bounds, "z-ratio-bounds"),
        "spin": pair(args.spin_bounds, "spin-bounds"),
        "damping": pair(args.damping_bounds, "damping-bounds"),
        "erection": pair(args.erection_bounds, "erection-bounds"),
    }
    space = sj.DesignSpace(base, bounds, earth=earth, rotor_C=ROTOR_C)
    # The start: the built-in design with a mid-range damping and erection.
    lo = {f: float(np.exp(v)) for f, v in zip(space.fields, space.lower, strict=True)}
    start = base.replace(damping=(lo["damping"] * 1e1), erection=1e-3)
    uncertainty = sj.default_uncertainty(frequency)
    # The quantile optimised, and an independent check of every design on
    # other points, four times as many.
    robust, check = (
        sj.RobustObjective(
            frequency, uncertainty, "quantile", q=args.quantile,
            method="monte_carlo", n=n, seed=args.seed + i,
        )
        for i, n in enumerate((args.samples, 4 * args.samples))
    )  # fmt: skip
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
    best = space.to_design(results["robust"].theta)
    schuler = base.replace(z_M=sj.tuning(base, earth).z_M_nu2)
    designs = {
        "Schuler exact nu=2": schuler,
        "nominal optimum": space.to_design(results["nominal"].theta),
        "robust optimum": best,
    }
    rows = [sj.robust_summary(k, d, frequency, check) for k, d in designs.items()]
    print()
    print(sj.robust_table(rows, args.quantile))
    # The tolerance budget of the robust optimum, for 25 % more error than
    # under the declared tolerances.
    target = 1.25**2 * robust(best)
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
        bode = sj.plot_bode(
            best,
            periods=np.geomspace(1e-3, 3e4, 800),
            earth=earth,
            compare=schuler,
            labels=("robust optimum", "Schuler nu = 2"),
            parts=("acceleration",),
        )
        sj.save_figure(bode, os.path.join(args.out, "bode.png"), close=True)
    print(
        f"wrote {args.out}/results.json" + ("" if args.no_figures else " and bode.png")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
