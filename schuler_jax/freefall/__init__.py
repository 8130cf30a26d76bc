"""Free fall and throw in the rotating frame, after Bucerius (1950): the exact
solution (18)-(20) with centrifugal terms, the Coriolis-only series (19a), the
diffrax solution of (3), the landing and aiming problems. Its "deviation" is a
fall's displacement from the parabola [m], not a gyro's deviation from the
vertical [rad].

The model's gravity is uniform: `FreeFall` accepts apex heights up to R/200 and
launch speeds up to sqrt(g R)/10 (31.9 km and 790 m/s on the Earth), where the
terms this drops stay below 1 % (see `FreeFall`).

`eta_as_printed`, `printed_trajectory` and `residual_eq3` check the paper as
printed (for tests and the notebook; not exported from `schuler_jax`).
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ._landing import (
        Aim as Aim,
        Landing as Landing,
        aim_throw as aim_throw,
        classical_deviation as classical_deviation,
        east_coriolis_leading as east_coriolis_leading,
        landing as landing,
        landing_sensitivity as landing_sensitivity,
        landing_time as landing_time,
    )
    from ._model import (
        G_BAR as G_BAR,
        MODELS as MODELS,
        OMEGA_EARTH as OMEGA_EARTH,
        R_EARTH as R_EARTH,
        SIDEREAL_DAY as SIDEREAL_DAY,
        FreeFall as FreeFall,
    )
    from ._ode import (
        FreeFallSolution as FreeFallSolution,
        solve_freefall as solve_freefall,
    )
    from ._paper import (
        eta_as_printed as eta_as_printed,
        printed_trajectory as printed_trajectory,
        residual_eq3 as residual_eq3,
    )
else:
    from .._lazy import attach

    __getattr__, __dir__, __all__ = attach(__name__, __file__)
