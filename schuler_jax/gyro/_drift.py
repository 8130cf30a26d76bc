r"""Disturbing torques on the gyro: its drift (physics.md 1c).

Bearing friction, radial unbalance, flex leads, fluid convection: a torque
$M_d$ about A, perpendicular to $e$ (the models project it,
$(I - ee^T)M_d$, so that $H\cdot e = H_0$ stays exact), quoted in the trade as
the drift rate $\varepsilon = M_d/H_0$ it gives a free gyro: with $H \approx
H_0e$, $\dot H = M_d$ makes the axis move along the torque,
$\dot e = M_d/H_0$, at $|\varepsilon|$ (deg/h).

**In (8)**: $+M_d\times e$ on the right of the $(e, \dot e)$ form,
$\dot H = e\times F + M_d$ in the $(e, H)$ form (as every torque,
`schuler_jax.gyro._torques`).

**In (17)**: a horizontal torque enters the horizontal part of (8) as
$M\times n = -iM$ ($i\,\cdot = n\times$), so the drift is one more forcing,
$-im_d$ on the right of $A\ddot d = \ldots$, $m_d$ the complex horizontal
torque in the transported frame:

$$A\ddot d + (c - iH_0)\dot d + (k - i\kappa)d = \ldots - im_d.$$

**The steady tilt.** For $m_d$ constant in the transported frame the
particular solution is $d = -im_d/(k - i\kappa)$: $|d| = H_0|\varepsilon|/
|k - i\kappa|$ (8.1 as per 0.01 deg/h at the main job's optimum). Its
direction: without erection, $d = -im_d/k$, the torque turned 90 deg
clockwise seen from above: a torque along North tilts the axis East. The
pendulum's gravity torque $e\times F \approx k\,\delta\times n$ balances it
($\text{East}\times\text{up} = -\text{North}$), while a free gyro would drift
North. Erection turns the tilt towards the torque's own direction by
$\arg(k + i\kappa)$ (a purely erected gyro, $k = 0$: $d = m_d/\kappa$,
along the torque, where the erection torque $-\kappa d$ cancels it).

A torque fixed in geographic (level) axes at rest turns in the transported
frame at $W = \Omega\sin\varphi$ ($e^{-i\psi}$, $\dot\psi = -w_z$), and the
steady tilt is $-im_d/(k - i\kappa + (H_0 + ic)W - AW^2)$ in East/North: at
45 deg, 4 % away from $|k - i\kappa|$ for the main job's gyro ($H_0W/k$).
One fixed in the case's axes (`axes="body"`) turns with the heading too.

**Random drift** as seeded, smooth realisations (`_noise`): a drift rate of
white noise (angle random walk $N$), first-order Gauss-Markov, or a random
walk (rate random walk $K$), each a multi-sine whose realisations every
solver integrates exactly (classmethods).
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from .._custom_types import ScalarLike, Vector3
from .._validate import as_scalar, check, finite, positive
from ._noise import gauss_markov_lines, line_fields, white_lines

# deg/h -> rad/s, deg/sqrt(h) -> rad/sqrt(s), deg/h/sqrt(h) -> rad/s/sqrt(s).
DEG_PER_HOUR = math.pi / 180.0 / 3600.0
DEG_PER_ROOT_HOUR = math.pi / 180.0 / 60.0
DEG_PER_HOUR_ROOT_HOUR = DEG_PER_HOUR / 60.0

AXES = ("level", "body")


def _complex_scalar(name: str, value, unit: str) -> Array:
    z = jnp.asarray(value, dtype=jnp.complex128)
    if z.shape != ():
        raise ValueError(f"`{name}` must be a complex scalar, got shape {z.shape}.")
    pair = jnp.stack([z.real, z.imag])
    return check(name, pair, jnp.all(jnp.isfinite(pair)), f"complex [{unit}]")


class GyroDrift(eqx.Module):
    r"""A disturbing torque on the gyro, perpendicular to its axis (module
    docstring): a constant bias and a smooth multi-sine,

    $$m_d(t) = b + \sum_k c_k\,e^{iW_kt}\quad\text{or, `integrated`,}\quad
    m_d(t) = b + \sum_k c_k\,\frac{e^{iW_kt} - 1}{iW_k}\quad\text{[N m]},$$

    complex in the declared `axes`: `"level"`, East + i North (geographic),
    or `"body"`, forward + i left (the case's axes, which turn with the
    carrier's heading; $i\,\cdot = n\times$ in both). The integrated form is
    a random walk from zero at $t = 0$ (evaluated as
    $e^{iW_kt/2}\,2\sin(W_kt/2)/W_k$, exact and finite at $W_k \to 0$).

    Declared in the units of the trade with the classmethods: a constant
    drift rate (`from_rate`, deg/h), white noise (`white`, angle random walk
    deg/sqrt(h)), first-order Gauss-Markov (`gauss_markov`, deg/h rms) and a
    random walk (`random_walk`, deg/h/sqrt(h)), each with its torque
    $M_d = H_0\varepsilon$.

    Time domain: `simulate_nonlinear`, `simulate_linear`, `linear_closed_form`,
    `compare_models` and `TimeScenario` take it as `drift=`.

    **Arguments:**

    - `bias`: $b$ [N m], complex (or real for the first axis only).
    - `W`: the lines' signed angular frequencies [rad/s], shape `(n,)`.
    - `c`: their complex amplitudes [N m, or N m/s if `integrated`],
        shape `(n,)`.
    - `axes`: `"level"` (default) or `"body"` (static).
    - `integrated`: the lines are those of the torque's rate (static).

    (Stored as real pairs: `bias` shape `(2,)`, `c` `(n, 2)`.)
    """

    bias: Float[Array, " 2"]
    W: Float[Array, " lines"]
    c: Float[Array, "lines 2"]
    axes: str = eqx.field(static=True)
    integrated: bool = eqx.field(static=True)

    def __init__(
        self,
        bias: complex | Array = 0.0,
        W=(),
        c=(),
        *,
        axes: str = "level",
        integrated: bool = False,
    ):
        if axes not in AXES:
            raise ValueError(
                f"`axes` must be one of {AXES} (the torque fixed in the level "
                "axes East/North, or in the case's forward/left), got "
                f"{axes!r}."
            )
        self.axes = axes
        self.integrated = bool(integrated)
        # Real pairs: the module travels inside the vector field that diffrax
        # integrates, which warns on complex leaves.
        self.bias = _complex_scalar("bias", bias, "N m")
        self.W, self.c = line_fields(W, c, "N m")

    # -- declared in the units of the trade ---------------------------------

    @classmethod
    def from_rate(
        cls, rate: complex, H0: ScalarLike, *, axes: str = "level"
    ) -> "GyroDrift":
        r"""A constant drift: the free gyro's axis would move at `rate`
        [deg/h], complex in `axes` (its direction: East + i North, or
        forward + i left); torque $M_d = H_0\varepsilon$ [N m].

        **Arguments:** `rate` [deg/h]; `H0` [kg m^2/s] (the design's, its
        sign included: the torque that drifts the axis along `rate`);
        `axes` as the class.
        """
        eps = jnp.asarray(rate, dtype=jnp.complex128) * DEG_PER_HOUR
        return cls(bias=_torque(H0) * eps, axes=axes)

    @classmethod
    def white(
        cls,
        random_walk: ScalarLike,
        max_frequency: ScalarLike,
        H0: ScalarLike,
        key,
        *,
        bias_rate: complex = 0.0,
        axes: str = "level",
        n_lines: int = 64,
    ) -> "GyroDrift":
        r"""White drift-rate noise, band-limited to $|W| \le W_{max}$: each
        axis's rate $\varepsilon_x$ has the autocorrelation $N^2\delta(\tau)$,
        so the free gyro's angle on each axis walks as $N\sqrt t$ (the angle
        random walk $N$); the complex two-sided spectrum is
        $S_\varepsilon = N^2/\pi$, and $E|\varepsilon|^2 = 2W_{max}N^2/\pi$.

        **Arguments:** `random_walk` $N$ [deg/sqrt(h)], >= 0;
        `max_frequency` $W_{max}$ [rad/s]; `H0` [kg m^2/s]; `key` (the
        seed); `bias_rate`: a constant drift [deg/h]; `axes`; `n_lines`.
        """
        N = _nonnegative("random_walk", random_walk, "deg/sqrt(h)")
        return cls._white(
            N * DEG_PER_ROOT_HOUR, max_frequency, H0, key, bias_rate, axes, n_lines
        )

    @classmethod
    def gauss_markov(
        cls,
        rms: ScalarLike,
        correlation_time: ScalarLike,
        H0: ScalarLike,
        key,
        *,
        bias_rate: complex = 0.0,
        axes: str = "level",
        n_lines: int = 64,
        max_frequency: ScalarLike | None = None,
    ) -> "GyroDrift":
        r"""First-order Gauss-Markov drift rate: $E|\varepsilon|^2$ =
        `rms`$^2$, autocorrelation $\mathrm{rms}^2e^{-|\tau|/T}$, spectrum
        $\mathrm{rms}^2T/(\pi(1 + W^2T^2))$ (as
        `VelocityMeasurementError.gauss_markov`).

        **Arguments:** `rms` [deg/h], >= 0; `correlation_time` $T$ [s];
        `H0` [kg m^2/s]; `key`; `bias_rate` [deg/h]; `axes`; `n_lines`;
        `max_frequency` [rad/s] (default $20/T$).
        """
        rms = _nonnegative("rms", rms, "deg/h") * DEG_PER_HOUR
        W, c = gauss_markov_lines(
            rms, correlation_time, key, n_lines=n_lines, max_frequency=max_frequency
        )
        return cls._of_rate(bias_rate, W, c, H0, axes)

    @classmethod
    def random_walk(
        cls,
        rate_random_walk: ScalarLike,
        max_frequency: ScalarLike,
        H0: ScalarLike,
        key,
        *,
        bias_rate: complex = 0.0,
        axes: str = "level",
        n_lines: int = 64,
    ) -> "GyroDrift":
        r"""A drift rate that walks from `bias_rate` at $t = 0$: its rate of
        change is white with intensity $K^2$ per axis (band-limited to
        $W_{max}$, as `white`), so each axis's drift rate spreads as
        $K\sqrt t$ ($E|\varepsilon(t) - \varepsilon(0)|^2 \to 2K^2t$ for
        $W_{max}t \gg 1$; the rate random walk $K$).

        **Arguments:** `rate_random_walk` $K$ [deg/h/sqrt(h)], >= 0;
        `max_frequency` [rad/s]; `H0` [kg m^2/s]; `key`; `bias_rate`
        [deg/h]; `axes`; `n_lines`.
        """
        K = _nonnegative("rate_random_walk", rate_random_walk, "deg/h/sqrt(h)")
        return cls._white(
            K * DEG_PER_HOUR_ROOT_HOUR,
            max_frequency,
            H0,
            key,
            bias_rate,
            axes,
            n_lines,
            integrated=True,
        )

    @classmethod
    def _white(cls, intensity, max_frequency, H0, key, bias_rate, axes, n_lines, **kw):
        """White lines of `intensity` per axis [rad/s/sqrt(s), or its rate
        for a random walk] band-limited to `max_frequency`: complex rms
        intensity sqrt(2 W_max/pi) (`white`, `random_walk`)."""
        w_max = positive("max_frequency", max_frequency, "rad/s")
        rms = intensity * jnp.sqrt(2 * w_max / jnp.pi)
        W, c = white_lines(rms, w_max, key, n_lines=n_lines)
        return cls._of_rate(bias_rate, W, c, H0, axes, **kw)

    @classmethod
    def _of_rate(cls, bias_rate, W, c, H0, axes, integrated=False):
        """The torque $H_0\\varepsilon$ of a drift rate [rad/s] given by its
        lines `c` and a bias [deg/h]."""
        h = _torque(H0)
        b = jnp.asarray(bias_rate, dtype=jnp.complex128) * DEG_PER_HOUR
        return cls(bias=h * b, W=W, c=h * c, axes=axes, integrated=integrated)

    # -- evaluation ---------------------------------------------------------

    def torque(self, t: ScalarLike) -> Complex[Array, ""]:
        r"""$m_d(t)$ in the declared axes [N m] (complex)."""
        t = jnp.asarray(t, dtype=float)
        c = jax.lax.complex(self.c[:, 0], self.c[:, 1])
        if self.integrated:
            # (e^{iWt} - 1)/(iW) = e^{iWt/2} t sinc(Wt/(2 pi)), finite at W -> 0.
            half = self.W * t / 2
            mag = t * jnp.sinc(half / jnp.pi)
            lines = jnp.sum(
                c * jax.lax.complex(mag * jnp.cos(half), mag * jnp.sin(half))
            )
        else:
            ph = self.W * t
            lines = jnp.sum(c * jax.lax.complex(jnp.cos(ph), jnp.sin(ph)))
        return jax.lax.complex(self.bias[0], self.bias[1]) + lines

    def east_north(self, t: ScalarLike, forward: Complex[Array, ""]):
        """$m_d(t)$ as East + i North [N m], given the carrier's `forward`
        unit vector as East + i North (used for `axes="body"`)."""
        m = self.torque(t)
        return forward * m if self.axes == "body" else m

    def inertial(
        self, t: ScalarLike, east: Vector3, north: Vector3, forward: Vector3
    ) -> Vector3:
        """$m_d(t)$ as an inertial, horizontal 3-vector [N m], from the local
        East, North and the carrier's forward unit vectors at A."""
        m = self.torque(t)
        if self.axes == "body":
            n = jnp.cross(east, north)
            return m.real * forward + m.imag * jnp.cross(n, forward)
        return m.real * east + m.imag * north

    def is_zero(self) -> bool:
        """Whether the torque is concretely zero; False where it cannot tell."""
        try:
            return not (bool(jnp.any(self.bias != 0)) or bool(jnp.any(self.c != 0)))
        except jax.errors.ConcretizationTypeError:
            return False

    def zero(self) -> "GyroDrift":
        """The same drift with bias and amplitudes zero (this pytree's
        structure: a run with it and one with the drift batch together)."""
        return eqx.tree_at(
            lambda m: (m.bias, m.c),
            self,
            (jnp.zeros_like(self.bias), jnp.zeros_like(self.c)),
        )


def _torque(H0) -> Array:
    """$H_0$ as complex128 [kg m^2/s], for $M_d = H_0\\varepsilon$."""
    h = finite("H0", H0, "kg m^2/s")
    return jax.lax.complex(h, jnp.zeros_like(h))


def _nonnegative(name: str, value, unit: str) -> Array:
    x = as_scalar(name, value)
    return check(name, x, jnp.isfinite(x) & (x >= 0), f">= 0 {unit}")


__all__ = ["GyroDrift"]
