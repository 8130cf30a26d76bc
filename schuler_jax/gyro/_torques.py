r"""The torques of real gyro verticals beyond Magnus (1966): damping, erection
and velocity correction (physics.md, section 1b), and the error sources of how
an instrument is built (section 1c: case-referenced damping, drift, the
erection's limits, cut-offs, lag and start-up), written once for the
nonlinear model (8) and linearised for (17).

Each is a torque $M$ about A perpendicular to $e$, so that $H\cdot e = H_0$
stays exact: $\frac{d}{dt}(H\cdot e) = \dot H\cdot e + H\cdot\dot e =
(e\times F + M)\cdot e + H\cdot(H\times e)/A = M\cdot e = 0$. In the
$(e, H)$ form of (8) it enters as $\dot H = e\times F + M$; in the
$(e, \dot e)$ form as $+M\times e$ on the right of (8) (since
$e\times(M\times e) = M$ for $M\perp e$), which leaves the constraint
multiplier $k = A|\dot e|^2 + F\cdot e$ as it is. With $P = I - ee^T$:

- **damping** against the float's angular velocity relative to the
  non-twisting level frame: $M_D = -c\,P[(e\times\dot e) - (n\times\dot n)]$,
  $\dot n = (v - (v\cdot n)n)/|R|$;
- **erection** towards the apparent vertical $n_a = f/|f|$, the direction of
  the specific force $f = \dot v + g(|R|)\,n$ (what a level on the float
  senses): $M_E = -\kappa\,\sigma\,P(e - n_a) = \kappa\,\sigma\,Pn_a$, with the
  saturation $\sigma = \min(1, \delta_0/|P(e - n_a)|)$, so
  $|M_E| = \kappa\min(|P(e - n_a)|, \delta_0)$ ($|P(e - n_a)| = \sin$ of the
  angle between $e$ and $n_a$, the level's reading; physics.md writes the
  chord $|e - n_a|$, equal to third order);
- **velocity correction** from a measured velocity $v_c = s(v + \delta v)$:
  $M_C = H_0 P\dot n_c$, $\dot n_c = (v_c - (v_c\cdot n)n)/|R|$.

**Linearisation** (physics.md 1b), with $e = n + \delta$, $d$ the complex
horizontal deviation in the transported frame and $i\,\cdot = n\times$: a
horizontal torque $M$ enters the horizontal part of (8) as $M\times n = -iM$.
$e\times\dot e - n\times\dot n = n\times\dot\delta + \delta\times\dot n +
O(\delta^2)$, whose horizontal part is $i\dot d$ ($\delta\times\dot n$ is
vertical and $P$ removes it to first order): $M_D \to -ic\dot d$, i.e.
$-c\dot d$ on the right of (17). For the erection, $Pn_a = u_h - (n\cdot n_a)\,
\delta + O(\delta^2)$ with $u_h$ the horizontal part of $n_a$, so
$M_E\times n \to i\kappa\sigma[(n\cdot n_a)d - u_h]$; to first order in the
apparent vertical's tilt, $n\cdot n_a = 1$ and $u_h = \dot v_h/g$:
$+i\kappa\sigma(d - \dot v/g)$ on the right, $-i\kappa d$ on the left and
$-i\kappa\dot v/g$ on the right of (17). $M_C \to -i s(H_0/R)(v + \delta v)$:
the velocity term $i(H_0/R)v$ of (17) becomes $i(1 - s)(H_0/R)v$, and the
measurement error adds $-is(H_0/R)\delta v$. Saturation keeps the same
direction in both models, with $|d - \dot v/g|$ for the linear tilt.

**The error sources of how an instrument is built** (physics.md 1c), each
absent by default (then the torques above are computed exactly as without):

- **Case-referenced damping** (`damping_reference="case"`): a passive damper
  acts against the case, $M_D = -c\,P[(e\times\dot e) - \omega_h]$, with
  $\omega_h = \omega_{case} - (\omega_{case}\cdot n)n$ the horizontal part
  of the case's inertial angular velocity (physics.md: "horizontal part";
  `AbstractMotion.case_angular_velocity`). The difference from the level
  reference is the torque $+c\,P(\omega_h - n\times\dot n)$, to first order
  the horizontal vector $c\,\Omega_{rel}$, $\Omega_{rel} = \omega_h -
  n\times\dot n$, and through $M\times n = -iM$ the forcing
  $-ic\,\Omega_{rel}$ on the right of (17), with
  $(n\times\dot n) = i\dot n = iv/R$ as a complex number:
  $-ic(\omega_h - iv/R)$. The factor $i$: a rotation rate $\Omega$ about a
  horizontal axis tilts the case's vertical at $\Omega\times n = -i\Omega$,
  so the forcing is $c$ times the case's tilt rate, $-ic\Omega_{rel}$: the
  damper drags the float with the case. A roll $\theta$ about the
  forward axis $f$ gives $-ic\dot\theta f$, and well above the precession
  ($H_0W \gg k$) $-iH_0\dot d \approx -ic\dot\theta f$, i.e.
  $d \approx (c/H_0)\theta f$: the axis tilts along the roll axis by
  $c\theta/H_0$ (14 as per degree of roll at the main job's optimum).
  The carrier's own turning (Earth rate, transport, heading) has
  $\omega_h = n\times\dot n$ exactly (the body axes contain $n$), so it
  adds nothing: only roll and pitch drive the gyro. (A damper that also
  resisted the case's yaw $\omega_z = \omega_{case}\cdot n$ about the
  tilted axis would add $c\omega_zP n \approx -c\omega_z\delta$, an
  erection of gain $c\omega_z$ towards $n$; physics.md's damper, against
  the horizontal part only, has none.)
- **Drift** (`GyroDrift`): a torque $M_d\perp e$, $+P M_d$ in $M$; in (17)
  $-im_d$ (module docstring of `_drift`, with the sign of its steady tilt).
- **Erection as built** (physics.md 1c): the levels read the tilt
  $\tau = P(e - n_a)$ along the case's forward and left axes ($f$,
  $l = n\times f$; in (17) $\tau\bar\varphi$ with $\varphi$ the unit
  forward vector as a complex number, forward + i left); each reading is
  clipped to $\pm\delta_a$ (`erection_axis_limit`, a square) and, with a
  lag, filtered, $T_L\dot y = \tau_{f,l} - y$ (`level_lag`; the state $y$
  lives in the case's axes, which is where a level's liquid is); the torque
  is $M_E = -\kappa(t)\,\sigma\,P(y_f f + y_l l)$ (or, without a lag,
  the clipped reading), $\sigma$ the circular limit as above, and the gain
  $\kappa(t) = $ `erection_gain`: the start-up gain for the first
  `startup_duration`, times smooth cut-off gates of the horizontal specific
  force $|\dot v_h|$ and the case's yaw rate $|\omega_{case}\cdot n|$.
  The gain depends on the kinematics and time only, so (17) stays linear in
  $d$ with a time-varying coefficient: $+i\kappa(t)\sigma\,\varphi\,
  \mathrm{clip}(y)$ on the right. Unclipped, unfiltered and uncut it is
  exactly the 1b erection.

`VelocityMeasurementError` is the measurement error $\delta v$ of the corrector's velocity:
a constant bias and a seeded, smooth random noise in geographic axes.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from .._custom_types import ScalarLike, Vector3
from .._frames import as_complex
from .._validate import as_float, check
from ._design import GyroPendulum
from ._noise import gauss_markov_lines, line_fields


class VelocityMeasurementError(eqx.Module):
    r"""The error of the velocity that the corrector measures (physics.md 1b):
    the corrector torque is computed from $v_c = s\,(v + \delta v)$, with $s$
    the design's `velocity_correction` and

    $$\delta v(t) = b + \sum_k c_k e^{iW_kt}\quad\text{(East + i North) [m/s]},$$

    a constant bias $b$ (a log's or GNSS receiver's offset) and a smooth
    multi-sine noise (build a seeded one with `VelocityMeasurementError.gauss_markov`).
    Smooth in time, so every solver (diffrax's, and `FastGyro`, which
    differentiates the forcing in time) integrates it exactly. Time domain
    only: `simulate_linear`, `linear_closed_form`, `simulate_nonlinear`,
    `compare_models` take it as `measurement_error=`; in the frequency domain
    `TransferFunction.measurement` is the response per unit error.

    **Arguments:**

    - `bias`: $b$, East + i North [m/s] (complex, or real for East only).
    - `W`: the noise lines' signed angular frequencies [rad/s], shape `(n,)`.
    - `c`: their complex amplitudes [m/s], shape `(n,)`.

    (Stored as real East/North pairs: `bias` shape `(2,)`, `c` `(n, 2)`.)
    """

    bias: Float[Array, " 2"]
    W: Float[Array, " lines"]
    c: Float[Array, "lines 2"]

    def __init__(self, bias: complex = 0.0, W=(), c=()):
        b = jnp.asarray(bias, dtype=jnp.complex128)
        if b.shape != ():
            raise ValueError(f"`bias` must be a complex scalar, got shape {b.shape}.")
        # Stored as real pairs (East, North): the module travels inside the
        # vector field that diffrax integrates, which warns on complex leaves.
        b = jnp.stack([b.real, b.imag])
        self.bias = check("bias", b, jnp.all(jnp.isfinite(b)), "complex [m/s]")
        self.W, self.c = line_fields(W, c, "m/s")

    @classmethod
    def gauss_markov(
        cls,
        rms: ScalarLike,
        correlation_time: ScalarLike,
        key,
        *,
        bias: complex = 0.0,
        n_lines: int = 64,
        max_frequency: ScalarLike | None = None,
    ) -> "VelocityMeasurementError":
        r"""A seeded realisation of first-order Gauss-Markov noise: isotropic,
        $E|\delta v|^2 = $ `rms`$^2$ and autocorrelation
        $\mathrm{rms}^2 e^{-|\tau|/T}$ (two-sided spectrum
        $\mathrm{rms}^2 T/(\pi(1 + W^2T^2))$).

        Random-frequency multi-sine: the `n_lines` frequencies are stratified
        draws from that (Cauchy) spectrum, cut at `max_frequency` (default
        $20/T$), each line of modulus rms$/\sqrt{n}$ and random phase, so
        every realisation has mean square exactly rms$^2$ and the expected
        autocorrelation is the spectrum's (truncated) characteristic function.

        **Arguments:**

        - `rms`: $\sqrt{E|\delta v|^2}$ [m/s], >= 0.
        - `correlation_time`: $T$ [s], > 0.
        - `key`: a `jax.random` key (the seed).
        - `bias`: the constant part, East + i North [m/s].
        - `n_lines`: number of lines (static).
        - `max_frequency`: the cut [rad/s] (default $20/T$).
        """
        rms = as_float("rms", rms)
        rms = check("rms", rms, jnp.isfinite(rms) & (rms >= 0), ">= 0 m/s")
        W, c = gauss_markov_lines(
            rms,
            correlation_time,
            key,
            n_lines=n_lines,
            max_frequency=max_frequency,
        )
        return cls(bias=bias, W=W, c=c)

    def is_zero(self) -> bool:
        """Whether the error is concretely zero (no bias, every line's
        amplitude zero); False where it cannot tell (traced values)."""
        try:
            return not (bool(jnp.any(self.bias != 0)) or bool(jnp.any(self.c != 0)))
        except jax.errors.ConcretizationTypeError:
            return False

    def zero(self) -> "VelocityMeasurementError":
        """The same error with bias and amplitudes zero (an exact measurement
        with this error's pytree structure, so that a run with it and a run
        with the error batch under one `jax.vmap`)."""
        return eqx.tree_at(
            lambda m: (m.bias, m.c),
            self,
            (jnp.zeros_like(self.bias), jnp.zeros_like(self.c)),
        )

    def east_north(self, t: ScalarLike) -> Complex[Array, ""]:
        r"""$\delta v(t)$, East + i North [m/s]."""
        t = jnp.asarray(t, dtype=float)
        ph = self.W * t
        c = jax.lax.complex(self.c[:, 0], self.c[:, 1])
        lines = jnp.sum(c * jax.lax.complex(jnp.cos(ph), jnp.sin(ph)))
        return jax.lax.complex(self.bias[0], self.bias[1]) + lines

    def inertial(self, t: ScalarLike, east: Vector3, north: Vector3) -> Vector3:
        """$\\delta v(t)$ as an inertial 3-vector [m/s], from the local East and
        North unit vectors at A."""
        z = self.east_north(t)
        return z.real * east + z.imag * north


def _saturation(t2, limit):
    """The factor $\\sigma = \\min(1, \\delta_0/|t|)$ from $|t|^2$ = `t2`,
    with finite derivatives everywhere (also at $t = 0$ and $\\delta_0 = \\infty$)."""
    sat = t2 > limit**2
    lim = jnp.where(sat, limit, 1.0)
    return jnp.where(sat, lim / jnp.sqrt(jnp.where(sat, t2, 1.0)), 1.0)


# --- what the torques need of the motion beyond (8)'s and (17)'s kinematics --

# The time-only inputs, in this order, that the built instrument's torques
# need (`extras`), and their sizes in (8) (inertial 3-vectors) and in (17)
# (complex numbers as pairs; the yaw rate real).
_EXTRA_SIZES = {
    "nonlinear": {"t": 1, "omega": 3, "forward": 3, "drift": 3},
    "linear": {"t": 1, "omega": 3, "forward": 2, "drift": 2},
}


def extras(design: GyroPendulum, drift=None) -> tuple[str, ...]:
    """The names of the time-only inputs the torques need beyond the models'
    own kinematics (static: from which fields are `None`, the damping
    reference and whether there is a drift): `"t"` for a start-up mode,
    `"omega"` (the case's angular velocity) for case-referenced damping or a
    turn-rate cut-off, `"forward"` (the case's axes) for an axis limit or a
    level lag, `"drift"` for a `GyroDrift`. Empty for the ideal instrument of
    physics.md 1b: then the models are exactly what they were without."""
    d = design
    names = []
    if d.startup_erection is not None:
        names.append("t")
    if d.damping_reference == "case" or d.erection_cutoff_turn_rate is not None:
        names.append("omega")
    if d.erection_axis_limit is not None or d.level_lag is not None:
        names.append("forward")
    if drift is not None:
        names.append("drift")
    return tuple(names)


def extras_size(names: tuple[str, ...], model: str) -> int:
    """The length of the packed extras of `names` in `model`'s kinematics."""
    return sum(_EXTRA_SIZES[model][k] for k in names)


def unpack_extras(names: tuple[str, ...], model: str, packed) -> dict:
    """The extras `names` from their packed array (`extras_size` long)."""
    out, i = {}, 0
    for k in names:
        size = _EXTRA_SIZES[model][k]
        out[k] = packed[i] if k == "t" else packed[i : i + size]
        i += size
    return out


# --- the erection as it is built (physics.md 1c), both models ---------------


# The logistic's argument at the switch's ends, (1 -+ w) times its threshold:
# there it is 0.99 and 0.01 (ln 99).
_LOGIT_99 = math.log(99.0)


def _switch(x, width: float):
    """A smooth switch from 1 (x << 0) to 0 (x >> 0), 0.99 at x = -w and 0.01
    at x = +w: a logistic, analytic (so objectives through it are smooth in
    every parameter, and finite differences converge), and 1 or 0 to
    round-off a few widths away (1 - 1e-15 at x = -7.5 w)."""
    return jax.nn.sigmoid(-_LOGIT_99 * x / width)


def _cutoff(x2, threshold, width: float):
    r"""The cut-off gate from the squared reading `x2`: the switch in
    $(x/x_c)^2 - 1$ with the width $2w$, i.e. 0.99 at $x \approx (1 - w)x_c$
    and 0.01 at $x \approx (1 + w)x_c$, and smooth at $x = 0$ too (no square
    root); exactly 1 for $x_c = \infty$, with finite derivatives there."""
    inf = jnp.isinf(threshold)
    r2 = jnp.where(inf, 0.0, x2 / jnp.where(inf, 1.0, threshold) ** 2)
    return jnp.where(inf, 1.0, _switch(r2 - 1.0, 2.0 * width))


def erection_gain(design: GyroPendulum, t, fh2, yaw):
    r"""The erection's gain at this instant [N m/rad]:
    $\kappa(t)\,g_f\,g_r$, with the start-up gain
    $\kappa(t) = \kappa + (\kappa_s - \kappa)\,s(t/T_s - 1)$
    (`startup_erection` $\kappa_s$ for the first `startup_duration` $T_s$
    after $t = 0$; $s$ the switch `_switch` of width $w$ =
    `erection_switch_width`: 0.99 at $(1 - w)T_s$, 0.01 at $(1 + w)T_s$) and
    the cut-off gates $g_f$ of the horizontal specific force
    ($|\dot v_h|^2$ = `fh2` [m^2/s^4]) and $g_r$ of the case's yaw rate
    (`yaw` [rad/s]) (`_cutoff`). Time-varying and nonnegative, a function of
    the kinematics only: (17) with it is still linear in $d$."""
    d, w = design, design.erection_switch_width
    kappa = d.erection
    if d.startup_erection is not None:
        assert d.startup_duration is not None  # both or neither (constructor)
        s = _switch(t / d.startup_duration - 1.0, w)
        kappa = kappa + (d.startup_erection - kappa) * s
    if d.erection_cutoff_acceleration is not None:
        kappa = kappa * _cutoff(fh2, d.erection_cutoff_acceleration, w)
    if d.erection_cutoff_turn_rate is not None:
        kappa = kappa * _cutoff(yaw**2, d.erection_cutoff_turn_rate, w)
    return kappa


def _has_gain_logic(design: GyroPendulum) -> bool:
    return (
        design.startup_erection is not None
        or design.erection_cutoff_acceleration is not None
        or design.erection_cutoff_turn_rate is not None
    )


def _axis_clip(design: GyroPendulum, x, y):
    """The levels' readings along the case's forward and left axes, each
    clipped to $\\pm\\delta_a$ (`erection_axis_limit`; unchanged without)."""
    lim = design.erection_axis_limit
    if lim is None:
        return x, y
    return jnp.clip(x, -lim, lim), jnp.clip(y, -lim, lim)


def _apparent_tilt(earth, kin, e):
    """$P(e - n_a)$, the tilt of the axis from the apparent vertical
    $n_a = f/|f|$, $f = \\dot v + g(r)n$ (none in free fall)."""
    n, r, vdot = kin[:3], kin[3], kin[4:7]
    f = vdot + (earth.mu / r**2) * n
    ff = jnp.dot(f, f)
    n_a = f / jnp.sqrt(jnp.where(ff > 0, ff, 1.0))
    x = e - n_a
    return x - jnp.dot(x, e) * e


def level_reading(earth, kin, e: Vector3, forward: Vector3) -> Float[Array, " 2"]:
    r"""What the levels read in (8) [rad]: the tilt $P(e - n_a)$ along the
    case's forward and left ($n\times$ forward) axes (the input of the
    level's lag, $T_L\dot y = \tau - y$)."""
    n = kin[:3]
    tilt = _apparent_tilt(earth, kin, e)
    return jnp.stack([jnp.dot(tilt, forward), jnp.dot(tilt, jnp.cross(n, forward))])


def linear_level_reading(d, vdot, g_a, forward) -> Complex[Array, ""]:
    r"""What the levels read in (17) [rad]: $\tau = d - \dot v/g_a$ in the
    case's axes, forward + i left, $\tau\bar\varphi$ ($\varphi$ = `forward`,
    the unit forward vector as a complex number in the frame of $d$)."""
    tau = d - vdot / jax.lax.complex(g_a, jnp.zeros_like(g_a))
    return tau * jnp.conj(forward)


def torque_from(
    design: GyroPendulum,
    earth,
    kin: Float[Array, " 13"],
    e: Vector3,
    w: Vector3,
    extra: dict | None = None,
    level: Float[Array, " 2"] | None = None,
) -> Vector3:
    r"""The torque of damping, erection, velocity correction and drift about A
    (module docstring) [N m], perpendicular to `e`.

    **Arguments:**

    - `design`: the `GyroPendulum` (its `damping` and `damping_reference`,
        `erection` and how it is built, `velocity_correction`, `H0`).
    - `earth`: the `Earth` (for $g(r) = \mu/r^2$).
    - `kin`: the packed kinematics of (8), $(n, |R|, \dot v, v, \delta v)$
        (`schuler_jax.gyro._nonlinear.kinematics`).
    - `e`: the unit axis.
    - `w`: the axis's angular velocity perpendicular to it, $e\times\dot e$
        [1/s].
    - `extra`: the unpacked extras (`extras`): `"t"` [s], `"omega"` the
        case's angular velocity [rad/s], `"forward"` its forward axis,
        `"drift"` the drift torque [N m] (inertial, horizontal).
    - `level`: the levels' filtered reading (forward, left) [rad] with a
        `level_lag`, else `None`.
    """
    n, r, vdot, v, dv = kin[:3], kin[3], kin[4:7], kin[7:10], kin[10:13]
    d = design
    extra = {} if extra is None else extra

    def perp(x):  # (I - e e^T) x
        return x - jnp.dot(x, e) * e

    ndot = (v - jnp.dot(v, n) * n) / r
    if d.damping_reference == "case":
        # Against the case's horizontal angular velocity (physics.md 1c).
        om = extra["omega"]
        reference = om - jnp.dot(om, n) * n
    else:
        reference = jnp.cross(n, ndot)
    M_D = -d.damping * perp(w - reference)
    tilt = _apparent_tilt(earth, kin, e)
    if "forward" in extra:
        fwd = extra["forward"]
        left = jnp.cross(n, fwd)
        if level is None:
            x, y = jnp.dot(tilt, fwd), jnp.dot(tilt, left)
            cx, cy = _axis_clip(d, x, y)
            # Unclipped, exactly the tilt (the added vector is zero).
            tilt = tilt + perp((cx - x) * fwd + (cy - y) * left)
        else:
            cx, cy = _axis_clip(d, level[0], level[1])
            tilt = perp(cx * fwd + cy * left)
    sigma = _saturation(jnp.dot(tilt, tilt), d.erection_limit)
    if _has_gain_logic(d):
        vdot_h = vdot - jnp.dot(vdot, n) * n
        yaw = jnp.dot(extra["omega"], n) if "omega" in extra else jnp.zeros(())
        gain = erection_gain(d, extra.get("t"), jnp.dot(vdot_h, vdot_h), yaw)
        M_E = -gain * sigma * tilt
    else:
        M_E = -d.erection * sigma * tilt
    v_c = d.velocity_correction * (v + dv)
    M_C = d.H0 * perp((v_c - jnp.dot(v_c, n) * n) / r)
    M = M_D + M_E + M_C
    if "drift" in extra:
        M = M + perp(extra["drift"])
    return M


def linear_torque(
    design: GyroPendulum,
    d,
    d_dot,
    v,
    vdot,
    dv,
    g_a,
    r,
    extra: dict | None = None,
    level=None,
) -> Complex[Array, ""]:
    r"""What the torques add to the right-hand side of (17), $A\ddot d = \ldots$
    (module docstring) [N m]:
    $-c\dot d + i\kappa\sigma(d - \dot v/g_a) - is(H_0/r)(v + \delta v)$, all
    complex in the transported frame; `g_a` [m/s^2] is the radial specific
    force ($g$ in (17)) and `r` [m] the radius ($R$ in (17)). With how the
    instrument is built (`extra`, complex in the same frame: `"omega"` the
    case's horizontal angular velocity and `"yaw"` its vertical part,
    `"forward"` the case's unit forward axis, `"drift"` the drift torque,
    `"t"`; `level` the levels' filtered reading, forward + i left): the gain
    `erection_gain`, the axis limit, the lag, $-ic(\omega_{case} - iv/r)$ for
    a case-referenced damper and $-im_d$ for the drift.
    """
    des = design
    extra = {} if extra is None else extra
    tau = d - vdot / jax.lax.complex(g_a, jnp.zeros_like(g_a))
    if "forward" in extra:
        phi = extra["forward"]
        tb = tau * jnp.conj(phi) if level is None else level
        cx, cy = _axis_clip(des, tb.real, tb.imag)
        c = jax.lax.complex(cx, cy)
        # Unclipped and without lag, exactly tau (the added term is zero).
        tau = tau + phi * (c - tb) if level is None else phi * c
    sigma = _saturation(tau.real**2 + tau.imag**2, des.erection_limit)
    damping = jax.lax.complex(-des.damping, jnp.zeros_like(des.damping)) * d_dot
    if _has_gain_logic(des):
        yaw = extra.get("yaw", jnp.zeros(()))
        gain = erection_gain(des, extra.get("t"), vdot.real**2 + vdot.imag**2, yaw)
    else:
        gain = des.erection
    erection = 1j * jax.lax.complex(gain * sigma, jnp.zeros_like(sigma)) * tau
    corr = -des.velocity_correction * des.H0 / r
    correction = 1j * jax.lax.complex(corr, jnp.zeros_like(corr)) * (v + dv)
    total = damping + erection + correction
    if des.damping_reference == "case":
        # c P(omega_case,h - n x ndot) -> -i c (omega_h - i v/r): the case's
        # tilt rate relative to the level frame drives the gyro.
        rel = extra["omega"] - 1j * v / jax.lax.complex(r, jnp.zeros_like(r))
        total = total - 1j * as_complex(des.damping) * rel
    if "drift" in extra:
        total = total - 1j * extra["drift"]
    return total


__all__ = [
    "VelocityMeasurementError",
    "erection_gain",
    "extras",
    "level_reading",
    "linear_level_reading",
    "linear_torque",
    "torque_from",
    "unpack_extras",
]
