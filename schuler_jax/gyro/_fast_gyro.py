"""A diffrax solver for fast gyros: exponential Rosenbrock 4(3) on the sphere.

Why not a splitting method. The obvious fast-gyro integrator (rotate e about H
exactly, then kick H by the torque with e frozen; Strang-composed) keeps
$|e| = 1$ and $H \\cdot e = H_0$ by construction, but each impulsive kick
turns the angular momentum by $\\tau |\\dot H| / H_0$ while e stays put, which
excites a spurious nutation of that size. With a step $\\tau$ much longer than
the nutation period the spurious nutation is not averaged away: for a ship in
a 10 s roll ($|\\dot H|/H_0 \\sim 10^{-4}$ rad/s) it is $10^{-5}$ rad at
$\\tau = 0.1$ s, a hundred times the accuracy asked for. The true axis follows
H adiabatically with a lag $|\\dot H|/(H_0 \\omega_1)$. A splitting integrator
is only accurate once $\\tau \\omega_1 \\lesssim 1$, i.e. when it resolves the
nutation it was meant to step over.

What this solver does instead. An exponential Rosenbrock method
(Hochbruck, Ostermann & Schweitzer 2009) linearises the vector field at the
start of every step, $J = \\partial f / \\partial (y, t)$, and propagates the
linear part exactly through the matrix functions
$\\varphi_k(hJ)$. The linearisation of the gyro equations contains the whole
fast dynamics: nutation at $\\omega_1$ and precession at $\\omega_2$ of eq. (18)
(including their coupling, which a rotation about a frozen H alone misses: the
$k/H_0$ shift of the nutation frequency). What is left, the nonlinear
remainder $g(y) = f(y) - J y$, varies on the time scales of the carrier
motion and the slow deviation, so the step is set by those, not by the
nutation: the error bounds of exponential Rosenbrock methods do not depend on
$\\|J\\|$. The method is `exprb43` (order 4 with an embedded order 3 for step
size control). After each step the state is projected back onto the
invariants of the exact flow, $|e| = |e_0|$ and $H \\cdot e = H_0$ (an
orthogonal projection; it does not lower the order), so they hold to
round-off for any step.

Harmonic forcing (issue 16). A machinery vibration of the suspension point
(50 Hz, $\\omega h \\gg 1$ at the steps above) is not slow: left in the
remainder $g$, it is sampled at the stages like a polynomial, which at
$h = 0.5$-$1$ s gave errors of 1e-4 rad (thousands of times the line's true
response), depending on the step's phase. A field that reports the
forcing's harmonic lines (`AbstractSplitField.harmonic_frequencies`, from
`AbstractMotion.harmonic_frequencies`) has them carried as oscillators in
the state of the step, $u_k = (\\cos\\omega_k t, \\sin\\omega_k t)$,
$\\dot u_k = \\omega_k (-u_{k,2}, u_{k,1})$, started on the exact phasors at
every step start; the lines' velocity and acceleration are linear in $u$
with slowly varying coefficients (`harmonic_kinematics`). The Jacobian of
the augmented system then holds the oscillators and their coupling into
eq. (8) (the torque $m z_M\\, e \\times \\dot v_{lines}(u)$, bilinear in
$e$ and $u$), so the matrix exponential propagates the lines exactly; what
is left in $g$ is the slow rest and the second-order cross term
$m z_M (e - e_0) \\times \\dot v_{lines}(u - u_0)$, small by
$|e - e_0| \\sim \\Omega_E h$. The step is again set by the slow dynamics:
at rest with a 50 Hz, 0.1 m/s^2 line, 6e-12 to 2e-11 rad against Dopri8 at
$h = 0.5$ s over 60 s for 30-450 rad/s gyros (`bench/bench_work_precision.py`,
`rest+vib`). The solution's state stays $(e, H)$; the oscillators live inside the
step only.

The $\\varphi$-functions are evaluated by one matrix exponential of a slightly
augmented matrix (Al-Mohy & Higham 2011, Thm. 2.1): for an $n \\times n$
matrix $Z$ and vectors $w_1..w_p$,
$\\exp\\begin{pmatrix} Z & W \\\\ 0 & K_p \\end{pmatrix}$ with
$W = [w_p, ..., w_1]$ and $K_p$ the $p \\times p$ upper shift has as its last
column $\\sum_k \\varphi_k(Z) w_k$ on top. Here $n = 7$ (state and time), so
each exponential costs about as much as two right-hand-side evaluations;
each harmonic line adds two.
"""

