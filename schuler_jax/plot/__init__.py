"""Plots (matplotlib, Agg-safe): Bode diagrams, deviations, model comparisons,
nutation cones, tracks, spectra and voyage replays. Each returns the matplotlib
Axes.
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ._design import (
        plot_landscape as plot_landscape,
        plot_tuning_curves as plot_tuning_curves,
    )
    from ._linear import (
        plot_bode as plot_bode,
        plot_deviation as plot_deviation,
        plot_linear_solution as plot_linear_solution,
    )
    from ._motion import plot_spectrum as plot_spectrum, plot_track as plot_track
    from ._nonlinear import (
        plot_comparison as plot_comparison,
        plot_cone as plot_cone,
        plot_deviation_curves as plot_deviation_curves,
        plot_deviations as plot_deviations,
    )
    from ._replay import plot_replay as plot_replay
    from ._save import save_figure as save_figure
else:
    from .._lazy import attach

    __getattr__, __dir__, __all__ = attach(__name__, __file__)
