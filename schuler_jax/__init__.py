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
    modes as modes,
    stiffness as stiffness,
    tuning as tuning,
    tuning_cubic as tuning_cubic,
    tuning_residual as tuning_residual,
)
from ._design import GyroPendulum as GyroPendulum
from ._earth import Earth as Earth
from ._gyro_solver import FastGyro as FastGyro
from ._freefall import Aim as Aim
from ._freefall import FreeFall as FreeFall
from ._freefall import FreeFallSolution as FreeFallSolution
from ._freefall import Landing as Landing
from ._freefall import aim_throw as aim_throw
from ._freefall import classical_deviation as classical_deviation
from ._freefall import east_coriolis_leading as east_coriolis_leading
from ._freefall import eta_as_printed as eta_as_printed
from ._freefall import landing as landing
from ._freefall import landing_sensitivity as landing_sensitivity
from ._freefall import landing_time as landing_time
from ._freefall import printed_trajectory as printed_trajectory
from ._freefall import residual_eq3 as residual_eq3
from ._freefall import solve_freefall as solve_freefall
from ._motion import AbstractMotion as AbstractMotion, AtRest as AtRest
from ._motion import AbstractPerturbation as AbstractPerturbation
from ._motion import Composite as Composite
from ._motion import Course as Course
from ._motion import GeographicDisturbance as GeographicDisturbance
from ._motion import Heave as Heave
from ._motion import HorizontalKinematics as HorizontalKinematics
from ._motion import Pitch as Pitch
from ._motion import RecordedTrack as RecordedTrack
from ._motion import RhumbLine as RhumbLine
from ._motion import Roll as Roll
from ._motion import SpeedChange as SpeedChange
from ._motion import Turn as Turn
from ._motion import Vibration as Vibration
from ._motion import great_circle as great_circle
from ._motion import ship_scenario as ship_scenario
from ._nonlinear import GyroField as GyroField
from ._nonlinear import NonlinearResults as NonlinearResults
from ._nonlinear import NonlinearSolution as NonlinearSolution
from ._nonlinear import SphereField as SphereField
from ._nonlinear import default_initial_state as default_initial_state
from ._nonlinear import forcing as forcing
from ._nonlinear import simulate_nonlinear as simulate_nonlinear
from ._plot_nonlinear import plot_cone as plot_cone
from ._plot_nonlinear import plot_deviations as plot_deviations
from ._spectrum import AbstractBand as AbstractBand
from ._spectrum import AbstractSpectrum as AbstractSpectrum
from ._spectrum import LogNormalBand as LogNormalBand
from ._spectrum import MixedSpectrum as MixedSpectrum
from ._spectrum import MultiSine as MultiSine
from ._spectrum import TabulatedBand as TabulatedBand
from ._spectrum import WaveBand as WaveBand
from ._spectrum import band_integral as band_integral
from ._spectrum import default_ship_spectrum as default_ship_spectrum
from ._spectrum import frequency_grid as frequency_grid
from ._spectrum import realise as realise
from ._spectrum import realise_lines as realise_lines
from ._x64 import Float64RequiredError as Float64RequiredError, ensure_x64 as ensure_x64

__version__ = importlib.metadata.version("schuler-jax")
