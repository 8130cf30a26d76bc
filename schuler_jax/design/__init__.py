"""Design: frequency- and time-domain objectives, design spaces, the optax
optimisation loop, vectorised parameter studies and replays along recorded
voyages.
"""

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
from ._replay import (
    replay as replay,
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
    TimeObjective as TimeObjective,
    TimeScenario as TimeScenario,
    soft_peak as soft_peak,
)
