"""Names that say what they compute (issue 13, item 5), and the former names,
kept as aliases of the same objects."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj

# Kinematics at a strongly typed float64 time (one compilation per motion type).
_kin = jax.jit(lambda m, t: (m.position(t), m.velocity(t), m.acceleration(t)))


def kin(m, t):
    return _kin(m, jnp.asarray(t, dtype=float))


@pytest.mark.parametrize(
    "old, new",
    [
        ("acceleration_variance", "stationary_variance"),
        ("band_acceleration_variances", "stationary_band_variances"),
        ("great_circle", "course_without_turns"),
        ("plot_deviation", "plot_linear_solution"),
        ("plot_deviations", "plot_deviation_curves"),
    ],
)
def test_the_former_name_is_the_new_one(old, new):
    assert getattr(sj, old) is getattr(sj, new)


def test_course_without_turns_is_a_course_on_the_closed_form_great_circle():
    # `course_without_turns` is a `Course` (quadrature, exponential map) with
    # no turns; `GreatCircleCourse` is the same track in closed form.
    args = (40.0, 10.0, 60.0, 12.0, (sj.SpeedChange(100.0, -4.0, 200.0),))
    quadrature = sj.course_without_turns(*args)
    closed = sj.GreatCircleCourse(*args)
    assert isinstance(quadrature, sj.Course)
    assert quadrature.turn_start.shape == (0,)
    tols = (1e-6, 1e-9, 1e-11)  # m, m/s, m/s^2
    for t in (0.0, 250.0, 3600.0):
        for x, y, tol in zip(kin(quadrature, t), kin(closed, t), tols, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=tol)