import abc
import functools
from collections.abc import Callable
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from diffrax import (
    RESULTS,
    AbstractAdaptiveSolver,
    AbstractLocalInterpolation,
    AbstractTerm,
    ODETerm,
)

# diffrax wraps terms in `WrapTerm` to integrate backwards in time and has no
# public name for it: the one private import of diffrax, here only.
from diffrax._term import WrapTerm
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, Float

from ..carrier import harmonic_phasors

# Scaling and squaring for the small (7-11) matrices here. jax.scipy's expm
# picks among five Pade degrees under `lax.cond`; each call site then costs
# about a second of XLA compilation, and this solver has four. A fixed
# Taylor degree with a fixed-length, masked squaring loop compiles in a tenth
# of that, is reverse-mode differentiable, and is as accurate: after scaling,
# ||X||_1 <= 1 and the Taylor remainder of degree 18 is < 1/19! = 8e-18.
_THETA = 1.0
_TAYLOR_DEGREE = 18
_MAX_SQUARINGS = 24  # enough for ||h J||_1 up to 1.6e7


def expm(M: Float[Array, "n n"]) -> Float[Array, "n n"]:
    """Matrix exponential by scaling, degree-18 Taylor and squaring."""
    norm = jnp.max(jnp.sum(jnp.abs(M), axis=0))
    s = jnp.ceil(jnp.log2(jnp.maximum(norm, _THETA) / _THETA))
    s = jnp.clip(s, 0, _MAX_SQUARINGS)
    X = M * jnp.exp2(-s)
    eye = jnp.eye(M.shape[0], dtype=M.dtype)
    E = eye + X / _TAYLOR_DEGREE
    for j in range(_TAYLOR_DEGREE - 1, 0, -1):
        E = eye + (X @ E) / j

    def square(i, E):
        return jnp.where(i < s, E @ E, E)

    return jax.lax.fori_loop(0, _MAX_SQUARINGS, square, E)


def phi_combination(
    Z: Float[Array, "n n"], ws: list[Float[Array, " n"] | None]
) -> Float[Array, " n"]:
    """$\\sum_{k=1}^{p} \\varphi_k(Z) w_k$ by one matrix exponential.

    **Arguments:**

    - `Z`: an $n \\times n$ matrix (here $hJ$).
    - `ws`: the vectors $[w_1, ..., w_p]$; `None` stands for a zero vector.

    **Returns:**

    The vector $\\sum_k \\varphi_k(Z) w_k$, where
    $\\varphi_k(z) = \\sum_{j \\ge 0} z^j / (j + k)!$.
    """
    n = Z.shape[0]
    p = len(ws)
    cols = [jnp.zeros(n) if w is None else w for w in reversed(ws)]
    W = jnp.stack(cols, axis=1)
    K = jnp.eye(p, k=1)
    M = jnp.block([[Z, W], [jnp.zeros((p, n)), K]])
    return expm(M)[:n, -1]


def phi1_columns(
    Z: Float[Array, "n n"], ws: list[Float[Array, " n"]]
) -> Float[Array, "n m"]:
    """$[\\varphi_1(Z) w_1, ..., \\varphi_1(Z) w_m]$ by one matrix exponential
    ($\\exp [[Z, W], [0, 0]]$ has $\\varphi_1(Z) W$ as its top-right block)."""
    n = Z.shape[0]
    m = len(ws)
    W = jnp.stack(ws, axis=1)
    M = jnp.block([[Z, W], [jnp.zeros((m, n)), jnp.zeros((m, m))]])
    return expm(M)[:n, n:]


