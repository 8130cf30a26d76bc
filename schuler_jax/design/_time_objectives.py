"""Time-domain design objectives: mean square and (soft) peak of the
acceleration-induced deviation over a window, through diffrax, for the linear
model, Magnus (1966) eq. (17), or the nonlinear model, eq. (8).

**Linear model.** From the quasi-steady start (`quasi_steady_state`: the
velocity term only, no free oscillation set by the initial state) the solution
of (17) splits as in (24) into the velocity term $iH_0v/(Rk)$ and the
acceleration-induced deviation $a(t)$ = `LinearSolution.acceleration_term`,
which includes the free nutation and precession that the forcing itself
excites (undamped, they never die out). This is the same $a$ as
in `FrequencyObjective`; with the exponential window below the time-domain mean
square of a realisation is, in expectation, `horizon_mean_squares` with the same
horizon.

**Nonlinear model.** Eq. (8) has no split into velocity and acceleration
responses: both come from one trajectory $R(t)$. The acceleration-induced
deviation is DEFINED here as

$$a_{NL}(t) = d_{NL}(t) - \\frac{iH_0}{Rk}\\,v_{EN}(t),$$

the nonlinear deviation $d_E + i d_N$ (`NonlinearSolution.deviation`) minus
the linear velocity term of (24) in the same East/North axes ($v_{EN}$: the
inertial velocity's East + i North components; rotating (24)'s transported
frame to East/North multiplies both terms by the same $e^{i\\psi}$, so no
$\\psi$ quadrature is needed). The run starts from the quasi-steady state of
(8), `nonlinear_quasi_steady_state`: the image of the linear quasi-steady
start under the one bridge from (17) to (8), `nonlinear_initial_state`,
$e_0 = \\sqrt{1 - |d_0|^2}\\,n_0 + d_0$ with $d_0$ the velocity term of
$v_{EN}(t_0)$ (`velocity_term`) as a horizontal vector, and the axis at rest
in the non-twisting frame, $\\dot e_0 = \\sqrt{1 - |d_0|^2}\\,\\dot n_0 -
(d_0\\cdot\\dot n_0)\\,n_0$ (its radial part from $e\\cdot\\dot e = 0$). Then
$a_{NL} - a$ is exactly $d_{NL} - d_{(17)}$, the nonlinear correction of the
WHOLE solution, of relative order $|d|^2 + |v|^2/(gR)$ (physics.md, "What
(17) drops"): the objective reduces to the linear one for small deviations
and speeds, and otherwise adds what (17) drops. Note the size at mid
latitudes: the Earth-rate velocity term of a Schuler-tuned gyro is
$\\approx |v|/\\sqrt{gR}$ = 0.04 rad at 45 deg, and its own nonlinear
correction (~1e-4 rad, mostly steady) is then part of $a_{NL}$; an objective
on $a_{NL}$ asks for the least error that is left once the linear velocity
term is compensated.

**Torques of real instruments** (physics.md 1b: `damping` $c$, `erection`
$\\kappa$ with its `erection_limit`, `velocity_correction` $s$) act in both
models as in `simulate_linear`/`simulate_nonlinear`. The velocity term, and
with it the quasi-steady start, is `velocity_term`'s corrected, erected
$i(1 - s)H_0v/(R(k - i\\kappa))$: with $s = 1$ there is no Earth-rate offset.
The erection's feed-back of the acceleration, $-i\\kappa\\dot v/g$ on the right
of (17) (saturating in both models), is forcing and so part of $a$; the
transients the start excites decay at `modes(design)`'s rates. (The start
leaves out the steady tilt towards the apparent vertical at rest, 1.7 mrad at
45 deg; a `reference` removes its transient exactly in (17), to second order
in (8).) A scenario's `measurement_error` $\\delta v$ (`VelocityMeasurementError`)
enters the motion's run only, the corrector then measuring $s(v + \\delta v)$,
and the reference's corrector measures exactly: $a$ includes the response to
$-is(H_0/R)\\delta v$ (no one can compensate an error nobody knows).

**How the instrument is built** (physics.md 1c) acts through the design in
both models: a case-referenced damper (`damping_reference="case"`) sees the
carrier's roll and pitch, the erection's axis limit, cut-offs, start-up gain
and level lag act as in `simulate_linear`/`simulate_nonlinear`. The velocity
term and the quasi-steady start are those of the running gain `erection`. A
scenario's `drift` (`GyroDrift`, e.g. a seeded `GyroDrift.gauss_markov`
realisation) enters the motion's run only, like `measurement_error`, so $a$
includes the drift's response.

**Window.** Each scenario samples $a$ at `n` equally spaced times on
[`t_start`, `t_end`] and averages with trapezoidal weights (spectrally accurate
for the periodic content, as long as the samples resolve the fastest period
present: the design's nutation and the motion's highest line). With
`memory=T` the weights are $e^{-(t - t_0)/T}$ instead (the time-domain twin of
`FrequencyObjective`'s horizon; take `t_end - t0` >> T).

**Soft peak.** The peak is the Hoelder (power) mean
$P_p = (\\overline{|a|^p})^{1/p}$ over the window (uniform weights), $p$ even
(default 16): smooth in the design wherever $a \\ne 0$ (unlike max|a|, whose
gradient jumps between samples), $P_2$ = rms, $P_p \\le \\max|a|$ and
$P_p \\to \\max|a|$ as $p \\to \\infty$. For a sinusoid of amplitude A,
$P_{16}$ = 0.90 A; for a single short spike, less (it is an $L^p$ norm).
"""

