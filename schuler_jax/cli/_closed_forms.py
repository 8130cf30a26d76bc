"""`schuler-jax modes`, `tune` and `response`: Magnus (1966) closed forms, with
the damping, erection and velocity correction of real instruments
(physics.md 1b)."""

import argparse
import math
import sys

from ._common import CommandResult, add_earth_args, add_json_flag, fmt


def _help(field: str, extra: str = "") -> str:
    """An option's help from the design's own constraint (`__constraints__`,
    the one statement of each range): what it is, its unit and range."""
    from .._constraints import constraints_of
    from ..gyro import GyroPendulum

    c = constraints_of(GyroPendulum)[field]
    return f"{c.description}: {c.words}{extra}".replace("%", "%%")


def _design_args(parser: argparse.ArgumentParser, with_z: bool) -> None:
    g = parser.add_argument_group("design (SI units)")
    g.add_argument("--m", type=float, required=True, help=_help("m"))
    g.add_argument("--A", type=float, required=True, help=_help("A"))
    g.add_argument("--C", type=float, required=True, help=_help("C"))
    if with_z:
        g.add_argument(
            "--z-M", dest="z_M", type=float, required=True, help=_help("z_M")
        )
    g.add_argument(
        "--H0", type=float, default=0.0, help=_help("H0", "; 0: body pendulum (0)")
    )


def _torque_args(parser: argparse.ArgumentParser, correction: bool) -> None:
    """`--damping`, `--erection` (and `--velocity-correction`), physics.md 1b;
    their help and ranges are the design's own (`GyroPendulum.__constraints__`)."""
    g = parser.add_argument_group("torques of real instruments (physics.md 1b)")
    g.add_argument("--damping", type=float, default=0.0, help=_help("damping", " (0)"))
    g.add_argument(
        "--erection", type=float, default=0.0, help=_help("erection", " (0)")
    )
    if correction:
        g.add_argument(
            "--velocity-correction",
            dest="velocity_correction",
            type=float,
            default=0.0,
            help=_help("velocity_correction", " (0)"),
        )


def _build(args, z_M: float = 0.0):
    from ..carrier import Earth
    from ..gyro import GyroPendulum

    earth = Earth(R=args.R, g=args.g)
    torques = {
        k: getattr(args, k)
        for k in ("damping", "erection", "velocity_correction")
        if hasattr(args, k)
    }
    design = GyroPendulum(m=args.m, A=args.A, C=args.C, z_M=z_M, H0=args.H0, **torques)
    return design, earth


def _decay_time(tau) -> float | None:
    """1/Im w [s] for JSON: `None` (null) for an undamped mode."""
    tau = float(tau)
    return None if math.isinf(tau) else tau


def _compiled(f):
    """`f` as one compiled program (eqx.filter_jit): a command's closed form
    is then one compilation, which the persistent cache keeps between calls,
    instead of one per array operation."""
    import equinox as eqx

    return eqx.filter_jit(f)


def _modes(args) -> CommandResult:
    from ..gyro import modes

    design, earth = _build(args, args.z_M)
    md = _compiled(modes)(design, earth)
    data = {
        "k": float(md.k),
        "omega_nutation": float(md.omega_nutation),
        "omega_precession": float(md.omega_precession),
        "period_nutation_s": float(md.period_nutation),
        "period_precession_s": float(md.period_precession),
        "stable": bool(md.stable),
        "decay_time_nutation_s": _decay_time(md.decay_time_nutation),
        "decay_time_precession_s": _decay_time(md.decay_time_precession),
    }
    rows = [
        ("stiffness k, eq. (12)", fmt(md.k), "N m/rad"),
        ("nutation frequency w1, eq. (18)", fmt(md.omega_nutation), "rad/s"),
        ("precession frequency w2, eq. (18)", fmt(md.omega_precession), "rad/s"),
        ("nutation period", fmt(md.period_nutation), "s"),
        ("precession period", fmt(md.period_precession), "s"),
        ("precession period", fmt(float(md.period_precession) / 60), "min"),
        ("nutation decay time 1/Im w1 (< 0: grows)", fmt(md.decay_time_nutation), "s"),
        (
            "precession decay time 1/Im w2 (< 0: grows)",
            fmt(md.decay_time_precession),
            "s",
        ),
        ("stable", fmt(bool(md.stable)), ""),
    ]
    title = "Modes of the gyro-pendulum (Magnus 1966, eqs. 12, 18; physics.md 1b)"
    if not bool(md.stable):
        print(f"schuler-jax modes: {md.verdict()}", file=sys.stderr)
    return CommandResult(data, rows, title)


