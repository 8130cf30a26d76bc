"""The voyage: recorded logs and what is rebuilt from them. Readers of GPS
logs (CSV, GPX, NMEA 0183) and accelerometer logs, the white-jerk smoother
that turns noisy fixes into a C^2 motion with its error model, the
plausibility check of an exactly interpolated track, and the replay of a
design along a recorded voyage with the deviation's uncertainty.

Data flows one way: carrier (motions, the Earth) -> gyro (the models) ->
voyage; nothing in carrier, gyro or design imports it.
"""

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
from ._plausibility import (
    ImplausibleAccelerationWarning as ImplausibleAccelerationWarning,
    check_acceleration as check_acceleration,
    earth_relative_kinematics as earth_relative_kinematics,
)
from ._replay import replay as replay
from ._smoothing import SmoothedTrack as SmoothedTrack
from ._white_jerk import (
    DEFAULT_JERK_GRID as DEFAULT_JERK_GRID,
    WhiteJerkSmoothing as WhiteJerkSmoothing,
    white_jerk_smoother as white_jerk_smoother,
)