import math
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, Float

from .._custom_types import Scalar, ScalarLike
from .._x64 import ensure_x64
from ..carrier import (
    AbstractMotion,
)
from ..gyro import MODELS, GyroDrift, GyroPendulum, VelocityMeasurementError
from ._base import AbstractObjective

GRADIENTS = ("forward", "reverse")


def soft_peak(x2: Float[Array, " n"], weights: Float[Array, " n"], p: int) -> Scalar:
    """Hoelder mean $(\\sum_i w_i |a_i|^p)^{1/p}$ from the squares $x_2 = |a|^2$
    and weights summing to 1 (module docstring, "Soft peak"), $p$ even. Scaled
    by the (gradient-stopped) largest sample so that $|a|^p$ neither underflows
    nor overflows; the result is homogeneous of degree 1 in that scale, so the
    gradient is exact."""
    s = jax.lax.stop_gradient(jnp.max(x2))
    s = jnp.where(s > 0, s, 1.0)
    q = p // 2
    return jnp.sqrt(s) * jnp.sum(weights * (x2 / s) ** q) ** (1.0 / p)


def _trapezoid_weights(n: int) -> Array:
    w = jnp.ones((n,)).at[0].set(0.5).at[-1].set(0.5)
    return w / jnp.sum(w)


class TimeScenario(eqx.Module):
    """One time-domain scenario: a motion of the suspension point and the window
    over which the acceleration-induced deviation is measured.

    **Arguments:**

    - `motion`: an `AbstractMotion` (e.g. a `Course` with `SpeedChange` and
        `Turn` manoeuvres, or `Composite(AtRest(...), (GeographicDisturbance(
        realise_lines(spectrum, key)),))` for a seeded realisation).
    - `window`: (`t_start`, `t_end`) [s], the measuring window; `t_end` is where
        the simulation stops.
    - `t0`: start of the simulation [s] (quasi-steady state there), `t0 <=
        t_start`. The interval [t0, t_start] lets a manoeuvre's onset or a
        realisation's start-up pass before measuring.
    - `n`: samples in the window (static), enough to resolve the fastest period
        (nutation, highest line of the motion): at least ~8 per period.
    - `memory`: `None` (uniform weights) or T [s]: weights $e^{-(t - t_0)/T}$.
    - `reference`: optional undisturbed carrier (e.g. `DisturbedRest.undisturbed()`
        or `AtRest(lat)` for a `DisturbedRest`, `GreatCircleCourse.steady()`, or
        the `Course` without its manoeuvres). Then the
        scenario measures $a(\\text{motion}) - a(\\text{reference})$, each from
        its own quasi-steady start: the deviation the disturbance causes. For
        (17) this removes the at-rest residual (the nutation and plumb-line
        deflection that Earth rotation's centripetal acceleration excites from
        the quasi-steady start); for (8) it also removes the nonlinear
        correction of the steady Earth-rate velocity term (module docstring),
        leaving $a_{NL} - a$ of relative order $|d|^2 + |v|^2/(gR)$ OF THE
        DISTURBANCE'S OWN RESPONSE. Costs a second simulation; a reference
        with the motion's own type and array shapes (`undisturbed()`,
        `steady()`) is simulated in ONE batch with it (`jax.vmap`), which
        compiles once.
    - `measurement_error`: optional `VelocityMeasurementError` of the velocity
        that the design's corrector measures (module docstring): applied to
        the motion's run only (the reference's corrector measures exactly),
        so it is part of the deviation the objective sees. A scenario with a
        nonzero measurement error carries a disturbance even on a motion
        that carries none (e.g. `AtRest` with itself as reference: the
        deviation the measurement error alone causes). It acts only through
        `velocity_correction` $s > 0$.
    - `drift`: optional `GyroDrift`, a disturbing torque on the gyro (e.g. a
        seeded `GyroDrift.gauss_markov` realisation): as `measurement_error`,
        applied to the motion's run only, so the deviation the objective sees
        includes the drift's response; a scenario with a nonzero drift
        carries a disturbance on any motion.

    Bad windows (`t_start < t0`, `t_end <= t_start`, non-finite) raise
    `ValueError` here, before any simulation.
    """

    motion: AbstractMotion
    t0: Array
    t_start: Array
    t_end: Array
    memory: Array | None
    reference: AbstractMotion | None
    measurement_error: VelocityMeasurementError | None
    drift: GyroDrift | None
    n: int = eqx.field(static=True)

    def __init__(
        self,
        motion: AbstractMotion,
        window: tuple[ScalarLike, ScalarLike],
        t0: ScalarLike = 0.0,
        n: int = 201,
        memory: ScalarLike | None = None,
        reference: AbstractMotion | None = None,
        measurement_error: VelocityMeasurementError | None = None,
        drift: GyroDrift | None = None,
    ):
        ensure_x64()
        if measurement_error is not None and not isinstance(
            measurement_error, VelocityMeasurementError
        ):
            raise ValueError(
                "`measurement_error` must be a VelocityMeasurementError or None, "
                f"got {measurement_error!r}."
            )
        if drift is not None and not isinstance(drift, GyroDrift):
            raise ValueError(f"`drift` must be a GyroDrift or None, got {drift!r}.")
        for what, m in (("motion", motion), ("reference", reference)):
            if not isinstance(m, AbstractMotion) and not (
                what == "reference" and m is None
            ):
                raise ValueError(f"`{what}` must be an AbstractMotion, got {m!r}.")
        try:
            t_start, t_end = (float(x) for x in window)  # pyright: ignore[reportArgumentType]  # a non-number raises below
            t0 = float(t0)  # pyright: ignore[reportArgumentType]
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"`window` must be (t_start, t_end) in s and `t0` a number, "
                f"got window={window!r}, t0={t0!r}."
            ) from err
        if not all(math.isfinite(x) for x in (t0, t_start, t_end)):
            raise ValueError(f"`window` and `t0` must be finite, got {window}, {t0}.")
        if t_start < t0:
            raise ValueError(
                f"`window` starts at {t_start} s, before the simulation starts "
                f"(`t0` = {t0} s): the window must lie inside [t0, t_end]."
            )
        if not t_end > t_start:
            raise ValueError(
                f"`window` = ({t_start}, {t_end}) s is empty: need t_end > t_start."
            )
        if int(n) < 3:
            raise ValueError(f"`n` must be >= 3 samples, got {n}.")
        if memory is not None:
            memory = float(memory)  # pyright: ignore[reportArgumentType]
            if not (memory > 0 and math.isfinite(memory)):
                raise ValueError(f"`memory` must be > 0 s and finite, got {memory}.")
            memory = jnp.asarray(memory)
        self.motion = motion
        self.t0 = jnp.asarray(t0)
        self.t_start = jnp.asarray(t_start)
        self.t_end = jnp.asarray(t_end)
        self.memory = memory
        self.reference = reference
        self.measurement_error = measurement_error
        self.drift = drift
        self.n = int(n)

    def undisturbed_reason(self) -> str | None:
        """Why the scenario carries no disturbance (None if it carries one):
        its motion's reason, unless it declares a nonzero measurement error
        or drift."""
        for source in (self.measurement_error, self.drift):
            if source is not None and not source.is_zero():
                return None
        return self.motion.undisturbed_reason()

    @property
    def ts(self) -> Float[Array, " n"]:
        """The sample times [s]."""
        return jnp.linspace(self.t_start, self.t_end, self.n)

    def mean_weights(self) -> Float[Array, " n"]:
        """Weights of the mean square (sum 1)."""
        w = _trapezoid_weights(self.n)
        if self.memory is not None:
            # Relative to the window start: the normalisation removes the rest.
            w = w * jnp.exp(-(self.ts - self.t_start) / self.memory)
            w = w / jnp.sum(w)
        return w


