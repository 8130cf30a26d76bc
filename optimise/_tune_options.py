"""The command line of the main job, shared by its two programs
(`tune_gyro.py`, the robust design, and `tune_gyro_classical.py`): the
options, their checks, the spectrum they select and the one-line handling of
errors and Ctrl-C. Physics and objectives live in the library.
"""

import argparse
import math
import sys

import schuler_jax as sj
from schuler_jax.cli import join_negative_values

ARCSEC = math.pi / (180 * 3600)  # rad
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


def parse(argv, prog, description):
    """The options of both programs (one parser: a run's key, `config`, and
    its checkpoints stay what they were when both were one program)."""
    p = argparse.ArgumentParser(
        prog=f"python optimise/{prog}.py", description=description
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
    args = p.parse_args(join_negative_values(sys.argv[1:] if argv is None else argv))
    if args.steps is None:
        args.steps = 40 if args.model == "linear" else 8
    return args


def pair(s, name):
    """`'lower,upper'` -> two floats; a `ValueError` naming `--name` else."""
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


def frequency_objective(args) -> sj.FrequencyObjective:
    """The `FrequencyObjective` of `--bands` of the default ship spectrum,
    with `--weights`, over the `--horizon-h` memory."""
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
    return sj.FrequencyObjective(spectrum, weights, horizon=args.horizon_h * 3600.0)


def classical_space(args, base) -> sj.DesignSpace:
    """The classical problem's design space: `--z-ratio-bounds` and
    `--h0-bounds` around `base`."""
    # z_M is optimised relative to the fast-gyro tuning (26), |H0|/(m sqrt(gR)):
    # in these coordinates the narrow Schuler valley is nearly straight.
    return sj.DesignSpace(
        base,
        {
            "z_M/z_26": pair(args.z_ratio_bounds, "z-ratio-bounds"),
            "H0": pair(args.h0_bounds, "h0-bounds"),
        },
        earth=sj.Earth(),
    )


def run_main(run, args) -> int:
    """`run(args)`, its errors and Ctrl-C ending in one line on stderr (exit 2
    and 130), never a traceback."""
    try:
        check_args(args)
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
