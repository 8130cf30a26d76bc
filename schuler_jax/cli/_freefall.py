"""`schuler-jax freefall`: free fall and throw on the rotating Earth, Bucerius (1950)."""

import argparse

from ._common import CommandResult, add_json_flag, fmt

_DESCRIPTION = """\
Where a body dropped or thrown from a height lands on the rotating Earth: the
strict solution of Bucerius (1950) with the centrifugal terms kept, eq. (18)
(fall from rest) or eq. (20) with the corrected eta line (throw), against
Sommerfeld's Coriolis-only series (19a). Frame: south, east, up [m]; west is
negative east. Angles alpha, beta, gamma of the initial velocity are measured
to south, east and up (default: from rest; --v0 alone is a vertical throw).

The model's gravity is uniform, which holds to 1 % up to an apex of R/200
(31.9 km) and a launch speed of sqrt(g R)/10 (790 m/s); beyond, the command
refuses.
"""

# Library arguments that this command spells otherwise: its messages name the
# option the user typed.
_OPTION_FOR = {"latitude_deg": "--lat"}


def _problem(args):
    from ..freefall import FreeFall

    cosines = (args.cos_alpha, args.cos_beta, args.cos_gamma)
    if all(c is None for c in cosines):
        cosines = (0.0, 0.0, 1.0)
    ca, cb, cg = (0.0 if c is None else c for c in cosines)
    try:
        return FreeFall.from_degrees(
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
    except ValueError as err:
        msg = str(err)
        for name, option in _OPTION_FOR.items():
            msg = msg.replace(f"`{name}`", f"`{option}`")
        raise ValueError(msg) from None


def _ode_landing(ff):
    """Landing time and point of the diffrax solution of (3), or `ValueError`."""
    import diffrax

    from ..freefall import solve_freefall

    sol = solve_freefall(ff, throw=False)
    if bool(sol.result == diffrax.RESULTS.successful):
        # Integrated to the horizon without an event: it never came down.
        raise ValueError(
            "`horizon` must be longer than the flight: the diffrax solution of "
            "eq. (3) does not come down to the ground within `horizon` = "
            f"{float(ff.horizon):.6g} s; the flat-Earth parabola lands after "
            f"{float(ff.parabola_time()):.6g} s (raise `horizon`)."
        )
    if not bool(sol.result == diffrax.RESULTS.event_occurred):
        raise ValueError(
            "the diffrax solution of eq. (3) failed before the landing: "
            f"{diffrax.RESULTS[sol.result]}"
        )
    return sol.t_end, sol.end_position


def _freefall(args) -> CommandResult:
    from ..freefall import east_coriolis_leading, landing

    ff = _problem(args)
    from_rest = args.v0 == 0
    eq = "(18), fall from rest" if from_rest else "(20) with the corrected eta line"
    if args.method == "exact":
        ld = landing(ff, "exact")
        t, (south, east, up) = ld.t, ld.position
        method = f"exact closed form, Bucerius {eq}"
    else:
        t, (south, east, up) = _ode_landing(ff)
        method = "diffrax Dopri8 solution of eq. (3), landing by event root find"
    # Sommerfeld's series and the exact Coriolis-only solution, each at its own
    # landing time (for a throw, (19a) extended to the same orders).
    som = landing(ff, "sommerfeld")
    cor = landing(ff, "coriolis")
    # What the rotation does: the landing point minus the flat-Earth parabola's
    # (which is the launch point for a fall from rest).
    flat_south, flat_east = (float(x) for x in ff.parabola(ff.parabola_time())[:2])
    data = {
        "t_land": float(t),
        "south": float(south),
        "east": float(east),
        "up": float(up),
        "south_deviation": float(south) - flat_south,
        "east_deviation": float(east) - flat_east,
        "from_rest": bool(from_rest),
        "east_coriolis_leading": float(east_coriolis_leading(ff, t)),
        "east_sommerfeld": float(som.east),
        "south_sommerfeld": float(som.south),
        "t_land_sommerfeld": float(som.t),
        "east_coriolis_exact": float(cor.east),
        "south_coriolis_exact": float(cor.south),
        "t_land_coriolis_exact": float(cor.t),
        "method": method,
    }
    leading = "(1/3) g t^3 omega cos(lat)"
    if from_rest:
        rows = [
            ("landing time", fmt(t), "s"),
            ("south deviation", fmt(south), "m"),
            ("east deviation (west < 0)", fmt(east), "m"),
            (f"leading east term {leading}", fmt(data["east_coriolis_leading"]), "m"),
            ("Sommerfeld (19a): landing time", fmt(som.t), "s"),
            ("Sommerfeld (19a): south", fmt(som.south), "m"),
            ("Sommerfeld (19a): east", fmt(som.east), "m"),
            ("Coriolis-only exact: south", fmt(cor.south), "m"),
            ("Coriolis-only exact: east", fmt(cor.east), "m"),
        ]
    else:
        rows = [
            ("landing time", fmt(t), "s"),
            ("landing point: south", fmt(south), "m"),
            ("landing point: east (west < 0)", fmt(east), "m"),
            ("flat-Earth landing point: south", fmt(flat_south), "m"),
            ("flat-Earth landing point: east", fmt(flat_east), "m"),
            ("deviation by the rotation: south", fmt(data["south_deviation"]), "m"),
            ("deviation by the rotation: east", fmt(data["east_deviation"]), "m"),
            (
                f"{leading}: a fall from rest's, not this throw's",
                fmt(data["east_coriolis_leading"]),
                "m",
            ),
            ("Sommerfeld (19a): landing time", fmt(som.t), "s"),
            ("Sommerfeld (19a): landing point south", fmt(som.south), "m"),
            ("Sommerfeld (19a): landing point east", fmt(som.east), "m"),
            ("Coriolis-only exact: landing point south", fmt(cor.south), "m"),
            ("Coriolis-only exact: landing point east", fmt(cor.east), "m"),
        ]
    rows.append(("method", method, ""))
    what = "Free fall" if from_rest else "Throw"
    title = (
        f"{what} from {fmt(args.height)} m at latitude {fmt(args.lat)} deg "
        "on the rotating Earth (Bucerius 1950)"
    )
    return CommandResult(data, rows, title)


def register_freefall(subparsers: argparse._SubParsersAction) -> None:
    from ..freefall import G_BAR, OMEGA_EARTH, SIDEREAL_DAY

    parser = subparsers.add_parser(
        "freefall",
        help="east/south deviation of a fall or throw on the rotating Earth "
        "(Bucerius 1950)",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--height",
        type=float,
        required=True,
        help="launch height above ground [m], 0 to R/200 (31.9 km)",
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
        "--v0",
        type=float,
        default=0.0,
        help="launch speed [m/s], 0 to sqrt(g R)/10 (790 m/s), apex <= R/200 "
        "(%(default)s)",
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
