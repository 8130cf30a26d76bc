"""Replaying a design along a recorded voyage, with the deviation's uncertainty.

A `SmoothedTrack` (or an accelerometer replay over one, `SpecificForceReplay`)
drives the linear model (17) (`simulate_linear`) and the nonlinear model (8)
(`simulate_nonlinear`), both with the `FastGyro` solver, whose step is set by
the carrier and not by the nutation. The reconstructed kinematics are C^2 with
a jump of the jerk at every fix, so the adaptive steps are clipped to land on
the fixes (the motion's `breakpoints()`, as
`diffrax.ClipStepSizeController(step_ts=...)`): each step then sees
one polynomial piece, and the step-size controller never fights a kink. The
embedded error estimate of `FastGyro` is pessimistic for (17): on the shipped
voyage an absolute tolerance of 1e-12 takes 5.6 steps per fix, yet one step
per fix (the defaults here) agrees with them, and with constant steps of a
quarter of a fix interval, to 1e-13 rad.

**References.** Other motions (e.g. the known truth of a synthetic voyage,
or `AtRest` at the first fix) are replayed through their exact states at
the fixes (`SmoothedTrack.plane_states`) in the same batch as the ensemble:
with the same interpolant between the fixes, and no second compilation. For
the shipped voyage the truth replayed this way agrees with a direct
simulation along its `Course` to 3e-14 rad.

**How the uncertainty reaches the deviation.** The smoother's error given the
true track is its smoothing bias $b$ plus its response $S\\varepsilon$ to the
measurement noise (`SmoothedTrack.state_bias`, `SmoothedTrack.noise_samples`),
and the reported acceleration sigma is $\\sqrt{\\mathrm{Var}(S\\varepsilon) +
b^2}$. The deviation $D[x]$ of (17) is affine in the track's velocity and
acceleration, so the same two parts are propagated through the model itself:

- noise: an ensemble of $n$ tracks $\\hat x + S\\varepsilon_j$ with fresh noise
  draws, simulated in one vmapped computation; $\\sigma^2_{noise}(t) =
  \\frac1n\\sum_j (D[\\hat x + S\\varepsilon_j] - D[\\hat x])^2$ per axis (zero
  mean is known, so n degrees of freedom; the draws carry the full time
  correlation of the smoother's error, including the start, where the
  quasi-steady initial state takes the velocity error into the precession);
- bias: $D[\\hat x] - D[\\hat x - b]$, deterministic;
- reported: $\\sigma_D = \\sqrt{\\sigma^2_{noise} + (D[\\hat x] - D[\\hat x -
  b])^2}$ per axis (East, North), the deviation's analogue of
  `SmoothedTrack.acceleration_sigma`.

This is Monte Carlo through the exact linear response rather than covariance
propagation (which would need the smoother's full cross-time covariance, K^2
blocks): its relative error in $\\sigma_D$ is about $1/\\sqrt{2n}$ (13 % for
n = 32). The same sigma applies to the nonlinear model to first order: (8)
differs from (17) by terms of relative size $|v|^2/(gR)$ and $|d|^2$.
"""

from collections.abc import Callable, Mapping

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._x64 import ensure_x64
from ..carrier import AbstractMotion, RecordedTrack
from ..gyro import (
    MODELS,
    FastGyro,
    GyroPendulum,
    modes,
    simulate_linear,
    simulate_nonlinear,
)
from ._imu import SpecificForceReplay
from ._plausibility import earth_relative_kinematics
from ._smoothing import SmoothedTrack

_UNCERTAINTY = (
    "sigma = sqrt(noise^2 + bias^2) per axis: noise = rms over the ensemble of "
    "(D[track + noise draw] - D[track]), draws from SmoothedTrack.noise_samples; "
    "bias = D[track] - D[track - state_bias]; D the linear model (17)"
)


def _member(track, motion, delta):
    """The motion replayed along the track moved by `delta` (None: as is)."""
    moved = track if delta is None else track.perturbed(delta)
    if motion is None:
        return moved
    return eqx.tree_at(lambda m: m.track, motion, moved)


