"""The carrier: the rotating Earth, motions of the suspension point on it
(courses, perturbations, the spline through recorded samples) and the
disturbance spectra that drive them. Data flows one way: carrier -> gyro
models -> design, and carrier -> gyro -> voyage (the logs and the motions
rebuilt from them).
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
from ._recorded import (
    RecordedTrack as RecordedTrack,
)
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