class TimeObjective(AbstractObjective):
    """Weighted mean squares and soft peaks of the acceleration-induced deviation
    over time-domain scenarios,
    $J = \\sum_s [w_s\\,\\overline{|a|^2}_s + u_s P_{p,s}^2]$ [rad^2]
    (module docstring: definitions for the linear model (17) and the nonlinear
    model (8), window, soft peak $P_p$).

    **Arguments:**

    - `scenarios`: dict name -> `TimeScenario`.
    - `weights`: dict name -> weight >= 0 of the mean square [-] (default 1 for
        every scenario); a scenario missing from the dict has weight 0.
    - `peak_weights`: dict name -> weight >= 0 of the squared soft peak [-]
        (default none).
    - `model`: "linear" (`simulate_linear`, Tsit5) or "nonlinear"
        (`simulate_nonlinear`, `FastGyro`) (static).
    - `p`: even exponent of the soft peak (static, default 16).
    - `rtol`, `atol`: tolerances of the PID step-size controller.
    - `solver`: a diffrax solver to use instead of the model's default.
    - `max_steps`: diffrax's step limit (static).
    - `dt`: a constant step [s] instead of the PID controller (static). The
        objective is then a smooth function of the design and its AD gradient
        the exact derivative of the discrete map (what the gradient tests
        check against finite differences); with the adaptive controller the
        gradient ignores the step-size choices, an error below the tolerance.
    - `gradient`: how `jax.grad` of the objective is computed (static).
        "forward" (default): in forward mode inside a custom VJP, one tangent
        per differentiated design parameter (`jax.jacfwd` through
        `diffrax.ForwardMode`): `jax.grad`/`value_and_grad` of `J(design)`
        work as usual, compile 2-3x faster than reverse mode through diffrax's
        checkpointed adjoint and, for the 2-5 parameters of a design, cost
        about as much to run. Only the design can be differentiated
        (differentiating with respect to anything else, e.g. a scenario's
        parameters, raises) and forward-mode transforms (`jax.jvp`) of `J`
        are not available. "reverse": reverse mode through
        `diffrax.RecursiveCheckpointAdjoint`, with respect to anything.

    Calling it on a design returns $J$; `evaluate(design)` $J$ and its terms
    from the same simulations; `rms(design)` $\\sqrt{J}$ [rad]
    (`AbstractObjective`); `terms(design)` the unweighted mean square and soft
    peak of each scenario;
    `bands(design)` the unweighted mean squares (as `FrequencyObjective.bands`;
    `terms` and `bands` are differentiable in reverse mode, whatever
    `gradient`). `J` is differentiable (see `gradient`), and jit- and
    vmap-able over designs; a solver failure raises (under jit, at run time).

    Bad input (negative or all-zero weights, unknown scenario names, a scenario
    that carries no disturbance, a bad `model` or `p`) raises `ValueError` here,
    before any simulation.
    """

    scenarios: dict
    weights: dict
    peak_weights: dict
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    solver: diffrax.AbstractSolver | None
    model: str = eqx.field(static=True)
    p: int = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    dt: float | None = eqx.field(static=True)
    gradient: str = eqx.field(static=True)

    def __init__(
        self,
        scenarios: dict,
        weights: dict | None = None,
        peak_weights: dict | None = None,
        model: str = "linear",
        p: int = 16,
        rtol: float = 1e-9,
        atol: float = 1e-13,
        solver: diffrax.AbstractSolver | None = None,
        max_steps: int = 200_000,
        dt: float | None = None,
        gradient: str = "forward",
    ):
        ensure_x64()
        if not isinstance(scenarios, dict) or not scenarios:
            raise ValueError(
                "`scenarios` must be a non-empty dict name -> TimeScenario."
            )
        for k, s in scenarios.items():
            if not isinstance(s, TimeScenario):
                raise ValueError(
                    f"`scenarios[{k!r}]` must be a TimeScenario, got {s!r}."
                )
        if model not in MODELS:
            raise ValueError(f"`model` must be one of {MODELS}, got {model!r}.")
        if gradient not in GRADIENTS:
            raise ValueError(
                f"`gradient` must be one of {GRADIENTS}, got {gradient!r}."
            )
        if int(p) != p or p < 2 or p % 2:
            raise ValueError(f"`p` must be an even integer >= 2, got {p!r}.")
        names = list(scenarios)
        if weights is None:
            weights = {k: 1.0 for k in names}
        peak_weights = {} if peak_weights is None else peak_weights
        self.weights = _check_weights("weights", weights, names)
        self.peak_weights = _check_weights("peak_weights", peak_weights, names)
        used = [k for k in names if self.weights[k] > 0 or self.peak_weights[k] > 0]
        if not used:
            raise ValueError(
                "`weights`, `peak_weights`: every scenario has weight 0; "
                "nothing to optimise."
            )
        for k in used:
            why = scenarios[k].undisturbed_reason()
            if why is not None:
                raise ValueError(
                    f"`scenarios[{k!r}]` carries no disturbance ({why}): its "
                    "acceleration-induced deviation is only the at-rest residual."
                )
        if not (rtol > 0 and atol > 0):
            raise ValueError(f"`rtol`, `atol` must be > 0, got {rtol}, {atol}.")
        self.scenarios = scenarios
        self.model = model
        self.p = int(p)
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.solver = solver
        self.max_steps = int(max_steps)
        if dt is not None and not (float(dt) > 0 and math.isfinite(float(dt))):
            raise ValueError(f"`dt` must be > 0 s, got {dt}.")
        self.dt = None if dt is None else float(dt)
        self.gradient = gradient

    # -- one scenario -------------------------------------------------------

    def deviation(
        self, design: GyroPendulum, name: str, *, forward_mode: bool = False
    ) -> Array:
        """The acceleration-induced deviation $a$ at the window's samples of
        scenario `name` [rad] (complex; transported frame for "linear",
        East + i North for "nonlinear": $|a|$ is the same either way).
        `forward_mode`: simulate with `diffrax.ForwardMode` (differentiable by
        `jax.jvp` only) instead of the checkpointed reverse-mode adjoint."""
        s = self.scenarios[name]
        model = (
            _linear_acceleration_term
            if self.model == "linear"
            else _nonlinear_acceleration_term
        )
        adjoint = (
            diffrax.ForwardMode()
            if forward_mode
            else diffrax.RecursiveCheckpointAdjoint()
        )

        def term(motion, sources):
            return model(design, motion, s, self, adjoint, *sources)

        sources = (s.measurement_error, s.drift)
        if s.reference is None:
            return term(s.motion, sources)
        pair = _stack_pair(s.motion, s.reference)
        if pair is None:
            # The reference's corrector measures the velocity exactly, and
            # its gyro does not drift.
            return term(s.motion, sources) - term(s.reference, (None, None))
        # Same pytree structure: ONE batched simulation of both (half the
        # compile time of two, and one set of steps under a constant dt); the
        # reference's measurement error and drift are the zero ones of the
        # same structure.
        dynamic, static = pair
        paired = jax.tree.map(
            lambda a, b: jnp.stack([a, b]),
            sources,
            tuple(None if x is None else x.zero() for x in sources),
        )
        a2 = jax.vmap(lambda dyn, src: term(eqx.combine(dyn, static), src))(
            dynamic, paired
        )
        return a2[0] - a2[1]

    def terms(
        self, design: GyroPendulum, *, forward_mode: bool = False
    ) -> dict[str, tuple[Scalar, Scalar]]:
        """dict name -> (mean square [rad^2], soft peak [rad]), unweighted; one
        simulation per scenario with a nonzero weight (others are skipped);
        `forward_mode` as in `deviation`."""
        out = {}
        for k, s in self.scenarios.items():
            if not (self.weights[k] > 0 or self.peak_weights[k] > 0):
                continue
            a = self.deviation(design, k, forward_mode=forward_mode)
            # |a|^2 as re^2 + im^2: smooth at a = 0, where |a| is not.
            x2 = jnp.real(a) ** 2 + jnp.imag(a) ** 2
            ms = jnp.sum(s.mean_weights() * x2)
            peak = soft_peak(x2, _trapezoid_weights(s.n), self.p)
            out[k] = (ms, peak)
        return out

    def bands(self, design: GyroPendulum) -> dict[str, Scalar]:
        """Unweighted mean square per scenario [rad^2]."""
        return {k: v[0] for k, v in self.terms(design).items()}

    def evaluate(self, design: GyroPendulum) -> tuple[Scalar, dict[str, Scalar]]:
        """`(J, terms)` from the same simulations: $J$ [rad^2], and dict name ->
        unweighted mean square of each scenario with a nonzero weight, and
        `<name>_peak` -> squared soft peak of each with a nonzero peak weight
        [rad^2]. $J$ is differentiable as `gradient` says; the terms are
        auxiliary output (with `gradient="forward"`, differentiating them
        raises: use `terms(design)`)."""
        if self.gradient == "forward":
            return _forward_mode_evaluate(design, self)
        return self._evaluate(design, forward_mode=False)

    def _evaluate(self, design: GyroPendulum, *, forward_mode: bool):
        J, out = jnp.zeros(()), {}
        for k, (ms, peak) in self.terms(design, forward_mode=forward_mode).items():
            J = J + self.weights[k] * ms + self.peak_weights[k] * peak**2
            out[k] = ms
            if self.peak_weights[k] > 0:
                out[f"{k}_peak"] = peak**2
        return J, out