@eqx.filter_jit
def _linear(design, track, motion, deltas, ts, controller, dt0, max_steps):
    def one(delta):
        sol = simulate_linear(
            design,
            _member(track, motion, delta),
            ts[0],
            ts[-1],
            saveat=diffrax.SaveAt(ts=ts),
            solver=FastGyro(project=False),
            stepsize_controller=controller,
            dt0=dt0,
            max_steps=max_steps,
        )
        return sol.deviation, sol.stats["num_steps"]

    if deltas is None:
        dev, steps = one(None)
        return dev[None], steps[None]
    return jax.vmap(one)(deltas)


@eqx.filter_jit
def _nonlinear(design, motion, ts, controller, dt0, max_steps):
    sol = simulate_nonlinear(
        design,
        motion,
        ts[0],
        ts[-1],
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=controller,
        dt0=dt0,
        max_steps=max_steps,
    )
    return sol.deviation, sol.stats["num_steps"]


_kinematics = eqx.filter_jit(jax.vmap(earth_relative_kinematics, in_axes=(None, 0)))


def _check_ts(ts, track):
    if ts is None:
        if not isinstance(track, RecordedTrack | SmoothedTrack):
            raise ValueError("`ts` is needed for a track that is not recorded.")
        ts = track.times
    ts = np.asarray(ts, dtype=np.float64)
    if ts.ndim != 1 or ts.shape[0] < 2:
        raise ValueError(f"`ts` must be 1-d with >= 2 times [s], got {ts.shape}.")
    if not (np.all(np.isfinite(ts)) and np.all(np.diff(ts) > 0)):
        raise ValueError("`ts` must be finite and strictly increasing [s].")
    return ts


def _tolerance(name, value, upper):
    if isinstance(value, bool) or not isinstance(value, float | int):
        raise ValueError(f"`{name}` must be a number in (0, {upper:g}], got {value!r}.")
    if not 0 < value <= upper:
        raise ValueError(f"`{name}` must be in (0, {upper:g}], got {value!r}.")
    # An array, so that another tolerance does not compile the solver again.
    return jnp.asarray(float(value))


