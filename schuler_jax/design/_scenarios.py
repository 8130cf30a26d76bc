"""The default time-domain problem of the main job (`optimise/tune_gyro.py
--model linear-time/nonlinear`): two short scenarios at 45 deg N and the
`TimeObjective` on them, with the solver settings they were validated at.
"""

import math

import equinox as eqx
import jax
import numpy as np

from ..carrier import (
    DisturbedRest,
    GreatCircleCourse,
    MixedSpectrum,
    SpeedChange,
    default_ship_spectrum,
    realise_lines,
)
from ..gyro import MODELS, FastGyro, VelocityMeasurementError
from ._time_objectives import TimeObjective, TimeScenario

# Constant step [s] of the exponential Rosenbrock solver FastGyro, which
# integrates the linear part (nutation, precession) exactly, so the step is set
# by the forcing (the fastest line kept, ROLL_W_MAX: h W = 0.6), not by the
# nutation (0.6-2.5 krad/s over the main job's H0 bounds). At its start design,
# log J moves by < 1e-8 from 0.05 s to 0.01 s for both models, and (17) this way
# agrees with adaptive Tsit5 at rtol 1e-10 to 1e-5 in J.
TIME_DT = 0.05
# The roll realisation's lines above ROLL_W_MAX [rad/s] (the JONSWAP tail,
# < 1e-4 of its power) are dropped, so that the step and the samples resolve
# every line.
ROLL_W_MAX = 12.0
# Samples per second of the window: >= 5 per period of the fastest line kept.
TIME_RATE = 10.0
# Latitude of both scenarios [deg].
LATITUDE = 45.0


def _check_span(span) -> float:
    try:
        span = float(span)
    except (TypeError, ValueError):
        raise ValueError(f"`span` must be a number of seconds, got {span!r}.") from None
    if not (span > 0 and math.isfinite(span)):
        raise ValueError(f"`span` must be > 0 s, got {span}.")
    return span


def default_time_scenarios(
    span: float = 20.0,
    *,
    seed: int = 0,
    spectrum: MixedSpectrum | None = None,
    measurement_error: VelocityMeasurementError | None = None,
) -> dict[str, TimeScenario]:
    """The two scenarios of the main job's time-domain objective, at 45 deg N
    over [0, `span`], each against its undisturbed carrier (simulated in one
    batch with it):

    - `manoeuvre`: a `GreatCircleCourse` (closed form) heading North at
        10 m/s that speeds up by 3 m/s over 0.3 span from 0.1 span (peak
        along-track acceleration 1.875 x 3/(0.3 span): 0.94 m/s^2 for 20 s),
        against the same course at constant speed (`steady()`);
    - `roll`: a seeded realisation of the roll band (16 lines per sense, those
        at most `ROLL_W_MAX` = 12 rad/s) at rest (`DisturbedRest`), against the
        point at rest (`undisturbed()`).

    **Arguments:**

    - `span`: simulated span of each scenario [s], > 0.
    - `seed`: seed of the roll realisation (`jax.random.PRNGKey(seed)`).
    - `spectrum`: a `MixedSpectrum` with a `roll` band (default
        `default_ship_spectrum()`).
    - `measurement_error`: the velocity measurement error of the design's
        corrector (`VelocityMeasurementError`), declared on both scenarios
        (`TimeScenario`: the motion's run only), or `None` (exact).

    **Returns:** dict name -> `TimeScenario`, sampled at 10 per second.
    """
    T = _check_span(span)
    spectrum = default_ship_spectrum() if spectrum is None else spectrum
    if "roll" not in spectrum.bands:
        raise ValueError(
            f"`spectrum` has no `roll` band; its bands are {list(spectrum.bands)}."
        )
    manoeuvre = GreatCircleCourse(
        lat=LATITUDE,
        heading=0.0,
        speed=10.0,
        speed_changes=(SpeedChange(0.1 * T, 3.0, 0.3 * T),),
    )
    roll = MixedSpectrum({"roll": spectrum.bands["roll"]})
    lines = realise_lines(roll, jax.random.PRNGKey(seed), n_lines=16)
    keep = np.abs(np.asarray(lines.W)) <= ROLL_W_MAX
    lines = eqx.tree_at(lambda m: (m.W, m.c), lines, (lines.W[keep], lines.c[keep]))
    rest = DisturbedRest(LATITUDE, lines)
    n = int(TIME_RATE * T) + 1
    return {
        "manoeuvre": TimeScenario(
            manoeuvre,
            (0.0, T),
            n=n,
            reference=manoeuvre.steady(),
            measurement_error=measurement_error,
        ),
        "roll": TimeScenario(
            rest,
            (0.0, T),
            n=n,
            reference=rest.undisturbed(),
            measurement_error=measurement_error,
        ),
    }


def default_time_objective(
    model: str = "nonlinear",
    *,
    span: float = 20.0,
    seed: int = 0,
    spectrum: MixedSpectrum | None = None,
    measurement_error: VelocityMeasurementError | None = None,
) -> TimeObjective:
    """The main job's time-domain objective: a `TimeObjective` on
    `default_time_scenarios(span, seed=seed, spectrum=spectrum)`, both models
    with FastGyro at the constant step `TIME_DT` = 0.05 s (for the linear model
    (17) as a plain exponential Rosenbrock method, `FastGyro(project=False)`),
    the gradient in forward mode (the default of `TimeObjective`).

    **Arguments:**

    - `model`: "nonlinear" (Magnus (1966) eq. (8)) or "linear" (eq. (17)).
    - `span`, `seed`, `spectrum`, `measurement_error`: as for
        `default_time_scenarios`.

    The design's damping, erection and velocity correction act in both
    models (`TimeObjective`); FastGyro's exact linear part includes them.

    **Returns:** a `TimeObjective`.
    """
    if model not in MODELS:
        raise ValueError(f"`model` must be one of {MODELS}, got {model!r}.")
    scenarios = default_time_scenarios(
        span, seed=seed, spectrum=spectrum, measurement_error=measurement_error
    )
    nonlinear = model == "nonlinear"
    return TimeObjective(
        scenarios,
        model=model,
        solver=FastGyro(project=nonlinear),
        dt=TIME_DT,
        max_steps=int(_check_span(span) / TIME_DT) + 16,
    )


__all__ = ["default_time_objective", "default_time_scenarios"]