@eqx.filter_custom_vjp
def _forward_mode_evaluate(design, obj):
    """`TimeObjective.evaluate` whose reverse-mode derivative (of $J$) is
    computed in forward mode (`gradient="forward"`)."""
    return obj._evaluate(design, forward_mode=True)


@_forward_mode_evaluate.def_fwd
def _forward_mode_evaluate_fwd(perturbed, design, obj):
    # J, the terms, and dJ/d(perturbed leaves of the design), raveled, by
    # jax.jacfwd: one tangent per perturbed scalar, all in one batch.
    diff, rest = eqx.partition(design, perturbed)
    flat, unravel = ravel_pytree(diff)

    def value(x):
        out = obj._evaluate(eqx.combine(unravel(x), rest), forward_mode=True)
        return out[0], out

    grad, out = jax.jacfwd(value, has_aux=True)(flat)
    return out, grad


@_forward_mode_evaluate.def_bwd
def _forward_mode_evaluate_bwd(grad, g_out, perturbed, design, obj):
    g_J, g_terms = g_out
    if any(g is not None for g in jax.tree.leaves(g_terms, is_leaf=_is_none)):
        raise ValueError(
            "`TimeObjective(gradient='forward')`: only J is differentiable "
            "through `evaluate`; differentiate `terms` (reverse mode) instead."
        )
    diff, _ = eqx.partition(design, perturbed)
    if g_J is None:
        return jax.tree.map(lambda _: None, diff)
    _, unravel = ravel_pytree(diff)
    return unravel(g_J * grad)