def replay(
    design: GyroPendulum,
    track: AbstractMotion,
    ts=None,
    *,
    motion: SpecificForceReplay | None = None,
    models: tuple[str, ...] = MODELS,
    ensemble: int = 32,
    seed: int = 0,
    references: Mapping[str, AbstractMotion] | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-9,
    progress: Callable[[str], None] | None = None,
):
    """Simulate a design along a recorded voyage with the linear model (17)
    and the nonlinear model (8), and the deviation's uncertainty that the
    reconstruction of the track implies (see the module docstring).

    Both models start quasi-steady (no free nutation or precession) at
    `ts[0]` and run to `ts[-1]` with `FastGyro`, adaptive steps clipped to
    land on the fixes.

    **Arguments:**

    - `design`: a stable `GyroPendulum`.
    - `track`: a `SmoothedTrack` (e.g. `SmoothedTrack.from_log`); any other
        motion (a `RecordedTrack`, a `Course`) with `ensemble=0` and no
        `references`.
    - `ts`: save times [s], strictly increasing (default: the track's fixes).
    - `motion`: the motion to simulate if not the track: a
        `SpecificForceReplay` whose `track` is `track` (an accelerometer log
        gives the acceleration, the track the velocity; the ensemble and the
        references replace the track inside it).
    - `models`: which of "linear", "nonlinear" to run.
    - `ensemble`: noise draws for the uncertainty (0: none; needs "linear").
    - `seed`: seed of the draws.
    - `references`: name -> motion, each replayed through its exact states at
        the track's fixes (`SmoothedTrack.plane_states`) with the linear
        model, in the same computation as the ensemble: e.g. the known truth
        of a synthetic voyage, or `AtRest` at the first fix.
    - `rtol`, `atol`: tolerances of the step-size controller [-, rad and
        rad/s]. The embedded error estimate of `FastGyro` is pessimistic for
        (17): at the defaults the steps land on the fixes of a 1 Hz log, and
        halving them changes the deviation by ~1e-13 rad.
    - `progress`: None, or a callable taking one line of text, called before
        each stage (e.g. `print`).

    **Returns:** an `xarray.Dataset` on the coordinate `time` [s] with
    `deviation_{model}_{east,north}` [rad] ($d_E$, $d_N$, geographic axes)
    for each model and each reference name; `velocity_{east,north}` [m/s] and
    `acceleration_{east,north}` [m/s^2] (Earth-relative, as
    `earth_relative_kinematics`); with an ensemble,
    `deviation_sigma_{east,north}` [rad] (the reported 1-sigma of the
    deviation), its parts `deviation_noise_sigma_*` and `deviation_bias_*`
    [rad], and, when the track gives the acceleration,
    `acceleration_sigma_{east,north}` [m/s^2] (the track's, interpolated to
    `ts`). Attributes: the design, the models, solver steps, ensemble size,
    seed and method.
    """
    import xarray as xr

    ensure_x64()
    if not isinstance(design, GyroPendulum):
        raise ValueError(f"`design` must be a GyroPendulum, got {design!r}.")
    if not isinstance(track, AbstractMotion):
        raise ValueError(f"`track` must be an AbstractMotion, got {track!r}.")
    if motion is not None and not (
        isinstance(motion, SpecificForceReplay) and motion.track is track
    ):
        raise ValueError("`motion` must be a SpecificForceReplay over `track`.")
    models = tuple(models)
    if not models or any(m not in MODELS for m in models):
        raise ValueError(f"`models` must be a subset of {MODELS}, got {models!r}.")
    if isinstance(ensemble, bool) or not isinstance(ensemble, int) or ensemble < 0:
        raise ValueError(f"`ensemble` must be an integer >= 0, got {ensemble!r}.")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"`seed` must be an integer >= 0, got {seed!r}.")
    references = dict(references or {})
    for name, ref in references.items():
        if not (isinstance(name, str) and name.isidentifier()) or name in MODELS:
            raise ValueError(
                f"`references`: a name must be an identifier other than {MODELS}, "
                f"got {name!r}."
            )
        if not isinstance(ref, AbstractMotion):
            raise ValueError(f"`references[{name!r}]` must be an AbstractMotion.")
    if (ensemble or references) and "linear" not in models:
        raise ValueError("`ensemble` and `references` need the linear model.")
    if (ensemble or references) and not isinstance(track, SmoothedTrack):
        raise ValueError(
            "`ensemble` > 0 and `references` need a SmoothedTrack (its error model "
            f"and plane); got {type(track).__name__}: pass ensemble=0."
        )
    tolerances = _tolerance("rtol", rtol, 1e-3), _tolerance("atol", atol, 1e-3)
    earth = track.earth
    if not bool(modes(design, earth).stable):
        raise ValueError(
            "`design` is not stable (H0^2 + 4 A k < 0, or k <= 0 for H0 = 0): "
            "check z_M and H0."
        )
    ts = _check_ts(ts, track)
    say = progress if progress is not None else lambda line: None
    simulated = track if motion is None else motion
    controller = diffrax.PIDController(rtol=tolerances[0], atol=tolerances[1])
    # The kinks of the replayed kinematics (a recorded track's fixes, an
    # accelerometer log's samples, a course's ramps), sorted, once each.
    knots = np.unique(np.asarray(simulated.breakpoints()))
    inside = knots[(knots > ts[0]) & (knots < ts[-1])]
    if inside.size:
        controller = diffrax.ClipStepSizeController(
            controller, step_ts=jnp.asarray(inside)
        )
        max_steps = 16 * inside.shape[0] + 16384
        dt0 = jnp.asarray(inside[0] - ts[0])  # the first step: to the first fix
    else:
        max_steps = 2**20
        dt0 = jnp.asarray(min(0.1, ts[-1] - ts[0]))
    jts = jnp.asarray(ts)
    attrs = dict(
        title="gyro vertical replayed along a recorded voyage",
        track=type(track).__name__,
        motion=type(simulated).__name__,
        design_m_kg=float(design.m),
        design_A_kgm2=float(design.A),
        design_C_kgm2=float(design.C),
        design_z_M_m=float(design.z_M),
        design_H0_kgm2_s=float(design.H0),
        models=",".join(models),
        references=",".join(references),
        rtol=float(rtol),
        atol_rad=float(atol),
        ensemble=int(ensemble),
        seed=int(seed),
    )
    data = {}

    def put(name, values, units, long_name):
        data[name] = (
            "time",
            np.asarray(values),
            {"units": units, "long_name": long_name},
        )

    def put_axes(name, values, units, long_name):
        for part, axis in ((np.real, "east"), (np.imag, "north")):
            put(f"{name}_{axis}", part(values), units, f"{long_name}, {axis}")

    kin = np.asarray(_kinematics(simulated, jts))
    put_axes(
        "velocity", kin[:, 0, 0] + 1j * kin[:, 0, 1], "m/s", "Earth-relative velocity"
    )
    put_axes(
        "acceleration",
        kin[:, 1, 0] + 1j * kin[:, 1, 1],
        "m/s^2",
        "Earth-relative acceleration",
    )

    if "linear" in models:
        deltas = None
        if ensemble or references:
            assert isinstance(track, SmoothedTrack)  # checked above
            # The batch: the track, each reference, then (with an ensemble)
            # the bias-corrected track and the noise draws.
            rows = [np.zeros(np.shape(track.states))]
            rows += [
                np.asarray(track.plane_states(ref) - track.states)
                for ref in references.values()
            ]
            if ensemble:
                say(f"smoother noise: {ensemble} draws")
                rows.append(-np.asarray(track.state_bias))
                rows.extend(track.noise_samples(ensemble, seed=seed))
            deltas = jnp.asarray(np.stack(rows))
        n = 1 if deltas is None else deltas.shape[0]
        say(f"linear model (17): {n} track{'s' if n > 1 else ''}")
        dev, steps = _linear(
            design, track, motion, deltas, jts, controller, dt0, max_steps
        )
        dev = np.asarray(dev)
        attrs["steps_linear"] = int(np.max(np.asarray(steps)))
        put_axes("deviation_linear", dev[0], "rad", "deviation, linear model (17)")
        for i, name in enumerate(references, start=1):
            put_axes(
                f"deviation_{name}",
                dev[i],
                "rad",
                f"deviation along the reference {name!r}, linear model (17)",
            )
        if ensemble:
            j = 1 + len(references)
            noise = dev[j + 1 :] - dev[0]
            bias = dev[0] - dev[j]
            noise_sd = np.sqrt(np.mean(noise.real**2, axis=0)) + 1j * np.sqrt(
                np.mean(noise.imag**2, axis=0)
            )
            sigma = np.hypot(noise_sd.real, bias.real) + 1j * np.hypot(
                noise_sd.imag, bias.imag
            )
            put_axes(
                "deviation_noise_sigma",
                noise_sd,
                "rad",
                "deviation 1-sigma from the measurement noise",
            )
            put_axes("deviation_bias", bias, "rad", "deviation from the smoothing bias")
            put_axes(
                "deviation_sigma", sigma, "rad", "reported 1-sigma of the deviation"
            )
            attrs["uncertainty"] = _UNCERTAINTY
            if motion is None:
                assert isinstance(track, SmoothedTrack)  # an ensemble needs one
                sd = np.asarray(track.acceleration_sigma)
                times = np.asarray(track.times)
                put_axes(
                    "acceleration_sigma",
                    np.interp(ts, times, sd[:, 0])
                    + 1j * np.interp(ts, times, sd[:, 1]),
                    "m/s^2",
                    "1-sigma of the smoothed acceleration",
                )

    if "nonlinear" in models:
        say("nonlinear model (8)")
        dev, steps = _nonlinear(design, simulated, jts, controller, dt0, max_steps)
        attrs["steps_nonlinear"] = int(steps)
        put_axes(
            "deviation_nonlinear",
            np.asarray(dev),
            "rad",
            "deviation, nonlinear model (8)",
        )

    coords = {
        "time": ("time", ts, {"units": "s", "long_name": "time from the first fix"})
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


__all__ = ["replay"]
