"""The full nonlinear gyro-pendulum, Magnus (1966), eq. (8), and its solution.

Eq. (8), $A \\ddot e + H_0 (\\dot e \\times e) + k e = F$, with
$F = m z_M \\dot v + [m g z_M - (3g/R)(C - A)(e \\cdot n)] n$, is exact for
the gyro-pendulum model: any deviation, any speed, gravity gradient included.
The multiplier k is not free: it is the constraint force that keeps
$|e| = 1$, $k = A|\\dot e|^2 + F \\cdot e$ (dot (8) with e). Two equivalent
explicit forms are implemented:

- `SphereField`, state $(e, \\dot e)$:
  $A \\ddot e = (I - e e^T) F - H_0 (\\dot e \\times e) - A |\\dot e|^2 e$.
  For generic solvers (the tight-tolerance reference).
- `GyroField`, state $(e, H)$ with $H = H_0 e + A (e \\times \\dot e)$ the
  angular momentum about A: $\\dot e = (H \\times e)/A$, $\\dot H = e \\times F$.
  For the fast-gyro solver `FastGyro`, which keeps $|e| = 1$ and
  $H \\cdot e = H_0$ exactly.

Heave ($|R|$ not constant) is handled by evaluating gravity at the actual
radius: $g \\to \\mu/|R|^2$ and $3g/R \\to 3\\mu/|R|^3$.

The torques of real instruments (damping, erection, velocity correction;
physics.md 1b, `schuler_jax.gyro._torques`) enter both forms as a torque $M$
perpendicular to $e$: $+M \\times e$ on the right of (8) in `SphereField`,
$\\dot H = e \\times F + M$ in `GyroField`. All three zero: Magnus's (8).

The comparison with the linear model (17) (stiffness change $|v|^2/(gR)$,
$|d|^2$ terms, heave modulation of k, frame twist) needs `schuler_jax._linear`;
its hook is `NonlinearSolution.deviation` (complex $d_E + i d_N$, the same
convention as (17)) and `NonlinearSolution.n`/`east`/`north`.
"""

import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from .._custom_types import RealScalarLike, Scalar, ScalarLike, Vector3
from .._validate import is_concrete
from .._x64 import ensure_x64
from ..carrier import AbstractMotion, harmonic_phasors, harmonic_sum, local_axes
from ._arguments import check_arguments
from ._closed_forms import modes
from ._design import GyroPendulum
from ._drift import GyroDrift
from ._fast_gyro import AbstractSplitField, FastGyro
from ._initial import (
    nonlinear_quasi_steady_state,
    velocity_term,
    vertical_initial_state,
)
from ._stepping import with_breakpoints
from ._torques import (
    VelocityMeasurementError,
    extras,
    level_reading,
    torque_from,
    unpack_extras,
)


class NonlinearResults(dfx.RESULTS):  # pyright: ignore
    """diffrax's `RESULTS`, plus the ways a gyro-pendulum simulation can fail."""

    unstable_design = (
        "The design is unstable: H0^2 + 4 A k < 0 (or k <= 0 with H0 = 0), with "
        "k = m g z_M - (3g/R)(C - A) (Magnus (1966), eqs. 12, 18: the modes are not "
        "real), or with damping and erection a mode grows (Im w < 0; see "
        "`modes(design).verdict()`). Raise z_M, lower C, spin the rotor faster, or "
        "damp the nutation (damping > erection/omega_1)."
    )
    deviation_bound_exceeded = (
        "The deviation |e - n| grew past `max_deviation`: the indicator has toppled "
        "or the disturbance is too violent for this design."
    )
    nonfinite_solution = (
        "The solution became NaN or infinite (solver failure); try a smaller step "
        "or a tighter tolerance."
    )
    start_outside_validity = (
        "The default start, the quasi-steady state (`nonlinear_quasi_steady_state`: "
        "the axis deviated by the velocity term i H0 v/(R k) of (24)), is more than "
        "`max_deviation` off the vertical or is no state at all (|i H0 v/(R k)| >= "
        "1): a stiffness k too small for the rotor's H0, e.g. an uncorrected "
        "design with z_M near A/(m R). The run was not integrated from there. "
        "Start elsewhere with `e0=`/`edot0=` (`vertical_initial_state(design, "
        "motion, t0)`: on the vertical), or stiffen the design (a larger z_M, or "
        "a velocity correction)."
    )