def _is_none(x):
    return x is None


def _stack_pair(motion, reference):
    """`(dynamic, static)` with the arrays of `motion` and `reference` stacked
    along a new leading axis, if both have the same type, static parts and
    array shapes (e.g. a `DisturbedRest` and its `undisturbed()` carrier);
    else None."""
    dm, sm = eqx.partition(motion, eqx.is_array)
    dr, sr = eqx.partition(reference, eqx.is_array)
    if jax.tree.structure(dm) != jax.tree.structure(dr):
        return None
    if not eqx.tree_equal(sm, sr):
        return None
    lm, lr = jax.tree.leaves(dm), jax.tree.leaves(dr)
    if any(
        a.shape != b.shape or a.dtype != b.dtype for a, b in zip(lm, lr, strict=True)
    ):
        return None
    return jax.tree.map(lambda a, b: jnp.stack([a, b]), dm, dr), sm


def _check_weights(what, weights, names):
    unknown = set(weights) - set(names)
    if unknown:
        raise ValueError(
            f"`{what}` names scenarios {sorted(unknown)} that are not in "
            f"`scenarios`; they are {names}."
        )
    out = {}
    for k in names:
        try:
            w = float(weights.get(k, 0.0))
        except (TypeError, ValueError) as err:
            raise ValueError(f"`{what}[{k!r}]` must be a number.") from err
        if not (math.isfinite(w) and w >= 0):
            raise ValueError(f"`{what}[{k!r}]` must be finite and >= 0, got {w}.")
        out[k] = w
    return out


