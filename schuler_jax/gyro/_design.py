"""Parameters of a gyro-pendulum (Lotkreisel) or body pendulum."""

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Scalar, ScalarLike
from .._validate import as_scalar, check, finite, positive


class GyroPendulum(eqx.Module):
    """A gyro-pendulum: a symmetric rigid body (rotor + housing) suspended at a
    point A on its symmetry axis, Magnus (1966), Sect. 1.

    **Arguments:**

    - `m`: total mass of rotor and housing [kg].
    - `A`: transverse moment of inertia about the suspension point A,
        $A = A_R + A_G$ [kg m^2].
    - `C`: axial moment of inertia, $C = C_R + C_G$ [kg m^2]. A rigid body needs
        $0 \\le C \\le 2A$ (the triangle inequality of principal moments about A).
    - `z_M`: distance of the centre of mass M below A along the axis [m]
        (negative: M above A).
    - `H0`: the conserved axial component of angular momentum [kg m^2/s], almost
        all of it rotor spin, $H_0 = C_R \\Omega_R$. `H0 = 0` is the body pendulum.

    Every field is a float64 scalar array, so a design can be differentiated
    (`jax.grad`) and batched: build a batch with
    `jax.vmap(lambda z: GyroPendulum(m, A, C, z, H0))(z_values)`.
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "m": ("kg", "(0, inf)", "total mass of rotor and housing"),
        "A": ("kg m^2", "(0, inf)", "transverse moment of inertia about A"),
        "C": ("kg m^2", "[0, 2 A]", "axial moment of inertia of a rigid body"),
        "z_M": ("m", "(-inf, inf)", "centre of mass below the suspension point"),
        "H0": ("kg m^2/s", "(-inf, inf)", "axial angular momentum"),
    }

    m: Scalar
    A: Scalar
    C: Scalar
    z_M: Scalar
    H0: Scalar

    def __init__(
        self,
        m: ScalarLike,
        A: ScalarLike,
        C: ScalarLike,
        z_M: ScalarLike = 0.0,
        H0: ScalarLike = 0.0,
    ):
        self.m = positive("m", m, "kg")
        self.A = positive("A", A, "kg m^2")
        C = as_scalar("C", C)
        self.C = check(
            "C",
            C,
            jnp.isfinite(C) & (C >= 0) & (C <= 2 * self.A),
            f"in [0, 2 A] kg m^2 for a rigid body (A = {_show(self.A)} kg m^2)",
        )
        self.z_M = finite("z_M", z_M, "m")
        self.H0 = finite("H0", H0, "kg m^2/s")

    @classmethod
    def from_rotor(
        cls,
        *,
        rotor_mass: ScalarLike,
        rotor_A: ScalarLike,
        rotor_C: ScalarLike,
        spin: ScalarLike,
        housing_mass: ScalarLike = 0.0,
        housing_A: ScalarLike = 0.0,
        housing_C: ScalarLike = 0.0,
        z_M: ScalarLike = 0.0,
    ) -> "GyroPendulum":
        """A gyro-pendulum from its rotor and housing, with $H_0 = C_R \\Omega_R$.

        **Arguments:**

        - `rotor_mass`, `housing_mass`: masses [kg] (housing may be 0).
        - `rotor_A`, `housing_A`: transverse moments of inertia about the
            suspension point A [kg m^2].
        - `rotor_C`, `housing_C`: axial moments of inertia [kg m^2].
        - `spin`: rotor spin rate relative to the housing [rad/s] (the housing
            is taken not to turn about its axis).
        - `z_M`: distance of the common centre of mass below A [m].
        """
        rotor_C = as_scalar("rotor_C", rotor_C)
        parts = {
            "rotor_mass": rotor_mass,
            "housing_mass": housing_mass,
            "rotor_A": rotor_A,
            "housing_A": housing_A,
            "housing_C": housing_C,
        }
        vals = {k: as_scalar(k, v) for k, v in parts.items()}
        for k, v in vals.items():
            if k.startswith("housing"):
                vals[k] = check(k, v, jnp.isfinite(v) & (v >= 0), ">= 0")
        rotor_C = check(
            "rotor_C", rotor_C, jnp.isfinite(rotor_C) & (rotor_C > 0), "> 0 kg m^2"
        )
        spin = finite("spin", spin, "rad/s")
        return cls(
            m=vals["rotor_mass"] + vals["housing_mass"],
            A=vals["rotor_A"] + vals["housing_A"],
            C=rotor_C + vals["housing_C"],
            z_M=z_M,
            H0=rotor_C * spin,
        )

    @classmethod
    def floated_gyro_vertical(cls, z_M: ScalarLike = 1.0e-4) -> "GyroPendulum":
        """The built-in example design of the programs and benchmarks: a floated
        gyro vertical of 2 kg with a rotor of $C_R$ = 1e-3 kg m^2 at 24 000 rpm
        ($H_0$ = 2.51 kg m^2/s, nutation period 10 ms), $A$ = 4e-3 kg m^2,
        $C$ = 1.5e-3 kg m^2.

        **Arguments:**

        - `z_M`: distance of the centre of mass below the suspension point [m].
        """
        return cls.from_rotor(
            rotor_mass=1.2,
            rotor_A=1.5e-3,
            rotor_C=1e-3,
            spin=2 * jnp.pi * 400.0,
            housing_mass=0.8,
            housing_A=2.5e-3,
            housing_C=0.5e-3,
            z_M=z_M,
        )

    def replace(self, **fields) -> "GyroPendulum":
        """A copy with some fields changed (and validated again), e.g. `replace(z_M=z)`."""
        kw = dict(m=self.m, A=self.A, C=self.C, z_M=self.z_M, H0=self.H0)
        kw.update(fields)
        return GyroPendulum(**kw)


def _show(x) -> str:
    try:
        return f"{float(x):.6g}"
    except Exception:  # traced
        return "A"


__all__ = ["GyroPendulum"]