def _frame(motion: AbstractMotion, t) -> tuple[Vector3, Scalar, Vector3]:
    R = motion.position(t)
    r = jnp.linalg.norm(R)
    return R, r, R / r


def kinematics(
    motion: AbstractMotion,
    t: ScalarLike,
    measurement_error: VelocityMeasurementError | None = None,
) -> Float[Array, " 13"]:
    r"""What eq. (8) needs of the motion at time `t`, packed as one array:
    $(n, |R|, \dot v, v, \delta v)$ (unit radial vector, radius [m], inertial
    acceleration [m/s^2] and velocity [m/s] of A, and the corrector's velocity
    measurement error [m/s], zero without a `measurement_error`)."""
    _, r, n = _frame(motion, t)
    v = motion.velocity(t)
    if measurement_error is None:
        dv = jnp.zeros(3)
    else:
        _, east, north = local_axes(motion, t)
        dv = measurement_error.inertial(t, east, north)
    return jnp.concatenate([n, r[None], motion.acceleration(t), v, dv])


def extra_kinematics(
    motion: AbstractMotion, t: ScalarLike, names: tuple, drift: GyroDrift | None
) -> Float[Array, " k"]:
    r"""The time-only inputs `names` (`_torques.extras`) that the built
    instrument's torques need in (8), packed after `kinematics`: the time
    [s], the case's angular velocity [rad/s]
    (`AbstractMotion.case_angular_velocity`), its forward axis (the motion's
    `forward`, made perpendicular to $n$) and the drift torque [N m]
    (inertial, horizontal, before the projection)."""
    t = jnp.asarray(t, dtype=float)
    parts = []
    if "t" in names:
        parts.append(t[None])
    if "omega" in names:
        parts.append(motion.case_angular_velocity(t))
    if "forward" in names or "drift" in names:
        n, east, north = local_axes(motion, t)
        f = motion.forward(t)
        f = f - jnp.dot(f, n) * n
        f = f / jnp.linalg.norm(f)
        if "forward" in names:
            parts.append(f)
        if "drift" in names:
            assert drift is not None  # `extras` names it only with a drift
            parts.append(drift.inertial(t, east, north, f))
    return jnp.concatenate(parts) if parts else jnp.zeros((0,))


def forcing_from(design: GyroPendulum, earth, kin, e: Vector3) -> Vector3:
    """`forcing` from packed `kinematics`."""
    n, r, vdot = kin[:3], kin[3], kin[4:7]
    g = earth.mu / r**2
    en = jnp.dot(e, n)
    radial = design.m * g * design.z_M - (3 * g / r) * (design.C - design.A) * en
    return design.m * design.z_M * vdot + radial * n


def forcing(
    design: GyroPendulum, motion: AbstractMotion, t: ScalarLike, e: Vector3
) -> Vector3:
    r"""The applied force term of Magnus (1966), eq. (8) [kg m^2/s^2 = N m]:
    $F = m z_M \dot v + [m g z_M - (3g/R)(C - A)(e \cdot n)] n$,
    with gravity at the actual radius, $g = \mu/|R|^2$, $3g/R = 3\mu/|R|^3$
    (heave). The torque about A is $e \times F$: the acceleration of A,
    homogeneous gravity, and the gravity gradient (eqs. 1-7).

    **Arguments:**

    - `design`: the gyro-pendulum.
    - `motion`: the motion of the suspension point A.
    - `t`: time [s].
    - `e`: unit axis vector (inertial axes).
    """
    return forcing_from(design, motion.earth, kinematics(motion, t), e)


