"""The linear model (17) in closed form: the general solution (22) with its
decomposition (24) into free oscillation, velocity term and the two
acceleration terms, by quadrature of the forcing (complex modes with damping).
"""

import math
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Complex, Float

from .._complex import cdiv, cexpi, cscale
from .._frames import as_complex, cis
from .._quadrature import gauss_legendre, panel_nodes
from .._validate import is_concrete
from .._x64 import ensure_x64
from ..carrier import AbstractMotion
from ._arguments import check_arguments
from ._closed_forms import modes
from ._design import GyroPendulum
from ._drift import GyroDrift
from ._initial import quasi_steady_state
from ._linear import (
    LinearModelWarning,
    _east_north_kinematics,
    _free_amplitudes,
    _has_own_horizontal,
    _modal_amplitudes,
    _require_stable,
    _unstable_message,
    linear_extra_kinematics,
)
from ._response import acceleration_brackets
from ._torques import VelocityMeasurementError, unpack_extras

# --- closed form (22)/(24) --------------------------------------------------

# Gauss-Legendre nodes per panel of the quadrature of (22)-(24).
_GL_N = 8
_GL_X, _GL_W = gauss_legendre(_GL_N)


class ClosedFormSolution(eqx.Module):
    """The general solution of (17) by quadrature, Magnus (1966), (22)-(24),
    with the complex modes of the damped, erected instrument (physics.md 1b).

    **Fields:** `ts` [s]; `d` (eq. (22)) [rad]; and the terms of (24), whose sum
    equals `d` when $v\\cdot n = 0$ (no heave): `free_term`, `velocity_term`
    ($i(1 - s)H_0v/(R(k - i\\kappa))$), `acceleration_term_1` (nutation bracket
    $m z_M - A/R - i\\kappa/g + (1 - s)H_0/(R\\omega_1)$), `acceleration_term_2`
    (precession bracket, zero at the $\\nu = 2$ tuning of an undamped design),
    `acceleration_term` = their sum, `measurement_term`, the response to
    the corrector's velocity measurement error $\\delta v$ (zero without a
    `measurement_error`), `drift_term`, the response to the drift torque
    $-im_d$ (zero without a `drift`), and `case_term`, the response to a
    case-referenced damper's forcing $-ic(\\omega_{case} - iv/R)$ (zero for
    `damping_reference="level"`) [rad]. `d` is the sum of all terms.
    """

    ts: Float[Array, " times"]
    d: Complex[Array, " times"]
    free_term: Complex[Array, " times"]
    velocity_term: Complex[Array, " times"]
    acceleration_term_1: Complex[Array, " times"]
    acceleration_term_2: Complex[Array, " times"]
    acceleration_term: Complex[Array, " times"]
    measurement_term: Complex[Array, " times"]
    drift_term: Complex[Array, " times"]
    case_term: Complex[Array, " times"]


def default_panels(design, motion, ts, earth=None, resolution=math.pi / 2) -> int:
    """Gauss-Legendre panels per save interval so that each panel spans at most
    `resolution` rad of the fastest mode, its decay included (eager helper;
    needs concrete values)."""
    earth = motion.earth if earth is None else earth
    md = modes(design, earth)
    w = max(abs(complex(md.root_nutation)), abs(complex(md.root_precession)))
    dt = float(np.max(np.diff(np.asarray(ts, dtype=np.float64))))
    return max(4, int(math.ceil(dt * w / resolution)))


# Panels per block of the quadrature's scan: the kinematics of one block
# (8 nodes per panel) are the only node arrays held
# at a time, so memory stays bounded for an hour of a 450 rad/s gyro
# (about 8e6 nodes), where evaluating all nodes at once needed over 24 GB.
_BLOCK_PANELS = 2048