class AbstractSplitField(eqx.Module):
    r"""A vector field that splits as
    $f(t, y) = \mathrm{rate}(y, \mathrm{kinematics}(t))$: the interface through
    which `FastGyro` evaluates the carrier's kinematics once per step, batched
    over its stage times, with their exact time derivative. `GyroField` (eq. 8)
    and the linear model's field (eq. 17) implement it."""

    @abc.abstractmethod
    def kinematics(self, t):
        """The time-only part of the field, packed as one array."""

    @abc.abstractmethod
    def rate(self, y, kin):
        """The right-hand side from the state `y` and packed `kinematics`."""

    def harmonic_frequencies(self) -> Float[Array, " k"]:
        """Angular frequencies $\\omega_k$ [rad/s] of the harmonic lines of the
        forcing that `FastGyro` carries as oscillators
        ($u_k = (\\cos\\omega_k t, \\sin\\omega_k t)$) inside its exactly
        propagated linear part. Default: none."""
        return jnp.zeros((0,))

    def harmonic_kinematics(self, t):
        """The time-only part with the lines taken out: the slow rest and the
        lines' slowly varying coefficients, packed as one array, such that
        `with_harmonics(harmonic_kinematics(t), u(t)) == kinematics(t)` at the
        lines' phasors $u(t)$. Default (no lines): `kinematics(t)`."""
        return self.kinematics(t)

    def with_harmonics(self, hkin, u):
        """The packed `kinematics` from `harmonic_kinematics` and the lines'
        oscillator state `u`, shape `(k, 2)`; linear in `u`. Default (no
        lines): `hkin`."""
        del u
        return hkin

    def __call__(self, t, y, args):
        del args
        return self.rate(y, self.kinematics(t))


def _split_field(terms, harmonic: bool):
    r"""`(kinematics, rate, omega, direction)` if the term is an ODE whose
    vector field splits as $f(t, y) = \mathrm{rate}(y, \mathrm{kinematics}(t))$
    (as `GyroField` does), else `None`. With `harmonic` and a field that reports
    lines, `kinematics` is its `harmonic_kinematics` (the lines taken out),
    `omega` their angular frequencies and `rate(y, kin, u)` puts them back from
    the oscillator state `u`; otherwise `omega` is empty and `u` unused.
    diffrax wraps terms in `WrapTerm` to integrate backwards in time; unwrap it
    and keep its direction."""
    direction = 1
    while isinstance(terms, WrapTerm):
        direction = direction * terms.direction
        terms = terms.term
    if not isinstance(terms, ODETerm):
        return None
    vf = terms.vector_field
    if not isinstance(vf, AbstractSplitField):
        return None
    omega = vf.harmonic_frequencies() if harmonic else jnp.zeros((0,))
    if omega.shape[0] == 0:
        return vf.kinematics, lambda y, k, u: vf.rate(y, k), omega, direction
    rate = lambda y, k, u: vf.rate(y, vf.with_harmonics(k, u))
    return vf.harmonic_kinematics, rate, omega, direction


def _project(y0, y1):
    """Orthogonal projection of the gyro state `y1 = (e, H, ...)` onto the
    invariants of `y0`: $|e_1| = |e_0|$, then $H_1 \\cdot e_1 = H_0 \\cdot e_0$
    (H moved along e only, which is the shortest move at fixed e). Further
    parts of the state (an instrument's own states, e.g. a level's lag) are
    left as they are."""
    e0, H0 = y0[0], y0[1]
    e1, H1 = y1[0], y1[1]
    e1 = e1 * (jnp.linalg.norm(e0) / jnp.linalg.norm(e1))
    c = jnp.dot(H0, e0)
    H1 = H1 + ((c - jnp.dot(H1, e1)) / jnp.dot(e1, e1)) * e1
    return (e1, H1, *y1[2:])


class _ExpRosenbrockInterpolation(AbstractLocalInterpolation):
    """Continuous output of exprb43: the step formula with $h$ replaced by
    $\\theta h$ and weights $b_2 = 16\\theta^2\\varphi_3 - 48\\theta^3\\varphi_4$,
    $b_3 = -2\\theta^2\\varphi_3 + 12\\theta^3\\varphi_4$ (of $\\theta hJ$), which
    satisfy the order-3 and order-4 quadrature conditions at every $\\theta$.
    It follows the nutation between steps, which polynomial interpolation of
    the step end points cannot when the step spans many nutation periods."""

    t0: Float[Array, ""]
    t1: Float[Array, ""]
    y0: tuple
    z0: Float[Array, " n"]
    Z: Float[Array, "n n"]
    G0: Float[Array, " n"]
    D2: Float[Array, " n"]
    D3: Float[Array, " n"]
    project: bool = eqx.field(static=True)

    def _at(self, t):
        h = self.t1 - self.t0
        theta = jnp.where(h == 0, 0.0, (t - self.t0) / jnp.where(h == 0, 1.0, h))
        # In units of the step (G = h f, D = h [g(U) - g(z0)], Z = h J).
        w3 = theta**3 * (16 * self.D2 - 2 * self.D3)
        w4 = theta**4 * (-48 * self.D2 + 12 * self.D3)
        z = self.z0 + phi_combination(theta * self.Z, [theta * self.G0, None, w3, w4])
        y_flat, unravel = ravel_pytree(self.y0)
        # z = (y, the lines' oscillators, t): the state is the first part.
        y = unravel(z[: y_flat.shape[0]])
        return _project(self.y0, y) if self.project else y

    def evaluate(self, t0, t1=None, left: bool = True):
        del left
        if t1 is None:
            return self._at(t0)
        return jax.tree.map(lambda a, b: b - a, self._at(t0), self._at(t1))


