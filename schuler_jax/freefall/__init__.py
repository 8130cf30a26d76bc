"""Free fall and throw in the rotating frame, after Bucerius (1950): the exact
solution (18)-(20) with centrifugal terms, the Coriolis-only series (19a), the
landing and aiming problems. Its "deviation" is a fall's displacement from the
parabola [m], not a gyro's deviation from the vertical [rad].
"""

from ._freefall import (
    G_BAR as G_BAR,
    OMEGA_EARTH as OMEGA_EARTH,
    SIDEREAL_DAY as SIDEREAL_DAY,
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