class SphereField(eqx.Module):
    """Eq. (8) of Magnus (1966) as an explicit ODE on the unit sphere, state
    $(e, \\dot e)$:
    $A \\ddot e = (I - e e^T) F - H_0 (\\dot e \\times e) - A |\\dot e|^2 e
    + M \\times e$,
    i.e. $k(t) = A |\\dot e|^2 + F \\cdot e$, the constraint force (never a free k),
    and $M \\perp e$ the torque of damping, erection and velocity correction
    (physics.md 1b; zero for Magnus's device).

    **Arguments:**

    - `design`: the `GyroPendulum`.
    - `motion`: an `AbstractMotion` of the suspension point.
    - `measurement_error`: the corrector's measurement error (`VelocityMeasurementError`),
        or `None`.

    Called as a diffrax vector field `field(t, (e, edot), args)`.
    """

    design: GyroPendulum
    motion: AbstractMotion
    measurement_error: VelocityMeasurementError | None = None
    drift: GyroDrift | None = None

    def __call__(self, t, y, args):
        del args
        e, edot = y[0], y[1]
        d = self.design
        F = forcing(d, self.motion, t, e)
        k = d.A * jnp.dot(edot, edot) + jnp.dot(F, e)
        eddot = (F - d.H0 * jnp.cross(edot, e) - k * e) / d.A
        # The torques from their own evaluation of the kinematics, behind a
        # barrier: sharing no value with Magnus's terms above keeps XLA's
        # fusion of those (and with it its FMA contractions) as it was without
        # the torques, so with all three zero his numbers stay bit for bit.
        t_, e_, edot_ = jax.lax.optimization_barrier((t, e, edot))
        names = extras(d, self.drift)
        kin = kinematics(self.motion, t_, self.measurement_error)
        extra = unpack_extras(
            names, "nonlinear", extra_kinematics(self.motion, t_, names, self.drift)
        )
        level = _level_state(d, y)
        M = torque_from(
            d, self.motion.earth, kin, e_, jnp.cross(e_, edot_), extra, level
        )
        out = (edot, eddot + jnp.cross(M, e_) / d.A)
        return out + _level_rate(d, self.motion.earth, kin, e_, extra, level)


class GyroField(AbstractSplitField):
    """Eq. (8) of Magnus (1966) in angular-momentum form, state $(e, H)$ with
    $H = H_0 e + A (e \\times \\dot e)$ (angular momentum about A):
    $\\dot e = (H \\times e)/A$, $\\dot H = e \\times F(e, t) + M$, with $M \\perp e$
    the torque of damping, erection and velocity correction (physics.md 1b),
    whose damping reads the axis's rate as $e \\times \\dot e = (H - H_0 e)/A$.
    Both $|e| = 1$ and $H \\cdot e = H_0$ are exact invariants.

    **Arguments:**

    - `design`: the `GyroPendulum`.
    - `motion`: an `AbstractMotion` of the suspension point.
    - `measurement_error`: the corrector's measurement error (`VelocityMeasurementError`),
        or `None`.
    """

    design: GyroPendulum
    motion: AbstractMotion
    measurement_error: VelocityMeasurementError | None = None
    drift: GyroDrift | None = None

    def kinematics(self, t) -> Float[Array, " n"]:
        """The time-only part, `kinematics(motion, t, measurement_error)`,
        then the built instrument's `extra_kinematics` (none for the ideal
        one); `FastGyro` evaluates it once per stage time, batched, instead of
        once per stage."""
        kin = kinematics(self.motion, t, self.measurement_error)
        names = extras(self.design, self.drift)
        if not names:
            return kin
        more = extra_kinematics(self.motion, t, names, self.drift)
        return jnp.concatenate([kin, more])

    def harmonic_frequencies(self) -> Float[Array, " k"]:
        """The motion's harmonic lines [rad/s]
        (`AbstractMotion.harmonic_frequencies`), which `FastGyro` propagates
        exactly."""
        return self.motion.harmonic_frequencies()

    def harmonic_kinematics(self, t) -> Float[Array, " n"]:
        """`kinematics(t)` with the lines' velocity and acceleration taken out
        of $v$ and $\\dot v$ (`AbstractMotion.harmonic_kinematics`), then the
        lines' coefficients: acceleration's, then velocity's, `(k, 2, 3)` each,
        flattened [m/s^2, m/s]; with the case's angular velocity among the
        extras, its lines too (`AbstractMotion.harmonic_case_rates`), last.
        Without lines: `kinematics(t)`."""
        kin = self.kinematics(t)
        omega = self.harmonic_frequencies()
        if omega.shape[0] == 0:
            return kin
        V, Acc = self.motion.harmonic_kinematics(t)
        u = harmonic_phasors(omega, t)
        rest = kin.at[4:7].add(-harmonic_sum(Acc, u)).at[7:10].add(-harmonic_sum(V, u))
        lines = [Acc.reshape(-1), V.reshape(-1)]
        i = self._omega_index()
        if i is not None:
            # The case's rotation lines (a roll's rate), for a case-referenced
            # damper or a turn-rate cut-off.
            Q = self.motion.harmonic_case_rates(t)
            rest = rest.at[i : i + 3].add(-harmonic_sum(Q, u))
            lines.append(Q.reshape(-1))
        return jnp.concatenate([rest, *lines])

    def _omega_index(self) -> int | None:
        """Where the case's angular velocity sits in `kinematics`, if there."""
        names = extras(self.design, self.drift)
        if "omega" not in names:
            return None
        return 13 + (1 if "t" in names else 0)

    def with_harmonics(self, hkin, u) -> Float[Array, " 13"]:
        """The packed `kinematics` from `harmonic_kinematics` and the lines'
        oscillators `u`, shape `(k, 2)`: $\\dot v$ and $v$ of the rest plus
        the lines, linear in `u` (the bilinear coupling $e \\times \\dot v$
        of eq. (8) is then in `FastGyro`'s Jacobian)."""
        k = u.shape[0]
        if k == 0:
            return hkin
        i = self._omega_index()
        nk = hkin.shape[0] - (12 if i is None else 18) * k
        Acc = hkin[nk : nk + 6 * k].reshape(k, 2, 3)
        V = hkin[nk + 6 * k : nk + 12 * k].reshape(k, 2, 3)
        kin = hkin[:nk]
        kin = kin.at[4:7].add(harmonic_sum(Acc, u)).at[7:10].add(harmonic_sum(V, u))
        if i is None:
            return kin
        Q = hkin[nk + 12 * k :].reshape(k, 2, 3)
        return kin.at[i : i + 3].add(harmonic_sum(Q, u))

    def rate(self, y, kin):
        """The right-hand side from the state and the packed kinematics."""
        e, H = y[0], y[1]
        d = self.design
        earth = self.motion.earth
        F = forcing_from(d, earth, kin, e)
        names = extras(d, self.drift)
        extra = unpack_extras(names, "nonlinear", kin[13:])
        level = _level_state(d, y)
        M = torque_from(d, earth, kin, e, (H - d.H0 * e) / d.A, extra, level)
        out = (jnp.cross(H, e) / d.A, jnp.cross(e, F) + M)
        return out + _level_rate(d, earth, kin, e, extra, level)