# --- the two models ---------------------------------------------------------


def _controller(obj) -> dict[str, Any]:
    """Step-size controller and dt0 keywords for diffrax."""
    if obj.dt is not None:
        return {"stepsize_controller": diffrax.ConstantStepSize(), "dt0": obj.dt}
    return {"stepsize_controller": diffrax.PIDController(rtol=obj.rtol, atol=obj.atol)}


def _linear_acceleration_term(
    design, motion, s: TimeScenario, obj, adjoint, measurement_error, drift
) -> Array:
    """`LinearSolution.acceleration_term` of (17) at the window's samples, from
    the quasi-steady state at `s.t0` (with the measurement error's response)."""
    from ..gyro import simulate_linear

    kw = {} if obj.solver is None else {"solver": obj.solver}
    sol = simulate_linear(
        design,
        motion,
        s.t0,
        s.t_end,
        saveat=diffrax.SaveAt(ts=s.ts),
        max_steps=obj.max_steps,
        adjoint=adjoint,
        measurement_error=measurement_error,
        drift=drift,
        **_controller(obj),
        **kw,
    )
    return sol.acceleration_term


def _nonlinear_acceleration_term(
    design, motion, s: TimeScenario, obj, adjoint, measurement_error, drift
) -> Array:
    """$a_{NL} = d_{NL} - iH_0v_{EN}/(Rk)$ (module docstring; with the torques
    the velocity term is `velocity_term`'s $i(1 - s)H_0v_{EN}/(R(k - i\\kappa))$)
    at the window's samples, East + i North [rad]."""
    from ..gyro import nonlinear_quasi_steady_state, simulate_nonlinear, velocity_term

    # The default start of simulate_nonlinear is this quasi-steady state; given
    # explicitly so that the objective's definition does not hang on a default.
    e0, edot0 = nonlinear_quasi_steady_state(design, motion, s.t0)
    ts = s.ts
    sol = simulate_nonlinear(
        design,
        motion,
        s.t0,
        s.t_end,
        saveat=diffrax.SaveAt(ts=ts),
        solver=obj.solver,
        **_controller(obj),
        max_steps=obj.max_steps,
        adjoint=adjoint,
        e0=e0,
        edot0=edot0,
        measurement_error=measurement_error,
        drift=drift,
    )
    v = jax.vmap(motion.velocity)(ts)
    v_en = jax.lax.complex(
        jnp.sum(v * sol.east, axis=-1), jnp.sum(v * sol.north, axis=-1)
    )
    return sol.deviation - velocity_term(design, motion.earth, v_en)


__all__ = [
    "TimeObjective",
    "TimeScenario",
    "soft_peak",
]