def _blocks(panels: int) -> tuple[int, int]:
    """`(blocks, per_block)` for `panels` panels per save interval: one block
    up to `_BLOCK_PANELS`, else the fewest equal blocks of at most that many
    (the panel count is rounded up to a multiple of the block count)."""
    nb = max(1, -(-panels // _BLOCK_PANELS))
    return nb, -(-panels // nb)


def _integration_matrix(x: np.ndarray) -> np.ndarray:
    """$S_{ij} = \\int_{-1}^{x_i} L_j(\\xi)\\,d\\xi$ for the Lagrange basis $L_j$ on
    the nodes `x`: $\\int_{-1}^{x_i} p = \\sum_j S_{ij} p(x_j)$, exact for
    polynomials of degree below `len(x)` (the integral of the interpolant)."""
    n = len(x)
    eye = np.eye(n)
    S = np.empty((n, n))
    for j in range(n):
        coeffs = np.polynomial.polynomial.polyfit(x, eye[j], n - 1)
        anti = np.polynomial.polynomial.polyint(coeffs, lbnd=-1.0)
        S[:, j] = np.polynomial.polynomial.polyval(x, anti)
    return S


_GL_S = _integration_matrix(_GL_X)


def _psi_at_nodes(psi_start, lo, hi, twist):
    """$\\psi$ at the quadrature nodes of consecutive panels `[lo, hi]`,
    $\\psi = \\psi_{start} - \\int_{lo_0}^{t} w_z$, from the twist $w_z$ at the
    same nodes, `twist` `(panels, 8)`: each panel's integral by its
    Gauss-Legendre rule, accumulated, plus the integral of the degree-7
    interpolant from the panel's start to each node (`_GL_S`). The twist varies
    on the motion's time scale, far slower than the panels, so both are exact
    to round-off. Returns the nodes' $\\psi$ and $\\psi$ at the last panel's end."""
    half = ((hi - lo) / 2)[:, None]
    per_panel = half[:, 0] * (twist @ jnp.asarray(_GL_W))
    cum = jnp.cumsum(per_panel)
    start = jnp.concatenate([jnp.zeros((1,)), cum[:-1]])
    part = half * (twist @ jnp.asarray(_GL_S).T)
    return psi_start - (start[:, None] + part), psi_start - cum[-1]


def linear_closed_form(
    design: GyroPendulum,
    motion: AbstractMotion,
    ts: Float[Array, " times"],
    *,
    d0: complex | None = None,
    d0_dot: complex | None = None,
    panels: int | None = None,
    measurement_error: VelocityMeasurementError | None = None,
    allow_unstable: bool = False,
    drift: GyroDrift | None = None,
) -> ClosedFormSolution:
    """The general solution (22) of Magnus (1966) eq. (17), and its split (24),
    by composite 8-point Gauss-Legendre quadrature of the forcing.

    $d = e^{i\\omega_1 t}[d_{10} + \\frac{i}{A(\\omega_2 - \\omega_1)}\\int_0^t f e^{-i\\omega_1\\tau}d\\tau]
    + e^{i\\omega_2 t}[d_{20} + \\frac{i}{A(\\omega_1 - \\omega_2)}\\int_0^t f e^{-i\\omega_2\\tau}d\\tau]$.

    With damping and erection (physics.md 1b) this holds as printed with the
    complex roots $\\omega_\\nu$ of $A\\omega^2 - (H_0 + ic)\\omega - (k - i\\kappa) = 0$
    (variation of constants needs only $\\omega_1 \\ne \\omega_2$) and the
    forcing $f = (m z_M - A/R - i\\kappa/g)\\dot v + i(1 - s)(H_0/R)v -
    is(H_0/R)\\delta v$. The split (24) follows by integrating the velocity part
    by parts: its steady part is $-i(1 - s)(H_0/R)v/(A\\omega_1\\omega_2) =
    i(1 - s)H_0v/(R(k - i\\kappa))$ and the brackets become
    $m z_M - A/R - i\\kappa/g + (1 - s)H_0/(R\\omega_\\nu)$
    (`acceleration_brackets`). A decaying mode's integral is propagated from
    save time to save time ($e^{i\\omega(t_j - \\tau)}$, bounded), never as
    $e^{-i\\omega\\tau}$, which would overflow. The erection is linear here:
    a finite `erection_limit` is the time domain's (`simulate_linear`), and a
    `LinearModelWarning` says so if the tilt $|d - \\dot v/g|$ at the save
    times exceeds it. So is the erection as it is built (physics.md 1c:
    `erection_axis_limit`, the cut-offs, the level's lag, the start-up gain):
    this closed form has constant coefficients and leaves them out, with a
    `LinearModelWarning` naming them; `simulate_linear` carries them. The
    damping reference and the drift are forcings and are exact here:
    $f$ gains $-ic(\\omega_{case} - iv/R)$ (`damping_reference="case"`) and
    $-im_d$ (a `drift`), each with its own term.

    **Arguments:**

    - `ts`: increasing save times [s]; `ts[0]` is the initial time.
    - `d0`, `d0_dot`: initial state (default: `quasi_steady_state`).
    - `panels`: quadrature panels per save interval (static). Default: enough
        for a quarter period of the fastest mode per panel (`default_panels`),
        which needs concrete (not traced) design and times; pass it under
        `jit`/`vmap`. Also resolve the motion's own time scales (e.g. roll).
        The panels are evaluated in blocks of at most 2048 (a scan), so memory
        stays bounded for long spans; above 2048 the count is rounded up to a
        multiple of the block count. One hour of `ship_scenario()` takes 36 s
        at 30 rad/s and 6.5 min at 450 rad/s (8e6 nodes) on 2 cores.
    - `measurement_error`: the corrector's velocity measurement error
        (`VelocityMeasurementError`), or `None`.
    - `allow_unstable`: evaluate an unstable design's solution anyway.
    - `drift`: a disturbing torque on the gyro (`GyroDrift`), or `None`.

    **Returns:** a `ClosedFormSolution`.
    """
    check_arguments(design=design, motion=motion, ts=ts)
    ensure_x64()
    ts = jnp.asarray(ts, dtype=jnp.float64)
    _, ok = _require_stable(design, motion.earth, allow_unstable)
    if is_concrete(ok) and not bool(ok):
        raise ValueError(_unstable_message(design, motion.earth))
    if panels is None:
        panels = default_panels(design, motion, ts)
    if design.has_erection_logic:
        warnings.warn(
            "`linear_closed_form` has constant coefficients: it leaves out how "
            "the erection is built (here "
            + ", ".join(
                f
                for f in (
                    "erection_axis_limit",
                    "erection_cutoff_acceleration",
                    "erection_cutoff_turn_rate",
                    "level_lag",
                    "startup_erection",
                )
                if getattr(design, f) is not None
            )
            + ") and uses the linear gain `erection`; `simulate_linear` and "
            "`simulate_nonlinear` carry them.",
            LinearModelWarning,
            stacklevel=2,
        )
    out = _linear_closed_form(
        design, motion, ts, d0, d0_dot, panels, measurement_error, allow_unstable, drift
    )
    _warn_if_saturated(design, motion, out)
    return out


def _warn_if_saturated(design, motion, cf: ClosedFormSolution) -> None:
    """Warn (eagerly) where the linear erection of the closed form exceeds a
    finite `erection_limit` at the save times."""
    lim = design.erection_limit
    if not is_concrete(lim, cf.d) or not np.isfinite(float(lim)):
        return
    if float(design.erection) == 0:
        return
    vdot = jax.vmap(motion.horizontal)(cf.ts).vdot
    tilt = float(jnp.max(jnp.abs(cf.d - vdot / as_complex(motion.earth.g))))
    if tilt > float(lim):
        warnings.warn(
            f"the erection's tilt |d - vdot/g| reached {tilt:.3g} rad, above "
            f"`erection_limit` = {float(lim):.3g} rad: the closed form uses the "
            "linear gain; `simulate_linear` or `simulate_nonlinear` carry the "
            "saturation.",
            LinearModelWarning,
            stacklevel=3,
        )


def _cumulative(per, w, T):
    """$e^{i\\omega T_j}\\int_0^{T_j} g(\\tau) e^{-i\\omega\\tau}d\\tau$ at the save
    times, as $(\\cos\\Re\\omega T_j + i\\sin\\Re\\omega T_j)\\,D_j$ with
    $D_j = \\int_0^{T_j} g\\,e^{-i\\Re\\omega\\tau}e^{-\\Im\\omega(T_j - \\tau)}d\\tau$: the
    phase relative to $t_0$ as in the undamped form, the decay relative to the
    save time, so nothing overflows. Returns $D_j$ (the caller applies the
    phase, as (22) does) from `per`, the save intervals' own integrals
    $p_j = \\int_{T_{j-1}}^{T_j} g\\,e^{-i\\Re\\omega\\tau}e^{-\\Im\\omega(T_j - \\tau)}d\\tau$.

    $D_j = e^{-\\Im\\omega\\,\\Delta_j}D_{j-1} + p_j$ is a recursion; for a real
    $\\omega$ it is the cumulative sum of the undamped formula, whose values are
    taken there, bit for bit (the recursion is the same sum in another order),
    while derivatives always come from the recursion (a straight-through
    combination: exact at zero damping too).
    """
    legacy = jnp.concatenate([jnp.zeros((1,), per.dtype), jnp.cumsum(per)])
    step = jnp.exp(-w.imag * jnp.diff(T))

    def body(acc, x):
        p, r = x
        acc = cscale(acc, r) + p
        return acc, acc

    _, rec = jax.lax.scan(body, jnp.zeros((), per.dtype), (per, step))
    rec = jnp.concatenate([jnp.zeros((1,), per.dtype), rec])
    value = jnp.where(w.imag == 0, legacy, rec)
    return jax.lax.stop_gradient(value) + (rec - jax.lax.stop_gradient(rec))


@eqx.filter_jit
def _linear_closed_form(
    design, motion, ts, d0, d0_dot, panels, measurement_error, allow_unstable, drift
):
    earth = motion.earth
    md, ok = _require_stable(design, earth, allow_unstable)
    A = eqx.error_if(
        design.A, ~ok, "`design` is not stable: (17) has no bounded solution."
    )
    design = eqx.tree_at(lambda d: d.A, design, A)
    w1, w2 = md.root_nutation, md.root_precession
    R, H0, g = earth.R, design.H0, earth.g
    sv = design.velocity_correction
    t0 = ts[0]
    qd0, qd0_dot = quasi_steady_state(design, motion, t0)
    d0 = qd0 if d0 is None else jnp.asarray(d0, dtype=jnp.complex128)
    d0_dot = qd0_dot if d0_dot is None else jnp.asarray(d0_dot, dtype=jnp.complex128)

    own = _has_own_horizontal(motion)
    pend = design.m * design.z_M - design.A / R
    q = design.uncorrected_H0
    Af = design.A
    ws = (w1, w2)
    nb, per_block = _blocks(panels)
    panels = nb * per_block
    # The forcings of how the instrument is built that are exact here: the
    # drift and a case-referenced damper (the erection's logic is not).
    case = design.damping_reference == "case"
    names = (("omega",) if case else ()) + (("drift",) if drift is not None else ())

    def block(psi_start, a_, b_, k):
        """One block of `per_block` panels of the save interval [a_, b_]: the
        forcings at its nodes and their integrals against each mode's
        $e^{-i\\Re\\omega(\\tau - t_0)}e^{-\\Im\\omega(b_ - \\tau)}$."""
        frac = (k * per_block + jnp.arange(per_block + 1)).astype(jnp.float64) / panels
        edges = a_ + (b_ - a_) * frac
        lo, hi = edges[:-1], edges[1:]
        nodes, wts = panel_nodes(lo, hi, _GL_N)
        flat = nodes.reshape(-1)
        if own:
            hks = jax.vmap(motion.horizontal)(flat)
            v, vdot = hks.v.reshape(nodes.shape), hks.vdot.reshape(nodes.shape)
            rot = cis(-hks.psi).reshape(nodes.shape)
            psi_end = psi_start
        else:
            v_en, a_en, wz = jax.vmap(lambda t: _east_north_kinematics(motion, t))(flat)
            psi, psi_end = _psi_at_nodes(psi_start, lo, hi, wz.reshape(nodes.shape))
            rot = cis(-psi)
            vdot = rot * a_en.reshape(nodes.shape)
            v = rot * v_en.reshape(nodes.shape)
        # (m z_M - A/R - i kappa/g) vdot + i (1 - s)(H0/R) v; the erection's
        # part is added separately, so that without it f is the undamped one
        # exactly.
        f = as_complex(pend) * vdot + 1j * as_complex(q / R) * v
        f_erect = -1j * as_complex(design.erection / g) * vdot
        if measurement_error is not None:
            dv_en = jax.vmap(measurement_error.east_north)(flat).reshape(nodes.shape)
            f_meas = -1j * as_complex(sv * H0 / R) * (rot * dv_en)
        else:
            f_meas = jnp.zeros_like(f)
        forced = []
        if names:
            ex = jax.vmap(lambda t: linear_extra_kinematics(motion, t, names, drift))(
                flat
            )
            raw = unpack_extras(names, "linear", ex.T)
            if case:
                w_h = rot * jax.lax.complex(raw["omega"][0], raw["omega"][1]).reshape(
                    nodes.shape
                )
                rel = w_h - 1j * v / as_complex(R)
                forced.append(-1j * as_complex(design.damping) * rel)
            if drift is not None:
                m_d = jax.lax.complex(raw["drift"][0], raw["drift"][1])
                forced.append(-1j * rot * m_d.reshape(nodes.shape))
        f_all = f + f_erect + f_meas + sum(forced, jnp.zeros_like(f))
        tau = nodes - t0
        sums = []
        for w in ws:
            kern = as_complex(wts) * cscale(
                cis(-w.real * tau), jnp.exp(-w.imag * (b_ - nodes))
            )
            sums += [jnp.sum(kern * g_) for g_ in (f_all, vdot, f_meas, *forced)]
        return psi_end, jnp.stack(sums)

    def interval(psi_start, ab):
        a_, b_ = ab

        def body(psi, k):
            return block(psi, a_, b_, k)

        psi_end, sums = jax.lax.scan(body, psi_start, jnp.arange(nb))
        return psi_end, jnp.sum(sums, axis=0)

    # psi is carried through the panels from the nodes' own twist: the
    # motion's `psi` would do at the save times too, but a `Composite`'s is
    # first order in its offsets (1e-11 rad for a 10 m, 10 s roll).
    psi0 = jnp.zeros(()) if own else motion.psi(t0)
    _, per = jax.lax.scan(interval, psi0, (ts[:-1], ts[1:]))
    T = ts - t0
    n_f = 3 + int(case) + int(drift is not None)
    (I1, V1, M1, *F1), (I2, V2, M2, *F2) = (
        tuple(_cumulative(per[:, n_f * i + j], w, T) for j in range(n_f))
        for i, w in enumerate(ws)
    )

    # e^{i w T} = cis(Re w T) e^{-Im w T}: phases as (22), decays applied to
    # the initial amplitudes here and inside `_cumulative`.
    p1, p2 = cis(w1.real * T), cis(w2.real * T)
    dec1, dec2 = jnp.exp(-w1.imag * T), jnp.exp(-w2.imag * T)
    c1 = 1j * cdiv(jnp.ones((), jnp.complex128), as_complex(Af) * (w2 - w1))
    c2 = 1j * cdiv(jnp.ones((), jnp.complex128), as_complex(Af) * (w1 - w2))
    d10, d20 = _modal_amplitudes(d0, d0_dot, w1, w2)
    d = p1 * (cscale(d10, dec1) + c1 * I1) + p2 * (cscale(d20, dec2) + c2 * I2)
    # (24): integrate the velocity part by parts (valid when d(v)/dt = vdot in
    # the transported frame, i.e. v.n = 0).
    hk_s = jax.vmap(motion.horizontal)(ts)
    v0 = hk_s.v[0]
    s10, s20 = _free_amplitudes(design, earth, d0, d0_dot, v0, w1, w2)
    free = s10 * cexpi(w1, T) + s20 * cexpi(w2, T)
    vel = -1j * cdiv(as_complex(q), as_complex(Af * R) * w1 * w2) * hk_s.v
    B1, B2 = acceleration_brackets(design, earth)
    acc1 = 1j * p1 * cdiv(B1, as_complex(Af) * (w2 - w1)) * V1
    acc2 = 1j * p2 * cdiv(B2, as_complex(Af) * (w1 - w2)) * V2
    meas = p1 * c1 * M1 + p2 * c2 * M2
    forced = [p1 * c1 * a + p2 * c2 * b for a, b in zip(F1, F2, strict=True)]
    zero = jnp.zeros_like(d)
    case_term = forced.pop(0) if case else zero
    drift_term = forced.pop(0) if drift is not None else zero
    return ClosedFormSolution(
        ts=ts,
        d=d,
        free_term=free,
        velocity_term=vel,
        acceleration_term_1=acc1,
        acceleration_term_2=acc2,
        acceleration_term=acc1 + acc2,
        measurement_term=meas,
        drift_term=drift_term,
        case_term=case_term,
    )


__all__ = ["ClosedFormSolution", "default_panels", "linear_closed_form"]