def _level_state(design: GyroPendulum, y):
    """The levels' filtered reading, the state's third part (with a
    `level_lag`), else `None`."""
    return y[2] if design.level_lag is not None else None


def _level_rate(design: GyroPendulum, earth, kin, e, extra, level) -> tuple:
    """$(\\dot y,)$ of the levels' lag, $T_L\\dot y = \tau - y$ ($\tau$ the
    reading, `level_reading`, in the case's axes), or `()` without a lag."""
    if level is None:
        return ()
    reading = level_reading(earth, kin, e, extra["forward"])
    return ((reading - level) / design.level_lag,)


def is_stable(design: GyroPendulum, motion: AbstractMotion):
    r"""Whether the design is stable at rest (`modes(...).stable`, eq. 18):
    $H_0^2 + 4 A k \ge 0$ for a gyro, $k > 0$ for a body pendulum; with
    damping or erection, no mode grows."""
    return modes(design, motion.earth).stable


class NonlinearSolution(eqx.Module):
    """The solution of the nonlinear model, eq. (8) of Magnus (1966).

    **Fields** (`T` saved times):

    - `ts`: save times [s], shape `(T,)`.
    - `e`: the 3-D axis, inertial axes, shape `(T, 3)`.
    - `edot`: its inertial rate [1/s], `(T, 3)`.
    - `H`: angular momentum about A [kg m^2/s], `(T, 3)`.
    - `n`: local (geocentric) vertical $R/|R|$, `(T, 3)`.
    - `east`, `north`: local horizontal unit vectors, `(T, 3)` (undefined at
        the poles).
    - `d`: the 3-D deviation $e - n$, `(T, 3)`.
    - `deviation`: $d_E + i d_N$, the horizontal deviation in geographic axes
        [rad], `(T,)` complex (the complex plane of eq. 17).
    - `norm_drift`: $|e| - 1$, `(T,)`.
    - `H_axial`: $H \\cdot e$ [kg m^2/s], `(T,)`; exactly `H0` for the true flow.
    - `H0`: the design's conserved axial angular momentum [kg m^2/s].
    - `result`: a `NonlinearResults` item; `successful` or the cause of failure.
    - `stats`: diffrax's statistics (`num_steps`, `num_accepted_steps`, ...).
    - `level`: the levels' filtered reading (forward, left) [rad], `(T, 2)`,
        with a `level_lag`; else `None`.
    """

    ts: Float[Array, " T"]
    e: Float[Array, "T 3"]
    edot: Float[Array, "T 3"]
    H: Float[Array, "T 3"]
    n: Float[Array, "T 3"]
    east: Float[Array, "T 3"]
    north: Float[Array, "T 3"]
    d: Float[Array, "T 3"]
    deviation: Complex[Array, " T"]
    norm_drift: Float[Array, " T"]
    H_axial: Float[Array, " T"]
    H0: Scalar
    result: NonlinearResults
    stats: dict
    level: Float[Array, "T 2"] | None = None

    @property
    def deviation_angle(self) -> Float[Array, " T"]:
        """The angle between the indicated and the true vertical [rad]."""
        c = jnp.sum(self.e * self.n, axis=-1) / jnp.linalg.norm(self.e, axis=-1)
        s = jnp.linalg.norm(jnp.cross(self.e, self.n), axis=-1)
        return jnp.arctan2(s, c)


