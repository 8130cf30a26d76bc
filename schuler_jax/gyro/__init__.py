"""The gyro-pendulum: its design parameters, the closed forms of Magnus
(1966) (modes (18)/(19), tuning (11), (25), (26)), the linear model (17) in
its three forms, the nonlinear model (8) with the fast-gyro solver, and the
comparison of the two; with the damping, erection and velocity correction of
real instruments in every one of them (physics.md, section 1b), and the
error sources of how an instrument is built: its drift (`GyroDrift`), a
case-referenced damper and the erection's logic (physics.md, section 1c).
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ._closed_forms import (
        Modes as Modes,
        Tuning as Tuning,
        body_pendulum_period as body_pendulum_period,
        body_pendulum_stable as body_pendulum_stable,
        body_pendulum_tuning as body_pendulum_tuning,
        complex_roots as complex_roots,
        fast_gyro_modes as fast_gyro_modes,
        fast_gyro_tuning as fast_gyro_tuning,
        modes as modes,
        stiffness as stiffness,
        tuning as tuning,
        tuning_cubic as tuning_cubic,
        tuning_residual as tuning_residual,
    )
    from ._compare import (
        MODELS as MODELS,
        ModelComparison as ModelComparison,
        compare_models as compare_models,
    )
    from ._design import (
        GyroPendulum as GyroPendulum,
    )
    from ._drift import GyroDrift as GyroDrift
    from ._fast_gyro import (
        AbstractSplitField as AbstractSplitField,
        FastGyro as FastGyro,
    )
    from ._frequency import (
        TransferFunction as TransferFunction,
        acceleration_variance as acceleration_variance,
        band_acceleration_variances as band_acceleration_variances,
        stationary_band_variances as stationary_band_variances,
        stationary_variance as stationary_variance,
        transfer_function as transfer_function,
    )
    from ._initial import (
        default_initial_state as default_initial_state,
        nonlinear_initial_state as nonlinear_initial_state,
        nonlinear_quasi_steady_state as nonlinear_quasi_steady_state,
        quasi_steady_state as quasi_steady_state,
        velocity_term as velocity_term,
        vertical_initial_state as vertical_initial_state,
    )
    from ._linear import (
        LinearModelWarning as LinearModelWarning,
        LinearSolution as LinearSolution,
        simulate_linear as simulate_linear,
    )
    from ._linear_closed_form import (
        ClosedFormSolution as ClosedFormSolution,
        linear_closed_form as linear_closed_form,
    )
    from ._nonlinear import (
        GyroField as GyroField,
        NonlinearResults as NonlinearResults,
        NonlinearSolution as NonlinearSolution,
        SphereField as SphereField,
        forcing as forcing,
        simulate_nonlinear as simulate_nonlinear,
    )
    from ._response import (
        DEFAULT_HORIZON as DEFAULT_HORIZON,
        VELOCITY_ERROR as VELOCITY_ERROR,
        acceleration_brackets as acceleration_brackets,
        band_mean_squares as band_mean_squares,
        horizon_kernel as horizon_kernel,
        horizon_mean_squares as horizon_mean_squares,
        modal_coefficients as modal_coefficients,
        velocity_error_mean_square as velocity_error_mean_square,
    )
    from ._stepping import (
        ConstantStepsWithBreakpoints as ConstantStepsWithBreakpoints,
        with_breakpoints as with_breakpoints,
    )
    from ._torques import (
        VelocityMeasurementError as VelocityMeasurementError,
    )
else:
    from .._lazy import attach

    __getattr__, __dir__, __all__ = attach(__name__, __file__)
