"""Design: frequency- and time-domain objectives behind one interface, design
spaces, the optax optimisation loop, vectorised parameter studies and the
constraints of parameter fields.
"""

from .._constraints import Constraint as Constraint, constraints_of as constraints_of
from ._base import AbstractObjective as AbstractObjective
from ._landscape import objective_landscape as objective_landscape
from ._metrics import (
    Metric as Metric,
    acceleration_deviation as acceleration_deviation,
    frequency_domain as frequency_domain,
    linear_time_domain as linear_time_domain,
    nonlinear_time_domain as nonlinear_time_domain,
    objective_metric as objective_metric,
    velocity_error as velocity_error,
)
from ._objectives import (
    DesignSpace as DesignSpace,
    FrequencyObjective as FrequencyObjective,
)
from ._optimise import (
    CheckpointError as CheckpointError,
    LogObjective as LogObjective,
    OptimisationInterrupted as OptimisationInterrupted,
    OptimisationResult as OptimisationResult,
    optimise as optimise,
)
from ._robust import (
    NormalTolerance as NormalTolerance,
    OperatingRange as OperatingRange,
    RobustObjective as RobustObjective,
    Uncertainty as Uncertainty,
    UniformTolerance as UniformTolerance,
    harrell_davis_weights as harrell_davis_weights,
)
from ._scenarios import (
    default_time_objective as default_time_objective,
    default_time_scenarios as default_time_scenarios,
)
from ._settling import (
    SettlingObjective as SettlingObjective,
    settling_mean_square as settling_mean_square,
)
from ._study import run_study as run_study
from ._summary import design_summary as design_summary, summary_table as summary_table
from ._time_objectives import (
    TimeObjective as TimeObjective,
    TimeScenario as TimeScenario,
    soft_peak as soft_peak,
)
from ._tolerances import (
    budget_table as budget_table,
    default_uncertainty as default_uncertainty,
    robust_summary as robust_summary,
    robust_table as robust_table,
    sensitivity as sensitivity,
    tolerance_budget as tolerance_budget,
)
