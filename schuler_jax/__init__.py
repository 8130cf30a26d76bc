"""schuler-jax: differentiable simulation of Schuler-tuned vertical indicators.

The public API is what this file re-exports. SI units throughout; float64 is
required (`jax.config.update("jax_enable_x64", True)`).
"""

import importlib.metadata

from ._closed_forms import (
    Modes as Modes,
    Tuning as Tuning,
    body_pendulum_period as body_pendulum_period,
    body_pendulum_stable as body_pendulum_stable,
    body_pendulum_tuning as body_pendulum_tuning,
    fast_gyro_modes as fast_gyro_modes,
    fast_gyro_tuning as fast_gyro_tuning,
    modes as modes,
    stiffness as stiffness,
    tuning as tuning,
    tuning_cubic as tuning_cubic,
    tuning_residual as tuning_residual,
)
from ._compare import (
    ModelComparison as ModelComparison,
    compare_models as compare_models,
    nonlinear_initial_state as nonlinear_initial_state,
)
from ._design import GyroPendulum as GyroPendulum
from ._earth import Earth as Earth
from ._freefall import (
    Aim as Aim,
    FreeFall as FreeFall,
    FreeFallSolution as FreeFallSolution,
    Landing as Landing,
    aim_throw as aim_throw,
    classical_deviation as classical_deviation,
    east_coriolis_leading as east_coriolis_leading,
    eta_as_printed as eta_as_printed,
    landing as landing,
    landing_sensitivity as landing_sensitivity,
    landing_time as landing_time,
    printed_trajectory as printed_trajectory,
    residual_eq3 as residual_eq3,
    solve_freefall as solve_freefall,
)
from ._gyro_solver import FastGyro as FastGyro
from ._linear import (
    ClosedFormSolution as ClosedFormSolution,
    LinearModelWarning as LinearModelWarning,
    LinearSolution as LinearSolution,
    TransferFunction as TransferFunction,
    acceleration_variance as acceleration_variance,
    band_acceleration_variances as band_acceleration_variances,
    linear_closed_form as linear_closed_form,
    quasi_steady_state as quasi_steady_state,
    simulate_linear as simulate_linear,
    transfer_function as transfer_function,
)
from ._motion import (
    AbstractMotion as AbstractMotion,
    AbstractPerturbation as AbstractPerturbation,
    AtRest as AtRest,
    Composite as Composite,
    Course as Course,
    GeographicDisturbance as GeographicDisturbance,
    GreatCircleCourse as GreatCircleCourse,
    Heave as Heave,
    HorizontalKinematics as HorizontalKinematics,
    Pitch as Pitch,
    RecordedTrack as RecordedTrack,
    RhumbLine as RhumbLine,
    Roll as Roll,
    SpeedChange as SpeedChange,
    Turn as Turn,
    Vibration as Vibration,
    great_circle as great_circle,
    ship_scenario as ship_scenario,
)
from ._nonlinear import (
    GyroField as GyroField,
    NonlinearResults as NonlinearResults,
    NonlinearSolution as NonlinearSolution,
    SphereField as SphereField,
    default_initial_state as default_initial_state,
    forcing as forcing,
    simulate_nonlinear as simulate_nonlinear,
)
from ._objectives import (
    DesignSpace as DesignSpace,
    FrequencyObjective as FrequencyObjective,
    band_mean_squares as band_mean_squares,
    horizon_kernel as horizon_kernel,
    modal_coefficients as modal_coefficients,
)
from ._optimise import (
    LogObjective as LogObjective,
    OptimisationResult as OptimisationResult,
    atomic_write_json as atomic_write_json,
    optimise as optimise,
)
from ._plot_linear import plot_bode as plot_bode, plot_deviation as plot_deviation
from ._plot_nonlinear import (
    plot_comparison as plot_comparison,
    plot_cone as plot_cone,
    plot_deviations as plot_deviations,
)
from ._spectrum import (
    AbstractBand as AbstractBand,
    AbstractSpectrum as AbstractSpectrum,
    LogNormalBand as LogNormalBand,
    MixedSpectrum as MixedSpectrum,
    MultiSine as MultiSine,
    TabulatedBand as TabulatedBand,
    WaveBand as WaveBand,
    band_integral as band_integral,
    default_ship_spectrum as default_ship_spectrum,
    frequency_grid as frequency_grid,
    realise as realise,
    realise_lines as realise_lines,
)
from ._study import (
    Metric as Metric,
    acceleration_deviation as acceleration_deviation,
    linear_time_domain as linear_time_domain,
    nonlinear_time_domain as nonlinear_time_domain,
    run_study as run_study,
    velocity_error as velocity_error,
    write_netcdf as write_netcdf,
)
from ._time_objectives import (
    DisturbedRest as DisturbedRest,
    TimeObjective as TimeObjective,
    TimeScenario as TimeScenario,
    nonlinear_quasi_steady_state as nonlinear_quasi_steady_state,
    soft_peak as soft_peak,
)
from ._x64 import Float64RequiredError as Float64RequiredError, ensure_x64 as ensure_x64

__version__ = importlib.metadata.version("schuler-jax")
