"""`schuler-jax freefall`: free fall and throw on the rotating Earth, Bucerius (1950)."""

import argparse

from ._main import CommandResult, add_json_flag, fmt

_DESCRIPTION = """\
Where a body dropped or thrown from a height lands on the rotating Earth: the
strict solution of Bucerius (1950) with the centrifugal terms kept, eq. (18)
(fall from rest) or eq. (20) with the corrected eta line (throw), against
Sommerfeld's Coriolis-only series (19a). Frame: south, east, up [m]; west is
negative east. Angles alpha, beta, gamma of the initial velocity are measured
to south, east and up (default: from rest; --v0 alone is a vertical throw).
"""


def _freefall(args) -> CommandResult:
    import diffrax

    from ..freefall import FreeFall, east_coriolis_leading, landing, solve_freefall

    cosines = (args.cos_alpha, args.cos_beta, args.cos_gamma)
    if all(c is None for c in cosines):
        cosines = (0.0, 0.0, 1.0)
    ca, cb, cg = (0.0 if c is None else c for c in cosines)
    ff = FreeFall.from_degrees(
        args.height,
        args.lat,
        args.v0,
        ca,
        cb,
        cg,
        g=args.g,
        omega=args.omega,
        horizon=args.horizon,
    )
    from_rest = args.v0 == 0
    eq = "(18), fall from rest" if from_rest else "(20) with the corrected eta line"
    if args.method == "exact":
        ld = landing(ff, "exact")
        t, south, east, up = ld.t, ld.south, ld.east, ld.position[2]
        method = f"exact closed form, Bucerius {eq}"
    else:
        sol = solve_freefall(ff, throw=False)
        if not bool(sol.result == diffrax.RESULTS.event_occurred):
            raise ValueError(
                "`--horizon` must be longer than the flight: the diffrax solve did "
                f"not reach the ground within {args.horizon} s ({sol.result})."
            )
        t = sol.t_end
        south, east, up = sol.end_position
        method = "diffrax Dopri8 solution of eq. (3), landing by event root find"
    # Sommerfeld's series and the exact Coriolis-only solution, each at its own
    # landing time (for a throw, (19a) extended to the same orders).
    som = landing(ff, "sommerfeld")
    cor = landing(ff, "coriolis")
    data = {
        "t_land": float(t),
        "south": float(south),
        "east": float(east),
        "up": float(up),
        "east_coriolis_leading": float(east_coriolis_leading(ff, t)),
        "east_sommerfeld": float(som.east),
        "south_sommerfeld": float(som.south),
        "t_land_sommerfeld": float(som.t),
        "east_coriolis_exact": float(cor.east),
        "south_coriolis_exact": float(cor.south),
        "t_land_coriolis_exact": float(cor.t),
        "method": method,
    }
    rows = [
        ("landing time", fmt(t), "s"),
        ("south deviation", fmt(south), "m"),
        ("east deviation (west < 0)", fmt(east), "m"),
        ("(1/3) g t^3 omega cos(lat)", fmt(data["east_coriolis_leading"]), "m"),
        ("Sommerfeld (19a): landing time", fmt(som.t), "s"),
        ("Sommerfeld (19a): south", fmt(som.south), "m"),
        ("Sommerfeld (19a): east", fmt(som.east), "m"),
        ("Coriolis-only exact: south", fmt(cor.south), "m"),
        ("Coriolis-only exact: east", fmt(cor.east), "m"),
        ("method", method, ""),
    ]
    what = "Free fall" if from_rest else "Throw"
    title = (
        f"{what} from {fmt(args.height)} m at latitude {fmt(args.lat)} deg "
        "on the rotating Earth (Bucerius 1950)"
    )
    return CommandResult(data, rows, title)


def register_freefall(subparsers: argparse._SubParsersAction) -> None:
    from ..carrier import OMEGA_EARTH
    from ..freefall import G_BAR, SIDEREAL_DAY

    parser = subparsers.add_parser(
        "freefall",
        help="east/south deviation of a fall or throw on the rotating Earth "
        "(Bucerius 1950)",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--height", type=float, required=True, help="launch height above ground [m]"
    )
    parser.add_argument(
        "--lat", type=float, required=True, help="geographic latitude [deg], -90..90"
    )
    parser.add_argument(
        "--g",
        type=float,
        default=G_BAR,
        help="effective gravity g_bar, centrifugal part included [m/s^2] (%(default)s)",
    )
    parser.add_argument(
        "--omega",
        type=float,
        default=OMEGA_EARTH,
        help="Earth rotation rate [rad/s] (%(default)s)",
    )
    throw = parser.add_argument_group("throw (default: fall from rest)")
    throw.add_argument(
        "--v0", type=float, default=0.0, help="launch speed [m/s] (%(default)s)"
    )
    for name, axis in (("alpha", "south"), ("beta", "east"), ("gamma", "up")):
        throw.add_argument(
            f"--cos-{name}",
            dest=f"cos_{name}",
            type=float,
            default=None,
            help=f"cosine of the angle of the launch velocity to {axis} "
            "(unit norm with the others; unset ones are 0; none set: straight up)",
        )
    parser.add_argument(
        "--horizon",
        type=float,
        default=SIDEREAL_DAY,
        help="longest flight accepted [s] (one sidereal day, %(default)s)",
    )
    parser.add_argument(
        "--method",
        choices=("exact", "ode"),
        default="exact",
        help="exact: closed form (18)/(20); ode: diffrax solution of (3) (%(default)s)",
    )
    add_json_flag(parser)
    parser.set_defaults(handler=_freefall)