def _raise_or_mark(result, throw, token):
    if not throw:
        return token
    if not result.is_traced():
        if result != NonlinearResults.successful:
            raise RuntimeError(NonlinearResults[result])
        return token
    return result.error_if(token, result != NonlinearResults.successful)


def _refused_start(design, motion, t0, chord, max_dev) -> str:
    """The message of a refused default start, with its numbers."""
    _, east, north = local_axes(motion, t0)
    v0 = motion.velocity(t0)
    v = jax.lax.complex(v0 @ east, v0 @ north)
    d0 = float(jnp.abs(velocity_term(design, motion.earth, v)))
    if math.isfinite(float(chord)):
        where = (
            f"is {2 * math.asin(min(float(chord) / 2, 1.0)):.3g} rad off the "
            f"vertical (|e0 - n| = {float(chord):.3g} > `max_deviation` = "
            f"{float(max_dev):.3g})"
        )
    else:
        where = "is no state on the sphere (its deviation is >= 1 rad)"
    return (
        "`simulate_nonlinear`: the default start, the quasi-steady state "
        "(`nonlinear_quasi_steady_state`), " + where + ": the velocity term "
        f"|i H0 v/(R k)| of (24) is {d0:.3g} rad here, outside the model's "
        "validity, and the solver would spin there until `max_steps`. Start "
        "elsewhere with `e0=`/`edot0=` (`vertical_initial_state(design, motion, "
        "t0)` starts on the vertical), or stiffen the design (a larger z_M, or a "
        "velocity correction)."
    )