def _response(args) -> CommandResult:
    from .._validate import positive
    from ..gyro import modes, transfer_function

    period = float(positive("period", args.period, "s"))
    design, earth = _build(args, args.z_M)
    W = 2 * math.pi / period

    def both(design, earth, W):
        return (
            transfer_function(design, W, earth).total,
            transfer_function(design, -W, earth).total,
            modes(design, earth),
        )

    tf_plus, tf_minus, md = _compiled(both)(design, earth, W)
    tf_plus, tf_minus = complex(tf_plus), complex(tf_minus)
    data = {
        "G_plus": abs(tf_plus),
        "G_minus": abs(tf_minus),
        "phase_plus_deg": math.degrees(math.atan2(tf_plus.imag, tf_plus.real)),
        "phase_minus_deg": math.degrees(math.atan2(tf_minus.imag, tf_minus.real)),
    }
    rows = [
        ("angular frequency W = 2 pi/T", fmt(W), "rad/s"),
        ("|G(+W)|, anticlockwise", fmt(data["G_plus"]), "rad/(m/s^2)"),
        ("phase of G(+W)", fmt(data["phase_plus_deg"]), "deg"),
        ("|G(-W)|, clockwise", fmt(data["G_minus"]), "rad/(m/s^2)"),
        ("phase of G(-W)", fmt(data["phase_minus_deg"]), "deg"),
    ]
    if not bool(md.stable):
        print(
            f"schuler-jax response: {md.verdict()} The steady response is never "
            "reached.",
            file=sys.stderr,
        )
    title = (
        "Frequency response of (17) to a circular acceleration e^{iWt} "
        "(Magnus 1966; physics.md 1b)"
    )
    return CommandResult(data, rows, title)


def _tune(args) -> CommandResult:
    from ..gyro import tuning

    design, earth = _build(args)
    tn = tuning(design, earth)
    data = {
        "z_M_body": float(tn.z_M_body),
        "z_M_nu1": float(tn.z_M_nu1),
        "z_M_nu2": float(tn.z_M_nu2),
        "z_M_quadratic": float(tn.z_M_quadratic),
        "z_M_fast_gyro": float(tn.z_M_fast_gyro),
        "period_precession_s": float(tn.period_precession),
        "feasible": bool(tn.feasible),
        "stable": bool(tn.stable),
        "body_pendulum_stable": bool(tn.body_stable),
    }
    rows = [
        ("body pendulum A/(mR), eq. (11)", fmt(tn.z_M_body), "m"),
        ("exact nu = 1 root of (25)", fmt(tn.z_M_nu1), "m"),
        ("exact nu = 2 root of (25)", fmt(tn.z_M_nu2), "m"),
        ("paper's quadratic (nu = 2)", fmt(tn.z_M_quadratic), "m"),
        ("fast gyro, eq. (26)", fmt(tn.z_M_fast_gyro), "m"),
        ("precession period at nu = 2", fmt(tn.period_precession), "s"),
        ("precession period at nu = 2", fmt(float(tn.period_precession) / 60), "min"),
    ]
    rows += [
        ("feasible: C <= 2 (A - m z_M^2) at nu = 2", fmt(bool(tn.feasible)), ""),
        ("stable at nu = 2", fmt(bool(tn.stable)), ""),
        ("body pendulum stable: 3 C < 4 A", fmt(bool(tn.body_stable)), ""),
    ]
    title = "Schuler tuning z_M (Magnus 1966, eqs. 11, 25, 26)"
    why = tn.verdict()
    if why:
        print(f"schuler-jax tune: {why}.", file=sys.stderr)
    return CommandResult(data, rows, title)


def register_modes(sub) -> None:
    p = sub.add_parser(
        "modes",
        help="nutation and precession of a gyro-pendulum (eqs. 12, 18)",
        description=(
            "Stiffness k (eq. 12), nutation and precession frequencies (eq. 18) and "
            "periods of a gyro-pendulum; H0 = 0 is the body pendulum (modes "
            "+-sqrt(k/A)). With damping and erection the modes are complex: decay "
            "times 1/Im w (null when undamped, negative when the mode grows) and "
            "`stable` false when any mode grows (the verdict on stderr names it)."
        ),
    )
    _design_args(p, with_z=True)
    _torque_args(p, correction=False)
    add_earth_args(p)
    add_json_flag(p)
    p.set_defaults(handler=_modes)


def register_response(sub) -> None:
    p = sub.add_parser(
        "response",
        help="frequency response |G(W)| of (17) to circular accelerations",
        description=(
            "Frequency response G(W) of the linear model (17), with damping, "
            "erection and velocity correction (physics.md 1b), to a circularly "
            "polarised horizontal acceleration of period T: at W = +2 pi/T "
            "(anticlockwise seen from above) and W = -2 pi/T (clockwise); "
            "|G| in rad per m/s^2 and its phase in degrees."
        ),
    )
    _design_args(p, with_z=True)
    p.add_argument(
        "--period",
        type=float,
        required=True,
        help="period T of the circular acceleration [s], > 0",
    )
    _torque_args(p, correction=True)
    add_earth_args(p)
    add_json_flag(p)
    p.set_defaults(handler=_response)


def register_tune(sub) -> None:
    p = sub.add_parser(
        "tune",
        help="Schuler tuning distances z_M (eqs. 11, 25, 26)",
        description=(
            "Centre-of-mass distances z_M that tune the device: body pendulum "
            "(eq. 11), the exact roots of the tuning conditions (25) for nu = 1 "
            "and nu = 2, the paper's quadratic and the fast-gyro formula (26). "
            "The roots are computed for any numbers; three flags say whether they "
            "describe a real instrument: `feasible` (a rigid body can have the "
            "nu = 2 tuning: C <= 2 (A - m z_M^2)), `stable` (the design is stable "
            "there) and `body_pendulum_stable` (3 C < 4 A). When one is false the "
            "exit status stays 0 and stderr says why in one line."
        ),
    )
    _design_args(p, with_z=False)
    add_earth_args(p)
    add_json_flag(p)
    p.set_defaults(handler=_tune)
