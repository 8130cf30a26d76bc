"""Differentiable design objectives: the acceleration-induced deviation of a
gyro vertical under a disturbance spectrum or a manoeuvre.

Frequency domain (exact for Magnus (1966) eq. (17)). With the quasi-steady
start (no free oscillation at $t = 0$) the acceleration terms of (24) answer
$\\dot v = e^{iWt}$ with

$$a(t) = \\sum_{\\nu=1,2} c_\\nu\\,\\frac{e^{iWt} - e^{i\\omega_\\nu t}}{W - \\omega_\\nu},
\\qquad c_\\nu = \\frac{m z_M - A/R + H_0/(R\\omega_\\nu)}{A(\\omega_{\\nu'} - \\omega_\\nu)},$$

the steady response $\\sum_\\nu c_\\nu/(W - \\omega_\\nu) = G_{acc}(W)$ plus the free
nutation and precession the forcing itself excites. The model is undamped, so
over an unbounded time a stationary spectrum with energy at $\\omega_2$ drives
an unbounded error unless the design is tuned ($c_2 = 0$). The objective is
therefore the mean square with an exponential memory of time constant $T$
(weight $e^{-t/T}/T$ from the quasi-steady start), for which
$E[e^{i\\alpha t}] = 1/(1 - i\\alpha T)$ and

$$\\overline{|a|^2} = \\int S(W) \\sum_{\\nu\\mu} c_\\nu c_\\mu K_{\\nu\\mu}(W; T)\\,dW,
\\quad K_{\\nu\\nu} = \\frac{2T^2}{1 + \\Delta_\\nu^2T^2},$$

$\\Delta_\\nu = W - \\omega_\\nu$, and a cross term of the same rational kind: finite,
smooth and free of oscillating ripple for every stable design (a boxcar window
would add ripples $\\mathrm{sinc}((\\omega_1 - \\omega_2)T)$ whose derivatives,
of order $T\\,\\partial\\omega_1/\\partial A$, swamp the gradient), so optimisers
can cross the narrow Schuler valley.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import Scalar, ScalarLike
from .._validate import check, is_concrete, positive
from .._x64 import ensure_x64
from ..carrier import Earth, default_earth
from ..gyro import (
    GyroPendulum,
    band_acceleration_variances,
    fast_gyro_tuning,
    modes,
)
from ._base import AbstractObjective

# Default memory of four hours: about three Schuler periods.
DEFAULT_HORIZON = 4 * 3600.0


def modal_coefficients(design: GyroPendulum, earth: Earth | None = None):
    """$(\\omega_1, \\omega_2, c_1, c_2)$ of the acceleration terms of Magnus (1966)
    eq. (24) [rad/s, rad/s, rad/(m/s^2) * rad/s]: $c_\\nu$ is the precession or
    nutation bracket $m z_M - A/R + H_0/(R\\omega_\\nu)$ over $A(\\omega_{\\nu'} - \\omega_\\nu)$.
    Tuning condition (25) for $\\nu$ is $c_\\nu = 0$.
    """
    earth = default_earth(earth)
    md = modes(design, earth)
    w1, w2 = md.omega_nutation, md.omega_precession
    pend = design.m * design.z_M - design.A / earth.R
    b1 = pend + design.H0 / (earth.R * w1)
    b2 = pend + design.H0 / (earth.R * w2)
    return w1, w2, b1 / (design.A * (w2 - w1)), b2 / (design.A * (w1 - w2))


def horizon_kernel(design: GyroPendulum, W, horizon: ScalarLike, earth=None):
    """Exponentially weighted mean of $|a|^2$ per unit circular acceleration at
    `W`, $\\sum_{\\nu\\mu} c_\\nu c_\\mu K_{\\nu\\mu}(W; T)$ [rad^2 per (m/s^2)^2],
    with memory `horizon` $T$ [s] (module docstring). As $T \\to \\infty$ it tends
    to $|G_{acc}|^2 + \\sum_\\nu (c_\\nu/\\Delta_\\nu)^2$ away from the poles; as
    $T \\to 0$, to $2T^2(c_1 + c_2)^2$.
    """
    w1, w2, c1, c2 = modal_coefficients(design, earth)
    T = jnp.asarray(horizon, dtype=jnp.float64)
    W = jnp.asarray(W, dtype=jnp.float64)
    u1, u2 = (W - w1) * T, (W - w2) * T
    DT = (w1 - w2) * T
    k11 = 2 * T**2 / (1 + u1**2)
    k22 = 2 * T**2 / (1 + u2**2)
    # Re K12 = [1 - L(u1) - L(u2) + L(DT)] / (u1 u2 / T^2), L(x) = 1/(1 + x^2):
    # the bracket vanishes with u1 and with u2. Written as u1 * (...) / u2, or
    # symmetrically, whichever divides by the larger of |u1|, |u2|.
    q = 1 + DT**2

    def form(ua, ub, dt):
        ub_safe = jnp.where(ub == 0, 1.0, ub)
        return T**2 * (ua / (1 + ua**2) + (ua + 2 * dt) / (q * (1 + ub**2))) / ub_safe

    use_a = jnp.abs(u2) >= jnp.abs(u1)
    k12 = jnp.where(use_a, form(u1, u2, DT), form(u2, u1, -DT))
    return c1**2 * k11 + c2**2 * k22 + 2 * c1 * c2 * k12


def horizon_mean_squares(
    design: GyroPendulum,
    spectrum,
    earth: Earth | None = None,
    *,
    horizon: ScalarLike | None = DEFAULT_HORIZON,
    n: int = 32,
) -> dict[str, Scalar]:
    """Mean-square acceleration-induced deviation per band [rad^2].

    **Arguments:**

    - `design`: a stable gyro-pendulum.
    - `spectrum`: a `MixedSpectrum` (integrated band by band).
    - `horizon`: $T$ [s], the memory of the exponential average from a
        quasi-steady start (module docstring); `None` gives the stationary variance $\\int |G_{acc}|^2 S$
        (infinite, in truth, when a band holds an uncancelled pole).
    - `n`: Gauss-Legendre nodes per panel (static). Panels are graded towards
        the design's poles (`pole_graded_nodes`), so resonance peaks of width
        $\\sim 1/T$ are resolved wherever they fall; n = 32 agrees with n = 128
        to about 1e-5 relative.

    **Returns:** dict band name -> mean square [rad^2].
    """
    ensure_x64()
    if horizon is None:
        return band_acceleration_variances(design, spectrum, earth, n=n)
    w1, w2, _, _ = modal_coefficients(design, earth)
    T = jnp.asarray(horizon, dtype=jnp.float64)
    out = {}
    for name, band in spectrum.bands.items():
        W, w = pole_graded_nodes(band, jnp.stack([w1, w2]), T, n)
        S = band.psd(W)
        out[name] = jnp.sum(w * S * horizon_kernel(design, W, T, earth))
    return out


# The name before `horizon_mean_squares` (the integral of `horizon_kernel`).
band_mean_squares = horizon_mean_squares


# Breakpoints around a pole, in units of 1/T: the kernel varies on the scale
# Delta ~ 1/T near the pole and like 1/Delta^2 far from it.
_GRADING = (0.0, *(2.0**k for k in range(-1, 14)))
_GL_CACHE = {}


def _gl(n):
    if n not in _GL_CACHE:
        import numpy as np

        _GL_CACHE[n] = np.polynomial.legendre.leggauss(n)
    return tuple(jnp.asarray(a) for a in _GL_CACHE[n])


def pole_graded_nodes(band, poles, horizon, n: int = 64):
    """Quadrature nodes and weights in signed W [rad/s] for $\\int_{band} f\\,dW$
    when f has resonance peaks of width ~1/T at `poles` [rad/s].

    The band's own panels (Gauss-Legendre in ln|W|, both senses) are cut at
    $\\omega_\\nu \\pm g/T$ for a geometric grading g = 1/2 ... 8192, clipped to
    the band: a fixed number of panels (static shapes), placed where the design
    puts its poles, so the peaks are resolved wherever they fall.
    """
    x, wx = _gl(n)
    edges_ln = band._log_panels()
    lo, hi = jnp.exp(edges_ln[0]), jnp.exp(edges_ln[-1])
    offs = jnp.asarray(_GRADING) / horizon
    Ws, ws = [], []
    for sign in (1.0, -1.0):
        # Work on |W| of this sense; poles of the other sense are clipped away.
        p = sign * poles
        cuts = jnp.concatenate(
            [
                jnp.exp(edges_ln),
                (p[:, None] + offs[None, :]).ravel(),
                (p[:, None] - offs[None, :]).ravel(),
            ]
        )
        e = jnp.sort(jnp.clip(cuts, lo, hi))
        a, b = e[:-1], e[1:]
        # Gauss-Legendre in ln|W| on each panel: dW = W d(ln W).
        la, lb = jnp.log(a), jnp.log(b)
        half = (lb - la) / 2
        u = ((la + lb) / 2)[:, None] + half[:, None] * x[None, :]
        Wn = jnp.exp(u)
        Ws.append(sign * Wn.ravel())
        ws.append((half[:, None] * wx[None, :] * Wn).ravel())
    return jnp.concatenate(Ws), jnp.concatenate(ws)


class FrequencyObjective(AbstractObjective):
    """Weighted mean-square acceleration-induced deviation under a mixed
    spectrum, $J = \\sum_b w_b \\overline{|a|^2}_b$ [rad^2] (see
    `horizon_mean_squares`).

    **Arguments:**

    - `spectrum`: a `MixedSpectrum`.
    - `weights`: dict band -> weight >= 0 [-] (default 1 for every band); a band
        missing from the dict has weight 0.
    - `horizon`: averaging horizon $T$ [s] (default 4 h), or `None` (stationary).
    - `n`: quadrature nodes per panel (static).
    - `earth`: the Earth (default `Earth()`).

    Calling it on a design returns $J$; `evaluate(design)` gives $J$ and the
    per-band mean squares, `bands(design)` these alone; `rms(design)`
    $\\sqrt{J}$ [rad] (`AbstractObjective`).
    """

    spectrum: eqx.Module
    weights: dict
    horizon: jax.Array | None
    earth: Earth
    n: int = eqx.field(static=True)

    def __init__(
        self,
        spectrum,
        weights: dict | None = None,
        horizon: ScalarLike | None = DEFAULT_HORIZON,
        n: int = 32,
        earth: Earth | None = None,
    ):
        ensure_x64()
        names = list(spectrum.bands)
        if weights is None:
            weights = {k: 1.0 for k in names}
        unknown = set(weights) - set(names)
        if unknown:
            raise ValueError(
                f"`weights` names bands {sorted(unknown)} that the spectrum does "
                f"not have; its bands are {names}."
            )
        ws = {}
        for k in names:
            w = jnp.asarray(weights.get(k, 0.0), dtype=jnp.float64)
            ws[k] = check(f"weights[{k!r}]", w, jnp.isfinite(w) & (w >= 0), ">= 0")
        if all(
            not isinstance(w, jax.core.Tracer) and float(w) == 0 for w in ws.values()
        ):
            raise ValueError("`weights`: every band has weight 0; nothing to optimise.")
        # Checked only where every weight and band variance is concrete: built
        # under jit (a traced spectrum or weight), the check is skipped rather
        # than mistaken for zero energy.
        parts = [(w, spectrum.bands[k].variance()) for k, w in ws.items()]
        concrete = all(is_concrete(w, v) for w, v in parts)
        if concrete and sum(float(w) * float(v) for w, v in parts) == 0:
            raise ValueError(
                "`spectrum`: the weighted bands carry no energy (all rms are 0); "
                "the objective would be identically zero."
            )
        self.spectrum = spectrum
        self.weights = ws
        self.horizon = None if horizon is None else positive("horizon", horizon, "s")
        self.n = int(n)
        self.earth = default_earth(earth)

    def bands(self, design: GyroPendulum) -> dict[str, Scalar]:
        """Mean square per band [rad^2] (unweighted)."""
        return horizon_mean_squares(
            design, self.spectrum, self.earth, horizon=self.horizon, n=self.n
        )

    def evaluate(self, design: GyroPendulum) -> tuple[Scalar, dict[str, Scalar]]:
        """`(J, bands(design))`: $J$ [rad^2] and the mean square per band."""
        b = self.bands(design)
        J = sum((self.weights[k] * v for k, v in b.items()), jnp.zeros(()))
        return J, b


# --- design spaces: optimise positive quantities through their logarithm ----


class DesignSpace(eqx.Module):
    """Maps an unconstrained vector $\\theta$ to a design: each free field is
    $\\exp$ of a logistic between the logs of its bounds, so every $\\theta$ gives a
    design inside the bounds (no projection, smooth gradients).

    **Arguments:**

    - `base`: the design whose other fields stay fixed.
    - `earth`: the Earth (for $\\sqrt{gR}$ in `z_M/z_26`; default `Earth()`).
    - `bounds`: dict field -> (lower, upper), both > 0, for the free fields
        (any of "z_M", "H0", "A", "C", "m"), e.g.
        `{"z_M": (1e-7, 1e-2), "H0": (0.1, 10.0)}` [SI units of each field].
        Instead of "z_M" one may give "z_M/z_26": $z_M$ relative to the
        fast-gyro tuning (26), $|H_0|/(m\\sqrt{gR})$ [-]. The Schuler valley
        $z_M = z_{\\nu=2}(H_0)$ is then nearly straight along the other axes
        ($z_{\\nu=2}/z_{26} = 1 + O(\\omega_S/\\omega_1)$), which an optimiser
        follows far more easily than the curved valley in $(z_M, H_0)$.
        Instead of "H0" one may give "spin": the rotor spin rate $\\Omega_R$
        [rad/s] of a rotor of axial inertia `rotor_C`, $H_0 = C_R\\Omega_R$
        (`GyroPendulum.from_rotor`); bounds on "A" and "C" bound the rotor and
        housing size.
    - `rotor_C`: the rotor's axial moment of inertia $C_R$ [kg m^2], > 0;
        needed with "spin".

    Every design in the box must be stable, else a `ValueError` (checked at
    the corners, which bound k and H0 for the fields allowed here).
    """

    base: GyroPendulum
    lower: jax.Array
    upper: jax.Array
    earth: Earth
    rotor_C: jax.Array | None
    fields: tuple[str, ...] = eqx.field(static=True)

    def __init__(
        self,
        base: GyroPendulum,
        bounds: dict,
        earth: Earth | None = None,
        rotor_C: ScalarLike | None = None,
    ):
        ensure_x64()
        self.earth = default_earth(earth)
        allowed = ("z_M", "z_M/z_26", "H0", "spin", "A", "C", "m")
        if not bounds:
            raise ValueError("`bounds` is empty: give at least one free field.")
        if "z_M" in bounds and "z_M/z_26" in bounds:
            raise ValueError("`bounds`: give `z_M` or `z_M/z_26`, not both.")
        if "H0" in bounds and "spin" in bounds:
            raise ValueError(
                "`bounds`: give `H0` or `spin` (H0 = rotor_C spin), not both."
            )
        if "spin" in bounds and rotor_C is None:
            raise ValueError(
                "`bounds` has `spin` but `rotor_C` is not given: H0 = rotor_C * spin "
                "needs the rotor's axial moment of inertia [kg m^2]."
            )
        self.rotor_C = (
            None if rotor_C is None else positive("rotor_C", rotor_C, "kg m^2")
        )
        for f, b in bounds.items():
            if f not in allowed:
                raise ValueError(f"`bounds`: {f!r} is not a free field; use {allowed}.")
            lo, hi = (float(x) for x in b)
            if not (0 < lo < hi) or not jnp.isfinite(hi):
                raise ValueError(
                    f"`bounds[{f!r}]` must be 0 < lower < upper < inf, got {b}."
                )
        self.base = base
        self.fields = tuple(bounds)
        self.lower = jnp.log(jnp.array([float(bounds[f][0]) for f in self.fields]))
        self.upper = jnp.log(jnp.array([float(bounds[f][1]) for f in self.fields]))
        self._check_corners()

    def _check_corners(self):
        import itertools

        for corner in itertools.product((0, 1), repeat=len(self.fields)):
            vals = {
                f: float(jnp.exp(self.lower[i] if c == 0 else self.upper[i]))
                for i, (f, c) in enumerate(zip(self.fields, corner, strict=True))
            }
            try:
                d = self.to_design(self._theta_of(corner)).replace()
            except ValueError as err:
                raise ValueError(
                    f"`bounds`: a corner of the box is invalid: {err}"
                ) from err
            if not bool(modes(d, self.earth).stable):
                raise ValueError(
                    f"`bounds`: the design at {vals} is unstable (H0^2 + 4 A k < 0 "
                    "or k <= 0); narrow the bounds to stable designs."
                )

    def _theta_of(self, corner):
        # A point just inside a corner of the box (the logistic never reaches it).
        return jnp.array([-30.0 if c == 0 else 30.0 for c in corner])

    def to_design(self, theta: jax.Array) -> GyroPendulum:
        """$\\theta$ (shape `(len(fields),)`) -> design."""
        logs = self.lower + (self.upper - self.lower) * jax.nn.sigmoid(theta)
        vals = dict(zip(self.fields, jnp.exp(logs), strict=True))
        if "spin" in vals:
            vals["H0"] = self.rotor_C * vals.pop("spin")
        d = self.base
        fixed = [f for f in vals if f != "z_M/z_26"]
        d = eqx.tree_at(
            lambda d: tuple(getattr(d, f) for f in fixed),
            d,
            tuple(vals[f] for f in fixed),
        )
        if "z_M/z_26" in vals:
            z26 = fast_gyro_tuning(d, self.earth)
            d = eqx.tree_at(lambda d: d.z_M, d, vals["z_M/z_26"] * z26)
        return d

    def _coordinate(self, design, f):
        if f == "z_M/z_26":
            return design.z_M / fast_gyro_tuning(design, self.earth)
        if f == "spin":
            return design.H0 / self.rotor_C
        return getattr(design, f)

    def from_design(self, design: GyroPendulum) -> jax.Array:
        """Design -> $\\theta$ (inverse of `to_design`); the design must be inside."""
        logs = jnp.log(jnp.stack([self._coordinate(design, f) for f in self.fields]))
        u = (logs - self.lower) / (self.upper - self.lower)
        u = eqx.error_if(u, (u <= 0) | (u >= 1), "design outside the `bounds` box.")
        return jnp.log(u) - jnp.log1p(-u)


__all__ = [
    "DEFAULT_HORIZON",
    "DesignSpace",
    "FrequencyObjective",
    "band_mean_squares",
    "horizon_kernel",
    "horizon_mean_squares",
    "modal_coefficients",
    "pole_graded_nodes",
]