def simulate_nonlinear(
    design: GyroPendulum,
    motion: AbstractMotion,
    t0: ScalarLike,
    t1: ScalarLike,
    *,
    solver: dfx.AbstractSolver | None = None,
    stepsize_controller: dfx.AbstractStepSizeController | None = None,
    dt0: RealScalarLike | None = None,
    saveat: dfx.SaveAt | None = None,
    adjoint: dfx.AbstractAdjoint = dfx.RecursiveCheckpointAdjoint(),
    max_steps: int | None = 2**20,
    throw: bool = True,
    progress_meter: dfx.AbstractProgressMeter = dfx.NoProgressMeter(),
    e0: Vector3 | None = None,
    edot0: Vector3 | None = None,
    max_deviation: ScalarLike = 1.0,
    measurement_error: VelocityMeasurementError | None = None,
    allow_unstable: bool = False,
    drift: GyroDrift | None = None,
) -> NonlinearSolution:
    """Simulate the nonlinear gyro-pendulum, Magnus (1966), eq. (8), for any
    motion of the suspension point.

    **Arguments:**

    - `design`: the `GyroPendulum`.
    - `motion`: an `AbstractMotion` (inertial, Earth-centred axes).
    - `t0`, `t1`: start and end time [s].
    - `solver`: a diffrax solver. Default `FastGyro()`, which integrates the
        $(e, H)$ form (`GyroField`) with a step that does not depend on the
        nutation rate, nor on the frequency of the motion's harmonic lines
        (`AbstractMotion.harmonic_frequencies`, e.g. a `Vibration` in a
        `Composite`), which it propagates exactly. Any other solver (e.g. `diffrax.Dopri8()`) integrates the
        $(e, \\dot e)$ form (`SphereField`).
    - `stepsize_controller`: default `PIDController(rtol=1e-9, atol=1e-12)`.
        Whatever it is, every step ends on the motion's `breakpoints()` (the
        kinks of its manoeuvre ramps): an adaptive controller is wrapped in
        `diffrax.ClipStepSizeController(step_ts=...)`, `ConstantStepSize` is
        replaced by `ConstantStepsWithBreakpoints` (the same grid, the kinks
        inserted); `StepTo` and an already clipped controller are left alone.
    - `dt0`: initial step [s]; `None` lets diffrax choose (needs an adaptive
        controller).
    - `saveat`: default 501 equally spaced times. Only `ts` and `t1` saves are
        supported.
    - `adjoint`, `max_steps`, `progress_meter`: as `diffrax.diffeqsolve`.
    - `throw`: raise on failure (default). With `False` the failure is
        reported in `result` (for batches under `vmap`).
    - `e0`, `edot0`: initial axis and its rate [1/s] (inertial axes). Default:
        the quasi-steady state (`nonlinear_quasi_steady_state`), the same start
        as the linear simulators' default: no free nutation or precession, the
        axis deviated by the velocity term of (24). Where only one of them is
        given, the other is that of the vertical (`vertical_initial_state`).
        `e0` is normalised; the radial part of `edot0` is removed. A
        quasi-steady start more than `max_deviation` off the vertical (a
        stiffness too small for the velocity term, e.g. an uncorrected
        design with z_M = A/(m R)) is refused before the solve; traced or
        with `throw=False`, the run starts on the vertical instead and is
        marked `start_outside_validity`.
    - `max_deviation`: bound on $|e - n|$ [rad-like chord] beyond which the
        run stops with `deviation_bound_exceeded`. Default 1.
    - `measurement_error`: the error of the velocity the corrector measures
        (`VelocityMeasurementError`; used with the design's `velocity_correction`), or
        `None` (an exact measured velocity).
    - `allow_unstable`: integrate an unstable design anyway (to watch a mode
        grow, e.g. the nutation under erection without damping); the result is
        then not marked `unstable_design`. Default `False`.
    - `drift`: a disturbing torque on the gyro (`GyroDrift`), or `None`.

    The design's damping, erection and velocity correction (physics.md 1b)
    act in both forms of (8) (`GyroField`, `SphereField`), and so does how
    it is built (physics.md 1c: the damping reference, the erection's axis
    limit, cut-offs, start-up and level lag; the lag's state starts on the
    levels' reading at `t0`).

    **Returns:**

    A `NonlinearSolution`.

    **Raises:**

    `Float64RequiredError` in float32 mode; `ValueError`, before the solve,
    if `throw` and a concrete design is unstable or its default start lies
    past `max_deviation` (naming the deviation and the alternatives);
    `RuntimeError` naming the cause if
    `throw` and the design is unstable, the start is refused (traced), the deviation bound is exceeded, the
    solver fails (e.g. `max_steps`) or the solution is not finite.
    """
    check_arguments(design=design, motion=motion, t0=t0, t1=t1)
    ensure_x64()
    t0 = jnp.asarray(t0, dtype=float)
    t1 = jnp.asarray(t1, dtype=float)
    if solver is None:
        solver = FastGyro()
    if stepsize_controller is None:
        stepsize_controller = dfx.PIDController(rtol=1e-9, atol=1e-12)
    if saveat is None:
        saveat = dfx.SaveAt(ts=jnp.linspace(t0, t1, 501))
    if not isinstance(saveat.subs, dfx.SubSaveAt) or saveat.subs.steps or saveat.dense:
        raise ValueError("`saveat` must save `y` at `ts` and/or `t1` only.")
    gyro_form = isinstance(solver, FastGyro)
    stable = is_stable(design, motion) | allow_unstable
    if throw and is_concrete(stable) and not bool(stable):
        # Refuse before integrating: an unstable design diverges, slowly.
        raise ValueError(
            NonlinearResults[NonlinearResults.unstable_design]
            + " Here: "
            + modes(design, motion.earth).verdict()
        )

    max_dev = jnp.asarray(max_deviation, dtype=float)
    start_ok = jnp.asarray(True)
    if e0 is None and edot0 is None:
        e0_, edot0_ = nonlinear_quasi_steady_state(design, motion, t0)
        # A quasi-steady start past the deviation bound (or off the sphere:
        # NaN) is outside the model's validity, and the solver would spin
        # there until `max_steps` (130 s, measured). Refused now when the
        # numbers are concrete (and `throw`); otherwise the run starts on the
        # vertical instead and is marked `start_outside_validity` (raised by
        # `throw` under jit: no host callback is added where there was none).
        n0, ndot0 = vertical_initial_state(design, motion, t0)
        chord = jnp.linalg.norm(e0_ - n0)
        start_ok = jnp.isfinite(chord) & (chord <= max_dev)
        if throw and is_concrete(start_ok) and not bool(start_ok):
            raise ValueError(_refused_start(design, motion, t0, chord, max_dev))
        e0_ = jnp.where(start_ok, e0_, n0)
        edot0_ = jnp.where(start_ok, edot0_, ndot0)
    else:
        n0, ndot0 = vertical_initial_state(design, motion, t0)
        e0_ = n0 if e0 is None else jnp.asarray(e0, dtype=float)
        e0_ = e0_ / jnp.linalg.norm(e0_)
        edot0_ = ndot0 if edot0 is None else jnp.asarray(edot0, dtype=float)
        edot0_ = edot0_ - jnp.dot(edot0_, e0_) * e0_
    A, H0 = design.A, design.H0
    if gyro_form:
        field = GyroField(design, motion, measurement_error, drift)
        y0 = (e0_, H0 * e0_ + A * jnp.cross(e0_, edot0_))
    else:
        field = SphereField(design, motion, measurement_error, drift)
        y0 = (e0_, edot0_)
    if design.level_lag is not None:
        # The levels start settled on what they read at t0.
        kin0 = kinematics(motion, t0, measurement_error)
        f0 = extra_kinematics(motion, t0, ("forward",), None)
        y0 = y0 + (level_reading(motion.earth, kin0, e0_, f0),)

    def too_far(t, y, args, **kwargs):
        del args, kwargs
        _, _, n = _frame(motion, t)
        return jnp.linalg.norm(y[0] - n) > max_dev

    sol = dfx.diffeqsolve(
        dfx.ODETerm(field),
        solver,
        t0,
        t1,
        dt0,
        y0,
        saveat=saveat,
        # Every step ends on the motion's kinks (manoeuvre ramps): no stage
        # straddles one, for constant and adaptive steps alike.
        stepsize_controller=with_breakpoints(stepsize_controller, motion),
        adjoint=adjoint,
        max_steps=max_steps,
        throw=False,
        progress_meter=progress_meter,
        event=dfx.Event(too_far),
    )

    # The `saveat` check above guarantees both (y at `ts` and/or `t1`).
    assert sol.ts is not None and sol.ys is not None
    ts = sol.ts
    e = sol.ys[0]
    if gyro_form:
        H = sol.ys[1]
        edot = jnp.cross(H, e) / A
    else:
        edot = sol.ys[1]
        H = H0 * e + A * jnp.cross(e, edot)
    n, east, north = jax.vmap(lambda t: local_axes(motion, t))(ts)
    d = e - n
    deviation = jax.lax.complex(jnp.sum(d * east, -1), jnp.sum(d * north, -1))

    result = NonlinearResults.promote(sol.result)
    result = NonlinearResults.where(
        result == NonlinearResults.event_occurred,
        NonlinearResults.deviation_bound_exceeded,
        result,
    )
    finite = jnp.all(jnp.isfinite(e)) & jnp.all(jnp.isfinite(H))
    result = NonlinearResults.where(
        (result == NonlinearResults.successful) & ~finite,
        NonlinearResults.nonfinite_solution,
        result,
    )
    result = NonlinearResults.where(
        start_ok, result, NonlinearResults.start_outside_validity
    )
    result = NonlinearResults.where(stable, result, NonlinearResults.unstable_design)
    e = _raise_or_mark(result, throw, e)

    return NonlinearSolution(
        ts=ts,
        e=e,
        edot=edot,
        H=H,
        n=n,
        east=east,
        north=north,
        d=d,
        deviation=deviation,
        norm_drift=jnp.linalg.norm(e, axis=-1) - 1,
        H_axial=jnp.sum(H * e, -1),
        H0=H0,
        result=result,
        stats=sol.stats,
        level=sol.ys[2] if design.level_lag is not None else None,
    )


__all__ = [
    "GyroField",
    "NonlinearResults",
    "NonlinearSolution",
    "SphereField",
    "extra_kinematics",
    "forcing",
    "forcing_from",
    "kinematics",
    "is_stable",
    "simulate_nonlinear",
]
