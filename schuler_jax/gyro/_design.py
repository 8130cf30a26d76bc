"""Parameters of a gyro-pendulum (Lotkreisel) or body pendulum, with the three
torques of real gyro verticals (physics.md, section 1b), the reference its
damper acts against and its erection as it is built (physics.md 1c)."""

import math
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer

from .._constraints import Constraint, constraints_of
from .._custom_types import Scalar, ScalarLike
from .._validate import ParameterTypeError, constrained, finite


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

    How the instrument is built (physics.md 1c). Every one defaults to the
    ideal of 1b, and then every number above stays as it is; the time-domain
    models (`simulate_nonlinear`, `simulate_linear`, the time objectives)
    carry them all, `linear_closed_form` and the frequency domain only the
    damping reference (the erection there is the linear gain, and they say so):

    - `damping_reference`: what the damper acts against (static): `"level"`
        (default) the non-twisting level frame, $n\times\\dot n$: an active,
        level-referenced damper; `"case"` the instrument's case, whose
        horizontal angular velocity is the carrier's attitude rate (roll,
        pitch; `AbstractMotion.case_angular_velocity`): a passive fluid
        damper. Linear: the forcing $-ic(\\omega_{case} - n\times\\dot n)$ on
        the right of (17), a roll $\theta$ about the forward axis $f$ giving
        $-ic\\dot\theta f$ (`schuler_jax.gyro._torques`).
    - `erection_axis_limit`: per-axis saturation $\\delta_a$ of the erection
        [rad], $> 0$ or `inf`, or `None` (default: none): each level reads
        the tilt along one of the case's axes (forward, left), and its
        command is clipped to $\\pm\\delta_a$ (a square, where
        `erection_limit` is a circle).
    - `erection_cutoff_acceleration`: the erection is cut off where the
        horizontal specific force $|\\dot v_h|$ exceeds it [m/s^2], $> 0$ or
        `inf`, or `None` (default: never). At rest the Earth's centripetal
        acceleration alone is $\\Omega^2R\\sin\varphi\\cos\varphi$ (0.017
        m/s^2 at 45 deg): set it above that.
    - `erection_cutoff_turn_rate`: the erection is cut off where the case's
        inertial yaw rate $|\\omega_{case}\\cdot n|$ exceeds it [rad/s],
        $> 0$ or `inf`, or `None` (default: never).
    - `erection_switch_width`: the width $w$ of the smooth switches (static)
        [-], in $(0, 1]$ (default 0.05): a cut-off's gate falls from 0.99 at
        about $(1 - w)$ times its threshold to 0.01 at $(1 + w)$ times it (a
        logistic in the squared ratio: analytic, so objectives through it
        are smooth; for $w = 0.05$ it is 1 to round-off below 0.5 of the
        threshold), and the start-up gain hands over to the running gain
        between $(1 \\mp w)$ times `startup_duration`.
    - `level_lag`: the first-order lag $T_L$ of the levels [s], $> 0$, or
        `None` (default: none): the erection acts on the levels' filtered
        reading $y$, $T_L\\dot y = \tau - y$ ($\tau$ the tilt they read, in
        the case's axes). This adds $y$ to the models' state (started on
        the reading at `t0`).
    - `startup_erection`, `startup_duration`: a start-up mode, both or
        neither (default `None`: none): the gain is `startup_erection`
        $\\kappa_s$ [N m/rad], $\\ge 0$, for the first `startup_duration`
        $T_s$ [s], $> 0$, after the instrument is switched on at $t = 0$
        (the motion's time origin), then `erection`. The stability checks
        (`modes`) see the running gain: a start-up gain above the damping's
        $c\\,\\omega_1$ makes the nutation grow while it lasts.

    `damping_reference` is a static field of the design, not an argument of
    the simulators: it says how the instrument is built (a passive or an
    active damper), so every model and objective that is given the design
    (the frequency domain's too) sees the same instrument, and it selects a
    forcing term rather than a value, so it is part of the pytree's
    structure.

    Every numeric field is a float64 scalar array, so a design can be
    differentiated (`jax.grad`) and batched: build a batch with
    `jax.vmap(lambda z: GyroPendulum(m, A, C, z, H0))(z_values)`. A field
    that is `None` is absent from the pytree: its model terms are not
    built at all (designs batch together when they agree on which are
    `None`; use `inf` for a cut-off or limit that never acts).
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
        "erection_axis_limit": (
            "rad",
            "(0, inf]",
            "per-axis (square) saturation of the erection; inf: none",
        ),
        "erection_cutoff_acceleration": (
            "m/s^2",
            "(0, inf]",
            "horizontal specific force above which the erection is cut off",
        ),
        "erection_cutoff_turn_rate": (
            "rad/s",
            "(0, inf]",
            "yaw rate of the case above which the erection is cut off",
        ),
        "erection_switch_width": (
            "1",
            "(0, 1]",
            "relative width of the erection's smooth switches",
        ),
        "level_lag": ("s", "(0, inf)", "first-order lag of the erection's levels"),
        "startup_erection": ("N m/rad", "[0, inf)", "erection gain at start-up"),
        "startup_duration": ("s", "(0, inf)", "duration of the start-up gain"),
    }

    # What the damper acts against (`damping_reference`).
    DAMPING_REFERENCES = ("level", "case")

    m: Scalar
    A: Scalar
    C: Scalar
    z_M: Scalar
    H0: Scalar
    damping: Scalar
    erection: Scalar
    erection_limit: Scalar
    velocity_correction: Scalar
    erection_axis_limit: Scalar | None
    erection_cutoff_acceleration: Scalar | None
    erection_cutoff_turn_rate: Scalar | None
    level_lag: Scalar | None
    startup_erection: Scalar | None
    startup_duration: Scalar | None
    damping_reference: str = eqx.field(static=True)
    erection_switch_width: float = eqx.field(static=True)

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
        damping_reference: str = "level",
        erection_axis_limit: ScalarLike | None = None,
        erection_cutoff_acceleration: ScalarLike | None = None,
        erection_cutoff_turn_rate: ScalarLike | None = None,
        erection_switch_width: float = 0.05,
        level_lag: ScalarLike | None = None,
        startup_erection: ScalarLike | None = None,
        startup_duration: ScalarLike | None = None,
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
        if damping_reference not in GyroPendulum.DAMPING_REFERENCES:
            raise ValueError(
                f"`damping_reference` must be one of "
                f"{GyroPendulum.DAMPING_REFERENCES} (what the damper acts "
                "against: 'level', the non-twisting level frame, an active "
                f"damper; 'case', the carrier's case, a passive one), got "
                f"{damping_reference!r}."
            )
        self.damping_reference = damping_reference
        self.erection_axis_limit = _optional("erection_axis_limit", erection_axis_limit)
        self.erection_cutoff_acceleration = _optional(
            "erection_cutoff_acceleration", erection_cutoff_acceleration
        )
        self.erection_cutoff_turn_rate = _optional(
            "erection_cutoff_turn_rate", erection_cutoff_turn_rate
        )
        # Static (a declaration of the switches' shape, not a design variable):
        # checked eagerly against its constraint.
        self.erection_switch_width = _static(
            "erection_switch_width", erection_switch_width
        )
        self.level_lag = _optional("level_lag", level_lag)
        if (startup_erection is None) != (startup_duration is None):
            raise ValueError(
                "`startup_erection` and `startup_duration` go together (the "
                "start-up gain [N m/rad] and how long it runs [s]): give both "
                f"or neither; got startup_erection={startup_erection!r}, "
                f"startup_duration={startup_duration!r}."
            )
        self.startup_erection = _optional("startup_erection", startup_erection)
        self.startup_duration = _optional("startup_duration", startup_duration)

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
        **built,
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
        - `built`: how the instrument is built (`damping_reference`, the
            erection's `erection_axis_limit`, cut-offs, `level_lag`, start-up),
            keywords of the constructor.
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
            **built,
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
    def has_erection_logic(self) -> bool:
        """Whether the erection is more than the gain and circular limit of
        1b (an axis limit, a cut-off, a level lag or a start-up mode: the
        time domain's; `linear_closed_form` and the frequency domain leave
        them out). Structural (which fields are not `None`), so static."""
        return any(
            getattr(self, f) is not None
            for f in (
                "erection_axis_limit",
                "erection_cutoff_acceleration",
                "erection_cutoff_turn_rate",
                "level_lag",
                "startup_erection",
            )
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
        kw: dict[str, Any] = dict(
            m=self.m,
            A=self.A,
            C=self.C,
            z_M=self.z_M,
            H0=self.H0,
            damping=self.damping,
            erection=self.erection,
            erection_limit=self.erection_limit,
            velocity_correction=self.velocity_correction,
            damping_reference=self.damping_reference,
            erection_axis_limit=self.erection_axis_limit,
            erection_cutoff_acceleration=self.erection_cutoff_acceleration,
            erection_cutoff_turn_rate=self.erection_cutoff_turn_rate,
            erection_switch_width=self.erection_switch_width,
            level_lag=self.level_lag,
            startup_erection=self.startup_erection,
            startup_duration=self.startup_duration,
        )
        unknown = set(fields) - set(kw)
        if unknown:
            raise ValueError(
                f"`replace`: {sorted(unknown)} are not fields of GyroPendulum; "
                f"its fields are {list(kw)}."
            )
        kw.update(fields)
        return GyroPendulum(**kw)


def _static(name: str, value) -> float:
    """A static field (a Python float, part of the pytree's structure),
    checked on the host against the field's constraint, also under `jit`."""
    if isinstance(value, Tracer):
        raise ValueError(
            f"`{name}` is static (it sets the model's structure): give a "
            "number, not a traced value."
        )
    if isinstance(value, str | bytes | bool | np.bool_) or value is None:
        raise ParameterTypeError(
            f"`{name}` must be a real number [float], got {value!r} "
            f"({type(value).__name__})."
        )
    x = np.asarray(value, dtype=np.float64)
    if x.shape != ():
        raise ValueError(f"`{name}` must be a scalar, got shape {x.shape}.")
    c = constraints_of(GyroPendulum)[name]
    if not bool(c.holds(None, {name: x})):
        raise ValueError(
            f"`{name}` must be finite and {c.words} ({c.description}); got {float(x)}."
        )
    return float(x)


def _optional(name: str, value):
    """A field that may be absent: `None` stays `None` (the feature is not
    built), a value is checked against the field's constraint."""
    return None if value is None else constrained(GyroPendulum, name, value)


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
