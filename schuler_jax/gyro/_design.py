"""Parameters of a gyro-pendulum (Lotkreisel) or body pendulum, with the three
torques of real gyro verticals (physics.md, section 1b)."""

import math

import equinox as eqx
import jax.numpy as jnp

from .._constraints import Constraint
from .._custom_types import Scalar, ScalarLike
from .._validate import constrained, finite


class GyroPendulum(eqx.Module):
    """A gyro-pendulum: a symmetric rigid body (rotor + housing) suspended at a
    point A on its symmetry axis, Magnus (1966), Sect. 1.

    **Arguments:**

    - `m`: total mass of rotor and housing [kg].
    - `A`: transverse moment of inertia about the suspension point A,
        $A = A_R + A_G$ [kg m^2].
    - `C`: axial moment of inertia, $C = C_R + C_G$ [kg m^2]. A rigid body needs
        $0 \\le C \\le 2(A - m z_M^2)$: about the centre of mass its principal
        moments are $A - m z_M^2$ (twice, parallel-axis theorem) and $C$, and
        they obey the triangle inequality. So $A \\ge m z_M^2$ and
        $C \\le 2A$; a design that breaks it cannot be built (e.g. $z_M$ =
        63 m for $A$ = 4e-3 kg m^2). Checked eagerly, and under `jit`/`vmap`
        with `eqx.error_if` like every other range.
    - `z_M`: distance of the centre of mass M below A along the axis [m]
        (negative: M above A).
    - `H0`: the conserved axial component of angular momentum [kg m^2/s], almost
        all of it rotor spin, $H_0 = C_R \\Omega_R$. `H0 = 0` is the body pendulum.

    Beyond Magnus (his assumption 4: no damping, no torques but gravity and the
    suspension point's acceleration), three torques of real instruments
    (physics.md, section 1b; `schuler_jax.gyro` applies them in every model).
    All default to zero, and then every number of the undamped model is
    unchanged, bit for bit:

    - `damping`: viscous damping $c$ of the axis's angular velocity relative
        to the local-level (non-twisting) frame [N m s], $\\ge 0$. Linear:
        $+c\\dot d$ on the left of (17).
    - `erection`: erection gain $\\kappa$ towards the apparent vertical (the
        direction of the specific force, as a level on the float senses it)
        [N m/rad], $\\ge 0$. For $H_0 > 0$ it moves the axis towards the
        apparent vertical at $(\\kappa/H_0)|e - n_a|$ (for $H_0 < 0$ it drives
        it away: wire the erection for the spin sense). Linear:
        $-i\\kappa(d - \\dot v/g)$ on the left of (17). Without enough nutation
        damping it makes the nutation grow (`modes` says so).
    - `erection_limit`: saturation $\\delta_0$ of the erection [rad], $> 0$, or
        `inf` (default: none): the torque's magnitude is capped at
        $\\kappa\\delta_0$ (a liquid switch, a torque motor at its limit). The
        time-domain models (`simulate_nonlinear`, `simulate_linear`) carry it;
        the closed form and the frequency response use the linear gain.
    - `velocity_correction`: the corrector's gain $s$ [-], in $[0, 2]$: the
        torque $H_0\\dot n_c$ is computed from a measured velocity
        $v_c = s\\,(v + \\delta v)$ (0: no corrector; 1: perfect; $\\delta v$
        the measurement error, `VelocityMeasurementError`, time domain only). Linear:
        the velocity term $i(H_0/R)v$ of (17) becomes $i(1 - s)(H_0/R)v$.

    Every field is a float64 scalar array, so a design can be differentiated
    (`jax.grad`) and batched: build a batch with
    `jax.vmap(lambda z: GyroPendulum(m, A, C, z, H0))(z_values)`.
    """

    # Allowed ranges and units, stated once (`constraints_of`): the constructor,
    # `replace`, the study and the command line read them. C: a rigid body's
    # principal moments about its centre of mass, (A - m z_M^2, A - m z_M^2, C)
    # by the parallel-axis theorem, obey the triangle inequality
    # C <= 2 (A - m z_M^2); this implies A >= m z_M^2 and C <= 2 A.
    __constraints__ = {
        "m": ("kg", "(0, inf)", "total mass of rotor and housing"),
        "A": ("kg m^2", "(0, inf)", "transverse moment of inertia about A"),
        "C": (
            "kg m^2",
            "[0, 2 A - 2 m z_M^2]",
            "axial moment of inertia; a rigid body's is at most twice its "
            "transverse moment about the centre of mass, A - m z_M^2",
        ),
        "z_M": ("m", "(-inf, inf)", "centre of mass below the suspension point"),
        "H0": ("kg m^2/s", "(-inf, inf)", "axial angular momentum"),
        "damping": ("N m s", "[0, inf)", "viscous damping relative to the level"),
        "erection": ("N m/rad", "[0, inf)", "erection gain towards the vertical"),
        "erection_limit": ("rad", "(0, inf]", "saturation of the erection; inf: none"),
        "velocity_correction": (
            "1",
            "[0, 2]",
            "velocity corrector gain s; 0: no corrector, 1: perfect",
        ),
    }

    m: Scalar
    A: Scalar
    C: Scalar
    z_M: Scalar
    H0: Scalar
    damping: Scalar
    erection: Scalar
    erection_limit: Scalar
    velocity_correction: Scalar

    def __init__(
        self,
        m: ScalarLike,
        A: ScalarLike,
        C: ScalarLike,
        z_M: ScalarLike = 0.0,
        H0: ScalarLike = 0.0,
        *,
        damping: ScalarLike = 0.0,
        erection: ScalarLike = 0.0,
        erection_limit: ScalarLike = math.inf,
        velocity_correction: ScalarLike = 0.0,
    ):
        # Each field against its constraint; C last, its range needs m, A, z_M.
        self.m = constrained(GyroPendulum, "m", m)
        self.A = constrained(GyroPendulum, "A", A)
        self.z_M = constrained(GyroPendulum, "z_M", z_M)
        self.H0 = constrained(GyroPendulum, "H0", H0)
        self.C = constrained(GyroPendulum, "C", C, m=self.m, A=self.A, z_M=self.z_M)
        self.damping = constrained(GyroPendulum, "damping", damping)
        self.erection = constrained(GyroPendulum, "erection", erection)
        self.erection_limit = constrained(
            GyroPendulum, "erection_limit", erection_limit
        )
        self.velocity_correction = constrained(
            GyroPendulum, "velocity_correction", velocity_correction
        )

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
        damping: ScalarLike = 0.0,
        erection: ScalarLike = 0.0,
        erection_limit: ScalarLike = math.inf,
        velocity_correction: ScalarLike = 0.0,
    ) -> "GyroPendulum":
        """A gyro-pendulum from its rotor and housing, with $H_0 = C_R \\Omega_R$.

        **Arguments:**

        - `rotor_mass`, `housing_mass`: masses [kg] (housing may be 0).
        - `rotor_A`, `housing_A`: transverse moments of inertia about the
            suspension point A [kg m^2].
        - `rotor_C`, `housing_C`: axial moments of inertia [kg m^2].
        - Each part must be a rigid body on its own: its axial moment at most
            twice its transverse one (`_PARTS`); the sums then meet the
            constructor's constraints, checked there with `z_M`.
        - `spin`: rotor spin rate relative to the housing [rad/s] (the housing
            is taken not to turn about its axis).
        - `z_M`: distance of the common centre of mass below A [m].
        - `damping`, `erection`, `erection_limit`, `velocity_correction`: the
            torques of real instruments, as in the constructor.
        """
        # Each part alone, so that a housing cannot make up for a bad rotor.
        vals = {}
        for k, v in (
            ("rotor_mass", rotor_mass),
            ("rotor_A", rotor_A),
            ("rotor_C", rotor_C),
            ("housing_mass", housing_mass),
            ("housing_A", housing_A),
            ("housing_C", housing_C),
        ):
            vals[k] = constrained(_PARTS, k, v, **vals)
        spin = finite("spin", spin, "rad/s")
        rotor_C = vals["rotor_C"]
        return cls(
            m=vals["rotor_mass"] + vals["housing_mass"],
            A=vals["rotor_A"] + vals["housing_A"],
            C=rotor_C + vals["housing_C"],
            z_M=z_M,
            H0=rotor_C * spin,
            damping=damping,
            erection=erection,
            erection_limit=erection_limit,
            velocity_correction=velocity_correction,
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

    @property
    def uncorrected_H0(self):
        """$(1 - s)H_0$ [kg m^2/s]: the part of the angular momentum whose
        velocity term $i(1 - s)(H_0/R)v$ of (17) a corrector of gain $s$ leaves
        (physics.md 1b); $H_0$ without a corrector."""
        return (1 - self.velocity_correction) * self.H0

    @property
    def undamped(self):
        """Whether the modes are Magnus's (no damping, no erection): then the
        roots of the characteristic equation are real (or a conjugate pair)."""
        return (self.damping == 0) & (self.erection == 0)

    def replace(self, **fields) -> "GyroPendulum":
        """A copy with some fields changed (and validated again), e.g. `replace(z_M=z)`."""
        kw = dict(
            m=self.m,
            A=self.A,
            C=self.C,
            z_M=self.z_M,
            H0=self.H0,
            damping=self.damping,
            erection=self.erection,
            erection_limit=self.erection_limit,
            velocity_correction=self.velocity_correction,
        )
        unknown = set(fields) - set(kw)
        if unknown:
            raise ValueError(
                f"`replace`: {sorted(unknown)} are not fields of GyroPendulum; "
                f"its fields are {list(kw)}."
            )
        kw.update(fields)
        return GyroPendulum(**kw)


# The parts of `from_rotor`, each checked alone (their sums are the design's).
_PARTS = {
    name: Constraint.parse(name, unit, interval, what)
    for name, unit, interval, what in (
        ("rotor_mass", "kg", "(0, inf)", "mass of the rotor"),
        ("rotor_A", "kg m^2", "(0, inf)", "the rotor's transverse moment about A"),
        ("rotor_C", "kg m^2", "(0, 2 rotor_A]", "the rotor's axial moment"),
        ("housing_mass", "kg", "[0, inf)", "mass of the housing; 0: none"),
        ("housing_A", "kg m^2", "[0, inf)", "the housing's transverse moment about A"),
        ("housing_C", "kg m^2", "[0, 2 housing_A]", "the housing's axial moment"),
    )
}


__all__ = ["GyroPendulum"]
