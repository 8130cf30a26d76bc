r"""Nonlinear (8) against linear (17): what the linear theory drops, term by term.

The linear model (17), $A\ddot d - iH_0\dot d + kd = (m z_M - A/R)\dot v +
i(H_0/R)v$, is the first-order part of (8) in $d$ AND in $|v|/\sqrt{gR}$. Keeping
first order in $d$ but the kinematics exact, the horizontal part of (8) in the
non-twisting (parallel-transported) frame is (derived here; physics.md, "What
(17) drops"):

$$A\ddot d - iH_0\dot d + k_0(t)\,d - \frac{A}{r^2}\,\Re(\bar v d)\,v
  = (m z_M - A/r)\dot v + \frac{2A\dot r}{r^2}v + i\frac{H_0}{r}v,$$

$$k_0(t) = A|\dot n|^2 + F\cdot n
  = m g(r) z_M - \frac{3g(r)}{r}(C - A) - (m z_M - A/r)\frac{|v|^2}{r}
    + m z_M \ddot r,$$

with $r = |R|$, $g(r) = \mu/r^2$, $v$, $\dot v$ the inertial horizontal velocity
and acceleration (complex, transported frame). The three pieces (17) drops:

- **speed** (stiffness change): $-(m z_M - A/R)|v|^2/R$ in $k_0$, relative size
  $|v|^2/(gR)$, and the centripetal term $(A/R^2)\Re(\bar v d)v$ (the turning of
  the vertical at $\dot n = v/R$); together an along-track stiffness
  $k - m z_M|v|^2/R$ and a cross-track one $k - (m z_M - A/R)|v|^2/R$;
- **heave**: $m z_M\ddot r$ in $k_0$ (vertical acceleration modulates the
  pendulum moment), $g(r)$ and $1/r$ at the actual radius, and
  $2A\dot r v/r^2$;
- **higher order**: everything of second and higher order in $d$ (relative
  size $|d|^2$), which is what remains between (8) and the model above.

**Damping, erection, velocity correction** (physics.md 1b) enter all four
linear models through the one field of (17) (`_torques.linear_torque`):
$-c\dot d + i\kappa\sigma(d - \dot v/g_a) - is(H_0/r)(v + \delta v)$, with the
same switches: $g_a = g(r) + \dot v\cdot n$ is the radial specific force
($\dot v\cdot n = \ddot r - |v|^2/r$: speed adds $-|v|^2/r$, heave $g(r)$ and
$\ddot r$) and $1/r$ the corrector's. To first order in $d$ with exact
kinematics that is the torques' part of (8) (module docstring of `_torques`)
except for terms of second order in the apparent vertical's tilt
$|\dot v_h|/g$, which with erection join `higher_order`.

A fourth, separate error is the **frame twist**: (17) written in geographic
East/North axes, which turn about the vertical at
$w_z = (\Omega + \dot\lambda)\sin\varphi$, misses terms of relative size
$w_z/\omega_S$ (4.2 % at 45 deg).

`compare_models` runs (8) and four linear models on one scenario (one vmapped
diffrax solve for the linear ones) and returns the split
`nonlinear - linear = speed + heave + higher_order` exactly (by construction),
plus `frame_twist`.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Complex, Float

from .._custom_types import Scalar, ScalarLike
from .._frames import as_complex, cis
from .._validate import is_concrete
from .._x64 import ensure_x64
from ..carrier import AbstractMotion
from ._arguments import check_arguments
from ._closed_forms import modes
from ._design import GyroPendulum
from ._drift import GyroDrift
from ._initial import nonlinear_initial_state
from ._linear import _default_dt0, _Field, _initial_state
from ._nonlinear import NonlinearSolution, simulate_nonlinear
from ._torques import VelocityMeasurementError

MODELS = ("linear", "nonlinear")
"""The two models by name: the linear model (17) (`simulate_linear`) and the
nonlinear model (8) (`simulate_nonlinear`); the objectives, metrics and the
replay that choose a model by a string take one of these."""

# Rows of effect switches (speed, heave, transported frame) for the four
# linear models: (17); (17) + speed; (17) + speed + heave; (17) in East/North.
# A numpy constant: a jnp array here would start JAX's backend at import, before
# a program can choose its compilation options (`configure_compilation`).
_SWITCHES = np.array(
    [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]
)


class ModelComparison(eqx.Module):
    """Nonlinear (8) against linear (17) on one scenario, with the difference
    split into the effects (17) drops (see the module docstring). All
    deviations are complex $d_E + i d_N$ in geographic axes [rad], at `ts`.

    **Fields:**

    - `ts`: save times [s].
    - `nonlinear`: the deviation of (8).
    - `linear`: the deviation of (17), solved in the transported frame.
    - `speed`: what the stiffness change $|v|^2/(gR)$ (and the centripetal
        turning of the vertical) adds to (17).
    - `heave`: what the heave modulation of k ($m z_M\\ddot r$, $g(r)$) adds.
    - `higher_order`: the rest, $O(|d|^2)$ relative: (8) minus the
        first-order model with exact kinematics (with erection, also terms of
        second order in the apparent vertical's tilt $|\\dot v_h|/g$).
    - `frame_twist`: (17) applied in East/North axes (no twist terms) minus
        (17) in the transported frame: the error of mixing the two frames.
    - `max_speed_ratio`: $\\max|v|/\\sqrt{gR}$ [-]; `max_deviation`: $\\max|d|$ of
        (8) [rad].
    - `nonlinear_solution`: the full `NonlinearSolution` (3-D axis, invariants).
    - `linear_result`: diffrax's result of the linear solves.

    `nonlinear - linear == speed + heave + higher_order` holds exactly.
    """

    ts: Float[Array, " T"]
    nonlinear: Complex[Array, " T"]
    linear: Complex[Array, " T"]
    speed: Complex[Array, " T"]
    heave: Complex[Array, " T"]
    higher_order: Complex[Array, " T"]
    frame_twist: Complex[Array, " T"]
    max_speed_ratio: Scalar
    max_deviation: Scalar
    nonlinear_solution: NonlinearSolution
    linear_result: diffrax.RESULTS

    @property
    def difference(self) -> Complex[Array, " T"]:
        """(8) minus (17) [rad]."""
        return self.nonlinear - self.linear

    def summary(self) -> dict[str, float]:
        """Largest magnitude over the save times of each term [rad], and of
        each relative to $\\max|d|$ of (17) [-] (keys ending in `_rel`)."""
        scale = jnp.max(jnp.abs(self.linear))
        out = {}
        for name in (
            "linear",
            "nonlinear",
            "difference",
            "speed",
            "heave",
            "higher_order",
            "frame_twist",
        ):
            peak = float(jnp.max(jnp.abs(getattr(self, name))))
            out[name] = peak
            if name not in ("linear", "nonlinear"):
                out[name + "_rel"] = peak / float(scale) if float(scale) > 0 else 0.0
        out["max_speed_ratio"] = float(self.max_speed_ratio)
        out["max_deviation"] = float(self.max_deviation)
        return out


def compare_models(
    design: GyroPendulum,
    motion: AbstractMotion,
    ts: Float[Array, " T"],
    *,
    d0: complex | None = None,
    d0_dot: complex | None = None,
    nonlinear_solver: diffrax.AbstractSolver | None = None,
    nonlinear_controller: diffrax.AbstractStepSizeController | None = None,
    nonlinear_dt0: ScalarLike | None = None,
    linear_solver: diffrax.AbstractSolver = diffrax.Tsit5(),
    linear_controller: diffrax.AbstractStepSizeController = diffrax.PIDController(
        rtol=1e-11, atol=1e-15
    ),
    max_steps: int = 2**20,
    throw: bool = True,
    measurement_error: VelocityMeasurementError | None = None,
    drift: GyroDrift | None = None,
) -> ModelComparison:
    """Run the nonlinear model (8) and the linear model (17) on one scenario,
    from the same initial state, and split their difference into the effects
    (17) drops (Magnus 1966; physics.md, "What (17) drops"): the stiffness
    change $|v|^2/(gR)$, heave, terms of order $|d|^2$, and separately the frame
    twist of East/North axes. See the module docstring for the equations.

    **Arguments:**

    - `design`: a stable `GyroPendulum`.
    - `motion`: the motion of the suspension point.
    - `ts`: save times [s], increasing; `ts[0]` is the start.
    - `d0`, `d0_dot`: initial deviation [rad] and rate [rad/s] in the
        transported frame; default the quasi-steady state of (17)
        ($d = iH_0v/(Rk)$, $\\dot d = 0$). (8) starts from the same state, exactly
        (`nonlinear_initial_state`).
    - `nonlinear_solver`, `nonlinear_controller`, `nonlinear_dt0`: passed to
        `simulate_nonlinear` (default `FastGyro` with its default controller).
    - `linear_solver`, `linear_controller`: for the four linear solves (one
        vmapped `diffeqsolve`); tight by default, since the terms compared are
        1e-3 of the deviation or less.
    - `max_steps`, `throw`: as diffrax; with `throw=True` a failed solve raises.
    - `measurement_error`: the corrector's velocity measurement error
        (`VelocityMeasurementError`), the same in both models, or `None`.
    - `drift`: a disturbing torque on the gyro (`GyroDrift`), the same in both
        models, or `None`.

    The design's damping, erection and velocity correction act in both models
    (module docstring), and so does how it is built (the damping reference,
    the erection's logic and level lag, each linear model starting its lag
    on its own reading), so the split stays exact.

    **Returns:** a `ModelComparison`.
    """
    check_arguments(design=design, motion=motion, ts=ts)
    ensure_x64()
    ts = jnp.asarray(ts, dtype=float)
    if ts.ndim != 1 or ts.shape[0] < 2:
        raise ValueError("`ts` must be a 1-D array of at least two save times.")
    if is_concrete(ts) and not np.all(np.diff(np.asarray(ts)) > 0):
        raise ValueError("`ts` must be strictly increasing.")
    md = modes(design, motion.earth)
    if is_concrete(md.stable) and not bool(md.stable):
        raise ValueError(
            "`design` is unstable (H0^2 + 4 A k < 0, or k <= 0 with H0 = 0, "
            "Magnus eq. 18, or a mode grows under damping and erection): neither "
            "model has a bounded solution. Here: " + md.verdict()
        )
    return _compare(
        design,
        motion,
        ts,
        d0,
        d0_dot,
        nonlinear_solver,
        nonlinear_controller,
        nonlinear_dt0,
        linear_solver,
        linear_controller,
        max_steps,
        throw,
        measurement_error,
        drift,
    )


@eqx.filter_jit
def _compare(
    design,
    motion,
    ts,
    d0,
    d0_dot,
    nonlinear_solver,
    nonlinear_controller,
    nonlinear_dt0,
    linear_solver,
    linear_controller,
    max_steps,
    throw,
    measurement_error,
    drift,
):
    earth = motion.earth
    t0, t1 = ts[0], ts[-1]
    psi0, _, psi_dot0, d0, d0_dot = _initial_state(design, motion, t0, d0, d0_dot)

    # --- the four linear models, one vmapped solve -------------------------
    dt0 = _default_dt0(modes(design, earth))

    def linear(switches):
        s_frame = switches[2]
        # East/North representation of the same initial state for the
        # East/North model: d_EN = cis(psi) d, d_EN' = cis(psi)(d' + i psi' d).
        rot = cis((1 - s_frame) * psi0)
        dd0 = d0_dot + as_complex((1 - s_frame) * psi_dot0) * 1j * d0
        y0 = jnp.stack(
            [
                (rot * d0).real,
                (rot * d0).imag,
                (rot * dd0).real,
                (rot * dd0).imag,
                psi0,
            ]
        )
        field = _Field(design, motion, switches, measurement_error, drift)
        if design.level_lag is not None:
            y0 = jnp.concatenate([y0, field.initial_level(t0, y0)])
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(field),
            linear_solver,
            t0,
            t1,
            dt0,
            y0,
            saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=linear_controller,
            max_steps=max_steps,
            throw=False,
        )
        assert sol.ys is not None  # SaveAt(ts=ts) saves y
        d = jax.lax.complex(sol.ys[:, 0], sol.ys[:, 1])
        return cis(s_frame * sol.ys[:, 4]) * d, sol.result

    d_lin, results = jax.vmap(linear)(jnp.asarray(_SWITCHES))
    lin_result = diffrax.RESULTS.where(
        jnp.all(results == diffrax.RESULTS.successful),
        diffrax.RESULTS.successful,
        diffrax.RESULTS.max_steps_reached,
    )
    if throw:
        d_lin = lin_result.error_if(d_lin, lin_result != diffrax.RESULTS.successful)
    base, with_speed, with_both, east_north = d_lin

    # --- the nonlinear model (8), from the same state ----------------------
    e0, edot0 = nonlinear_initial_state(motion, t0, d0, d0_dot, psi0)
    kwargs = {}
    if nonlinear_controller is not None:
        kwargs["stepsize_controller"] = nonlinear_controller
    nl = simulate_nonlinear(
        design,
        motion,
        t0,
        t1,
        solver=nonlinear_solver,
        dt0=nonlinear_dt0,
        saveat=diffrax.SaveAt(ts=ts),
        e0=e0,
        edot0=edot0,
        max_steps=max_steps,
        throw=throw,
        measurement_error=measurement_error,
        drift=drift,
        **kwargs,
    )
    speed = jax.vmap(lambda t: jnp.linalg.norm(motion.velocity(t)))(ts)
    return ModelComparison(
        ts=ts,
        nonlinear=nl.deviation,
        linear=base,
        speed=with_speed - base,
        heave=with_both - with_speed,
        higher_order=nl.deviation - with_both,
        frame_twist=east_north - base,
        max_speed_ratio=jnp.max(speed) / earth.orbital_speed,
        max_deviation=jnp.max(jnp.abs(nl.deviation)),
        nonlinear_solution=nl,
        linear_result=lin_result,
    )


__all__ = ["MODELS", "ModelComparison", "compare_models"]