class FastGyro(AbstractAdaptiveSolver):
    """Exponential Rosenbrock solver of order 4 for fast gyros (`exprb43`, with
    the embedded order-3 `exprb32`-type estimate for adaptive steps), with
    projection onto the invariants $|e| = 1$, $H \\cdot e = H_0$ of the
    $(e, H)$ form of Magnus (1966), eq. (8) (see `schuler_jax.GyroField`).

    Its step is set by the carrier motion and the slow deviation, not by the
    nutation: the linear part of the equations, which holds the nutation
    ($\\omega_1 \\approx H_0/A$, 30-500 rad/s for real gyros) and the
    precession, is integrated exactly by matrix exponentials of the Jacobian
    at the start of each step. Nor by the motion's harmonic lines (a
    `Vibration`, a `Heave`, a one-sine `Roll` or `Pitch`): with `harmonic`,
    each line the field reports is an oscillator inside that linear part
    (see the module docstring). Works with `diffrax.ConstantStepSize` and with
    `diffrax.PIDController`, `SaveAt(ts=...)` (through its own continuous
    output), every diffrax adjoint, and progress meters.

    **Arguments:**

    - `project`: project the state onto $|e| = |e_0|$, $H \\cdot e = H_0 \\cdot
        e_0$ after every step (default `True`). The state must then be the
        pair `(e, H)` of 3-vectors, optionally followed by further states
        (a level's lag), which are not projected. With `False` the solver is a plain
        `exprb43` for any ODE $y' = f(t, y)$.
    - `harmonic`: propagate the harmonic lines that an `AbstractSplitField`
        reports (`harmonic_frequencies`; `GyroField` and the linear model's
        field pass on the motion's) exactly, as oscillators in the linear
        part (default `True`). Without lines, or with `False`, the former
        path: the whole motion is forcing that the step must resolve.

    ??? cite "References"

        ```bibtex
        @article{hochbruck2009exponential,
            author={Hochbruck, Marlis and Ostermann, Alexander and
                    Schweitzer, Julia},
            title={Exponential {R}osenbrock-type methods},
            journal={SIAM J. Numer. Anal.},
            volume={47}, number={1}, pages={786--803}, year={2009}
        }
        @article{almohy2011computing,
            author={Al-Mohy, Awad H. and Higham, Nicholas J.},
            title={Computing the action of the matrix exponential, with an
                   application to exponential integrators},
            journal={SIAM J. Sci. Comput.},
            volume={33}, number={2}, pages={488--511}, year={2011}
        }
        ```
    """

    project: bool = eqx.field(static=True, default=True)
    harmonic: bool = eqx.field(static=True, default=True)

    term_structure: ClassVar = AbstractTerm

    @property
    def interpolation_cls(self) -> Callable[..., _ExpRosenbrockInterpolation]:  # type: ignore[override]
        # diffrax builds it as `interpolation_cls(t0=, t1=, **dense_info)`.
        return functools.partial(_ExpRosenbrockInterpolation, project=self.project)

    def order(self, terms):
        return 4

    def error_order(self, terms):
        # The estimate is the difference to an order-3 method: local error h^4.
        return 4

    def init(self, terms, t0, t1, y0, args):
        if self.project:
            ok = (
                isinstance(y0, tuple)
                and len(y0) >= 2
                and all(jnp.shape(v) == (3,) for v in y0[:2])
            )
            if not ok:
                raise ValueError(
                    "`FastGyro(project=True)` needs the state `(e, H)`, a pair of "
                    "3-vectors (optionally followed by further states that it "
                    "leaves unprojected); use `FastGyro(project=False)` for "
                    "other ODEs."
                )
        return None

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        del solver_state, made_jump
        h = t1 - t0
        ctrl = terms.contr(t0, t1)
        y_flat, unravel = ravel_pytree(y0)
        n = y_flat.shape[0]
        dtype = y_flat.dtype
        one = jnp.reshape(jnp.asarray(h, dtype), (1,))
        t0_ = jnp.reshape(jnp.asarray(t0, dtype), (1,))
        # Everything below is in units of one step: G = h f (the time
        # component of the autonomised system z = (y, t) is h), Z = h J.
        split = _split_field(terms, self.harmonic)
        if split is None:
            z0 = jnp.concatenate([y_flat, t0_])
            eye = jnp.eye(z0.shape[0], dtype=dtype)

            def G(z):
                dy = terms.vf_prod(z[-1], unravel(z[:-1]), args, ctrl)
                return jnp.concatenate([ravel_pytree(dy)[0], one])

            G0, jvp = jax.linearize(G, z0)
            Z = jax.vmap(jvp, out_axes=1)(eye)
            G_stage = [lambda U: G(U)] * 2
        else:
            # f(t, y) = rate(y, kin(t)): the costly part (the carrier's
            # kinematics, and its time derivative for J) depends on t only, so
            # evaluate it once, batched, at the three stage times t0 + c h.
            kin, rate, omega, direction = split
            sign = jnp.asarray(direction, dtype)
            # The forcing's harmonic lines (if any) as oscillators in the
            # state, z = (y, u, t), u = (cos w t, sin w t) per line, started
            # on the exact phasors at t0: their linear flow u' = w (-s, c) and
            # its (bilinear) coupling into the gyro equations are in J, so the
            # matrix exponential propagates the lines exactly, whatever w h.
            nl = omega.shape[0]
            u0 = harmonic_phasors(omega, t0 * sign).reshape(-1)
            z0 = jnp.concatenate([y_flat, u0, t0_])
            eye = jnp.eye(z0.shape[0], dtype=dtype)
            ts = t0 + jnp.array([0.0, 0.5, 1.0], dtype=dtype) * h
            K, Kdot = jax.vmap(
                lambda t: jax.jvp(lambda s: kin(s * sign), (t,), (jnp.ones_like(t),))
            )(ts)

            def G_y(yf, uf, k):
                u = uf.reshape(nl, 2)
                dy = jax.tree.map(lambda v: v * ctrl, rate(unravel(yf), k, u))
                du = ctrl * jnp.stack([-omega * u[:, 1], omega * u[:, 0]], -1)
                return jnp.concatenate([ravel_pytree(dy)[0], du.reshape(-1), one])

            G0, jvp = jax.linearize(G_y, y_flat, u0, K[0])
            m = 2 * nl
            tangents_y = eye[:, :n]
            tangents_u = eye[:, n : n + m]
            tangents_k = jnp.concatenate(
                [jnp.zeros((n + m,) + K[0].shape, dtype), Kdot[0][None]]
            )
            Z = jax.vmap(jvp, out_axes=1)(tangents_y, tangents_u, tangents_k)
            G_stage = [lambda U, k=K[i]: G_y(U[:n], U[n : n + m], k) for i in (1, 2)]

        def D(i, U):  # h [g(U) - g(z0)], with g(z) = f(z) - J z
            return G_stage[i](U) - G0 - Z @ (U - z0)

        # exprb43: c2 = 1/2, c3 = 1.
        U2 = z0 + phi_combination(0.5 * Z, [0.5 * G0])
        D2 = D(0, U2)
        P = phi1_columns(Z, [G0, D2])
        U3 = z0 + P[:, 0] + P[:, 1]
        D3 = D(1, U3)
        w3 = 16 * D2 - 2 * D3
        w4 = -48 * D2 + 12 * D3
        # The step and the embedded order-3 error (the phi_4 term alone),
        # batched through one matrix exponential call site.
        W3 = jnp.stack([w3, jnp.zeros_like(w3)])
        W4 = jnp.stack([w4, w4])
        inc = jax.vmap(lambda a, b: phi_combination(Z, [None, None, a, b]))(W3, W4)
        z1 = z0 + P[:, 0] + inc[0]
        err = inc[1]

        y1 = unravel(z1[:n])
        if self.project:
            y1 = _project(y0, y1)
        y_error = unravel(err[:n])
        dense_info = dict(y0=y0, z0=z0, Z=Z, G0=G0, D2=D2, D3=D3)
        return y1, y_error, dense_info, None, RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)


FastGyro.__init__.__doc__ = """**Arguments:**

- `project`: project onto the invariants of the `(e, H)` state after each step.
- `harmonic`: propagate the field's harmonic lines exactly (as oscillators).
"""

__all__ = ["FastGyro", "phi_combination", "phi1_columns"]
