"""The main job: tune a gyro vertical with optax (run: `python optimise/tune_gyro.py`).

Foundation version: finds the Schuler tuning z_M of the default floated gyro
vertical by gradient descent on the precession tuning condition, Magnus (1966)
eq. (25) for nu = 2, and checks it against the exact root of the cubic.
"""

import argparse
import json
import os
import sys
import tempfile

import jax

# Physics in float64: z_M is tens of micrometres (README, float64 policy).
jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import optax  # noqa: E402
from tqdm import tqdm  # noqa: E402

import schuler_jax as sj  # noqa: E402


def default_design() -> sj.GyroPendulum:
    """A floated gyro vertical: 2 kg, rotor C_R = 1e-3 kg m^2 at 24 000 rpm."""
    return sj.GyroPendulum.from_rotor(
        rotor_mass=1.2,
        rotor_A=1.5e-3,
        rotor_C=1e-3,
        spin=2 * jnp.pi * 400.0,
        housing_mass=0.8,
        housing_A=2.5e-3,
        housing_C=0.5e-3,
        z_M=1e-5,
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=400, help="optax steps (%(default)s)")
    p.add_argument(
        "--lr", type=float, default=0.05, help="initial Adam step on log z_M"
    )
    p.add_argument("--out", default="results", help="output folder (%(default)s)")
    args = p.parse_args(argv)

    design = default_design()
    earth = sj.Earth()

    def loss(log_z):
        # (25) as a balance of two positive terms, m z_M - A/R = -H0/(R w2),
        # compared in logs: a smooth bowl in log z_M around the tuned design.
        d = design.replace(z_M=jnp.exp(log_z))
        w2 = sj.modes(d, earth).omega_precession
        lhs = d.m * d.z_M - d.A / earth.R
        return (jnp.log(lhs) - jnp.log(-d.H0 / (earth.R * w2))) ** 2

    # Large steps to cross decades of z_M, then decay to settle in the valley.
    opt = optax.adam(optax.cosine_decay_schedule(args.lr, args.steps, alpha=1e-4))
    log_z = jnp.log(design.z_M)
    state = opt.init(log_z)
    step = jax.jit(
        lambda x, s: (lambda lv, g: (*opt.update(g, s), lv))(
            *jax.value_and_grad(loss)(x)
        )
    )
    for _ in tqdm(range(args.steps), desc="optax (Adam on log z_M)", file=sys.stderr):
        upd, state, _ = step(log_z, state)
        log_z = optax.apply_updates(log_z, upd)

    exact = sj.tuning(design, earth)
    z_opt = float(jnp.exp(log_z))
    rows = {
        "initial": float(design.z_M),
        "optax": z_opt,
        "exact nu=2 root": float(exact.z_M_nu2),
        "fast gyro (26)": float(exact.z_M_fast_gyro),
        "body pendulum (11)": float(exact.z_M_body),
    }
    print(f"{'design':<20} {'z_M [um]':>14}")
    for k, v in rows.items():
        print(f"{k:<20} {v * 1e6:>14.8f}")
    print(
        f"relative difference optax vs exact: {abs(z_opt / rows['exact nu=2 root'] - 1):.2e}"
    )
    os.makedirs(args.out, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=args.out, suffix=".json.tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(rows, f, indent=2)
    os.replace(tmp, os.path.join(args.out, "tune_gyro.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
