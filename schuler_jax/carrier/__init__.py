"""The carrier: the rotating Earth, motions of the suspension point on it
(courses, perturbations, recorded tracks) and the disturbance spectra that
drive them. Data flows one way: carrier -> gyro models -> design.
"""

from .._frames import (
    east_north as east_north,
    geocentric_unit as geocentric_unit,
    latlon as latlon,
    rot_z as rot_z,
)
from ._base import (
    AbstractEarthFixedMotion as AbstractEarthFixedMotion,
    AbstractMotion as AbstractMotion,
    AtRest as AtRest,
    HorizontalKinematics as HorizontalKinematics,
    harmonic_phasors as harmonic_phasors,
    harmonic_sum as harmonic_sum,
    local_axes as local_axes,
)
from ._courses import (
    Course as Course,
    GreatCircleCourse as GreatCircleCourse,
    RhumbLine as RhumbLine,
    SpeedChange as SpeedChange,
    Turn as Turn,
    course_without_turns as course_without_turns,
    great_circle as great_circle,
)
from ._earth import (
    G_EARTH as G_EARTH,
    OMEGA_EARTH as OMEGA_EARTH,
    R_EARTH as R_EARTH,
    Earth as Earth,
    default_earth as default_earth,
)
from ._imu import (
    SpecificForceLog as SpecificForceLog,
    SpecificForceReplay as SpecificForceReplay,
    body_to_level as body_to_level,
    read_specific_force as read_specific_force,
    specific_force as specific_force,
)
from ._logs import (
    DEFAULT_COLUMNS as DEFAULT_COLUMNS,
    LogFormatError as LogFormatError,
    SkippedLines as SkippedLines,
    SkippedLinesWarning as SkippedLinesWarning,
    VoyageLog as VoyageLog,
    read_csv as read_csv,
)
from ._logs_gnss import read_gpx as read_gpx, read_nmea as read_nmea
from ._logs_ulog import FlightLog as FlightLog, read_ulog as read_ulog
from ._perturbations import (
    AbstractPerturbation as AbstractPerturbation,
    AbstractRotation as AbstractRotation,
    Composite as Composite,
    DisturbedRest as DisturbedRest,
    GeographicDisturbance as GeographicDisturbance,
    Heave as Heave,
    Pitch as Pitch,
    Roll as Roll,
    Vibration as Vibration,
    ship_scenario as ship_scenario,
)
from ._plausibility import (
    ImplausibleAccelerationWarning as ImplausibleAccelerationWarning,
    check_acceleration as check_acceleration,
    earth_relative_kinematics as earth_relative_kinematics,
)
from ._recorded import (
    RecordedTrack as RecordedTrack,
)
from ._smoothing import SmoothedTrack as SmoothedTrack
from ._spectrum import (
    AbstractBand as AbstractBand,
    AbstractSpectrum as AbstractSpectrum,
    LogNormalBand as LogNormalBand,
    MixedSpectrum as MixedSpectrum,
    MultiSine as MultiSine,
    TabulatedBand as TabulatedBand,
    VelocityErrorSpectrum as VelocityErrorSpectrum,
    WaveBand as WaveBand,
    band_integral as band_integral,
    default_ship_spectrum as default_ship_spectrum,
    frequency_grid as frequency_grid,
    realise as realise,
    realise_lines as realise_lines,
)
from ._white_jerk import (
    DEFAULT_JERK_GRID as DEFAULT_JERK_GRID,
    WhiteJerkSmoothing as WhiteJerkSmoothing,
    white_jerk_smoother as white_jerk_smoother,
)
