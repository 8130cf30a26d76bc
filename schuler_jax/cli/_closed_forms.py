"""`schuler-jax modes` and `schuler-jax tune`: Magnus (1966) closed forms."""

import argparse

from ._main import CommandResult, add_earth_args, add_json_flag, fmt


def _design_args(parser: argparse.ArgumentParser, with_z: bool) -> None:
    g = parser.add_argument_group("design (SI units)")
    g.add_argument(
        "--m", type=float, required=True, help="mass of rotor + housing [kg]"
    )
    g.add_argument(
        "--A",
        type=float,
        required=True,
        help="transverse moment of inertia about the suspension point [kg m^2]",
    )
    g.add_argument(
        "--C", type=float, required=True, help="axial moment of inertia [kg m^2]"
    )
    if with_z:
        g.add_argument(
            "--z-M",
            dest="z_M",
            type=float,
            required=True,
            help="distance of the centre of mass below the suspension point [m]",
        )
    g.add_argument(
        "--H0",
        type=float,
        default=0.0,
        help="axial angular momentum (rotor spin) [kg m^2/s]; 0: body pendulum",
    )


def _build(args, z_M: float = 0.0):
    from ..carrier import Earth
    from ..gyro import GyroPendulum

    earth = Earth(R=args.R, g=args.g)
    design = GyroPendulum(m=args.m, A=args.A, C=args.C, z_M=z_M, H0=args.H0)
    return design, earth


def _modes(args) -> CommandResult:
    from ..gyro import modes

    design, earth = _build(args, args.z_M)
    md = modes(design, earth)
    data = {
        "k": float(md.k),
        "omega_nutation": float(md.omega_nutation),
        "omega_precession": float(md.omega_precession),
        "period_nutation_s": float(md.period_nutation),
        "period_precession_s": float(md.period_precession),
        "stable": bool(md.stable),
    }
    rows = [
        ("stiffness k, eq. (12)", fmt(md.k), "N m/rad"),
        ("nutation frequency w1, eq. (18)", fmt(md.omega_nutation), "rad/s"),
        ("precession frequency w2, eq. (18)", fmt(md.omega_precession), "rad/s"),
        ("nutation period", fmt(md.period_nutation), "s"),
        ("precession period", fmt(md.period_precession), "s"),
        ("precession period", fmt(float(md.period_precession) / 60), "min"),
        ("stable", fmt(bool(md.stable)), ""),
    ]
    title = "Modes of the gyro-pendulum (Magnus 1966, eqs. 12, 18)"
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
    title = "Schuler tuning z_M (Magnus 1966, eqs. 11, 25, 26)"
    return CommandResult(data, rows, title)


def register_modes(sub) -> None:
    p = sub.add_parser(
        "modes",
        help="nutation and precession of a gyro-pendulum (eqs. 12, 18)",
        description=(
            "Stiffness k (eq. 12), nutation and precession frequencies (eq. 18) and "
            "periods of a gyro-pendulum; H0 = 0 is the body pendulum (modes "
            "+-sqrt(k/A))."
        ),
    )
    _design_args(p, with_z=True)
    add_earth_args(p)
    add_json_flag(p)
    p.set_defaults(handler=_modes)


def register_tune(sub) -> None:
    p = sub.add_parser(
        "tune",
        help="Schuler tuning distances z_M (eqs. 11, 25, 26)",
        description=(
            "Centre-of-mass distances z_M that tune the device: body pendulum "
            "(eq. 11), the exact roots of the tuning conditions (25) for nu = 1 "
            "and nu = 2, the paper's quadratic and the fast-gyro formula (26)."
        ),
    )
    _design_args(p, with_z=False)
    add_earth_args(p)
    add_json_flag(p)
    p.set_defaults(handler=_tune)
