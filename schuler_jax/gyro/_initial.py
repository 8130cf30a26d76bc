"""Initial states, and the one bridge between the models.

A state of the linear model (17) is the complex deviation $d$ and its rate
$\\dot d$ in the non-twisting (transported) horizontal frame; a state of the
nonlinear model (8) is the axis $e$ and its inertial rate $\\dot e$. Every
simulator starts by default from the QUASI-STEADY state: no free nutation or
precession, the axis deviated by the velocity term $iH_0v/(Rk)$ of Magnus
(1966) eq. (24) and at rest in the transported frame (`quasi_steady_state`
for (17), its image under the bridge `nonlinear_initial_state` for (8)).
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex

from .._complex import cdiv
from .._custom_types import ScalarLike, Vector3
from .._frames import cis
from ..carrier import AbstractMotion, Earth, local_axes
from ._closed_forms import stiffness
from ._design import GyroPendulum


def velocity_term(design: GyroPendulum, earth: Earth, v) -> Complex[Array, "..."]:
    """The velocity term $iH_0v/(Rk)$ of Magnus (1966) eq. (24) [rad]: the
    steady deviation that the Earth's rotation and the carrier's speed cause
    (the "Fahrtfehler"), for a complex horizontal velocity `v` [m/s] in any
    horizontal frame (the result is in the same frame).

    With a velocity corrector of gain $s$ and erection $\\kappa$ (physics.md
    1b) it is $i(1 - s)H_0 v/(R(k - i\\kappa))$: the corrector removes the
    fraction $s$, and the erection both shrinks what is left (to
    $\\approx (1 - s)H_0|v|/(R\\kappa)$ for $\\kappa \\gg k$) and turns it. (It
    is $-i(1 - s)(H_0/R)v/(A\\omega_1\\omega_2)$, the term that (24) splits off,
    since $A\\omega_1\\omega_2 = -(k - i\\kappa)$.) Damping leaves it unchanged.
    """
    q = design.uncorrected_H0
    k = stiffness(design, earth)
    # cdiv: with kappa = 0 exactly H0/(R k), as without erection.
    coef = cdiv(
        jax.lax.complex(q, jnp.zeros_like(q)),
        jax.lax.complex(earth.R * k, -earth.R * design.erection),
    )
    return 1j * coef * v


def quasi_steady_state(
    design: GyroPendulum, motion: AbstractMotion, t0: ScalarLike = 0.0
) -> tuple[Complex[Array, ""], Complex[Array, ""]]:
    """Initial state of (17) with no free oscillation, eq. (23) with
    $d^*_{10} = d^*_{20} = 0$: $d(t_0) = iH_0 v_0/(Rk)$, $\\dot d(t_0) = 0$
    (transported frame) [rad, rad/s] (with a corrector and erection,
    $d(t_0)$ = `velocity_term`, $i(1 - s)H_0v_0/(R(k - i\\kappa))$).

    Starting here, (24) holds with only the velocity and acceleration terms: no
    spurious Schuler (precession) or nutation oscillation is excited at $t_0$.
    """
    d0 = velocity_term(design, motion.earth, motion.horizontal(t0).v)
    return d0, jnp.zeros_like(d0)


def nonlinear_initial_state(
    motion: AbstractMotion, t0: ScalarLike, d0, d0_dot, psi0
) -> tuple[Array, Array]:
    """The bridge from (17) to (8): the state of (8) whose horizontal deviation
    and rate in the transported frame are exactly `d0` [rad] and `d0_dot`
    [rad/s] at `t0`, so that (8) and (17) start from the same state (to all
    orders, not just the first):
    $e_0 = \\sqrt{1 - |\\delta|^2}\\,n + \\delta$ and
    $\\dot e_{0,h} = \\dot d + \\sqrt{1 - |\\delta|^2}\\,\\dot n$, the radial part of
    $\\dot e_0$ from $e \\cdot \\dot e = 0$ ($\\delta$: `d0` as a 3-D horizontal
    vector; transported axes $f_1 + i f_2$ = East/North turned by `psi0` [rad]).

    **Returns:** `(e0, edot0)`, inertial axes [-, 1/s].
    """
    n, east, north = local_axes(motion, t0)
    r = jnp.linalg.norm(motion.position(t0))
    v = motion.velocity(t0)
    ndot = (v - (v @ n) * n) / r
    rot = cis(psi0)
    d_en, dd_en = rot * d0, rot * d0_dot
    delta = d_en.real * east + d_en.imag * north
    c = jnp.sqrt(1 - delta @ delta)
    e0 = c * n + delta
    edot_h = dd_en.real * east + dd_en.imag * north + c * ndot
    # e . edot = 0: (c n + delta) . (edot_h + x n) = 0.
    x = -(delta @ edot_h) / c
    return e0, edot_h + x * n


def nonlinear_quasi_steady_state(
    design: GyroPendulum, motion: AbstractMotion, t0: ScalarLike = 0.0
) -> tuple[Vector3, Vector3]:
    """The quasi-steady start of (8), the default of `simulate_nonlinear`: the
    image under `nonlinear_initial_state` of `quasi_steady_state`, i.e. the
    axis deviated by the velocity term $d_0 = iH_0v(t_0)/(Rk)$ of (24) and at
    rest in the non-twisting frame (no free nutation or precession).

    Computed in East/North axes at $t_0$ (any fixed orientation of the
    transported frame gives the same state), so no $\\psi$ quadrature is needed.

    **Returns:** `(e0, edot0)` (inertial axes) [-, 1/s].
    """
    t0 = jnp.asarray(t0, dtype=float)
    _, east, north = local_axes(motion, t0)
    v0 = motion.velocity(t0)
    d0 = velocity_term(design, motion.earth, jax.lax.complex(v0 @ east, v0 @ north))
    return nonlinear_initial_state(motion, t0, d0, jnp.zeros_like(d0), 0.0)


def vertical_initial_state(design: GyroPendulum, motion: AbstractMotion, t0):
    """On the local vertical, following it: $e_0 = n(t_0)$,
    $\\dot e_0 = \\dot n(t_0) = (v - (v \\cdot n) n)/|R|$ [-, 1/s]. For the tuned
    body pendulum this is the exact solution $e = n$; for a gyro it excites the
    free nutation and precession (about the velocity term's offset)."""
    del design
    R = motion.position(t0)
    r = jnp.linalg.norm(R)
    n = R / r
    v = motion.velocity(t0)
    return n, (v - jnp.dot(v, n) * n) / r


def default_initial_state(design: GyroPendulum, motion: AbstractMotion, t0):
    """The default start of `simulate_nonlinear`: `nonlinear_quasi_steady_state`
    (the same state as the linear simulators' default, `quasi_steady_state`).
    `vertical_initial_state` gives the start on the vertical."""
    return nonlinear_quasi_steady_state(design, motion, t0)


__all__ = [
    "default_initial_state",
    "nonlinear_initial_state",
    "nonlinear_quasi_steady_state",
    "quasi_steady_state",
    "velocity_term",
    "vertical_initial_state",
]
