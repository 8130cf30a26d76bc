"""The classical problem of the main job: tune z_M and H0 of the undamped
gyro vertical, nominally.

Run from the repository root: `python optimise/tune_gyro_classical.py` (or
`python optimise/tune_gyro.py --classical`; the same options, `--help`). It
tunes the centre-of-mass distance z_M and the rotor's angular momentum H0 of
the floated gyro vertical with optax, minimising the mean-square
acceleration-induced deviation (Magnus 1966, the acceleration terms of (24))
over a 4-hour horizon under the default ship spectrum (`FrequencyObjective`),
and compares the optimum with the classical Schuler tunings. It shows
progress, checkpoints (and resumes after an interruption), and writes
`results.json` and three figures atomically into the output folder.
`--model nonlinear` (or `linear-time`) tunes against the time-domain objective
of (8) (or (17)) instead, on a manoeuvre and a seeded roll realisation
(`default_time_objective`; 2-3 minutes on 2 cores); the landscape figure then
shows the frequency-domain landscape with the time-domain optimiser's path.
"""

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
    # The shared command line (optimise/ is on the path when run as a script).
    from _tune_options import (
        ROBUST_OPTIONS,
        classical_space,
        frequency_objective,
        pair,
        parse,
        run_main,
    )
except KeyboardInterrupt:  # Ctrl-C while the libraries load: nothing to save
    print("tune_gyro: interrupted", file=sys.stderr)
    sys.exit(130)


def main(argv=None) -> int:
    """Run the classical problem; errors and Ctrl-C end in one line on stderr
    (exit 2 and 130), never a traceback."""
    return run_main(run, parse(argv, "tune_gyro_classical", __doc__.split("\n\n")[0]))


def run(args) -> int:
    """Optimise (z_M, H0) against the frequency-domain objective (or the
    time-domain one of `--model`); print and write the four designs' rows."""
    t_start = time.time()
    # Before any work: the results must have somewhere to go.
    sj.check_writable(args.out)
    sj.remove_stale_temporaries(args.out)  # left only by a killed run
    landscape = objective = frequency_objective(args)
    base = sj.GyroPendulum.floated_gyro_vertical(args.z0)
    if args.model != "linear":
        if not (args.span > 0 and math.isfinite(args.span)):
            raise ValueError(f"`--span` must be > 0 s, got {args.span}.")
        objective = sj.default_time_objective(
            "nonlinear" if args.model == "nonlinear" else "linear",
            span=args.span,
            seed=args.seed,
            spectrum=sj.default_ship_spectrum(),
        )
    space = classical_space(args, base)
    earth = space.earth

    # Optimise log-objective in log-parameters: the objective spans decades and
    # the Schuler valley is narrow; L-BFGS's curvature model follows it.
    config = {
        k: v
        for k, v in vars(args).items()
        if k not in ("out", "no_figures", "fresh", "grid", *ROBUST_OPTIONS)
        # The frequency-domain run's key stays what it was before these options.
        and not (args.model == "linear" and k in ("span", "seed"))
    }
    res = sj.optimise(
        sj.LogObjective(objective, space),
        space.from_design(base),
        optimiser=args.optimiser,
        steps=args.steps,
        learning_rate=args.lr,
        checkpoint=os.path.join(args.out, "checkpoint.eqx"),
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


def figures(args, objective, base, best, schuler, path, earth):
    """The landscape (of the frequency-domain objective, with the optimiser's
    path), the tuning curves and the Bode plot, each written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    H0_range = pair(args.h0_bounds, "h0-bounds")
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
