"""A slow, high-precision reference for the frequency objective (tests and
`bench/bench_objectives.py`).

Independent of the library's evaluation: the roots from `numpy.roots` of
$A\\omega^2 - (H_0 + ic)\\omega - (k - i\\kappa)$, the residues as
$N(\\omega_\\nu)/D'(\\omega_\\nu)$ of the transfer function of physics.md 1b,
the kernel $\\sum c_\\nu \\bar c_\\mu M_{\\nu\\mu}$ in numpy, the band PSDs in
numpy, and `scipy.integrate.quad` (adaptive Gauss-Kronrod, epsrel 1e-13,
tiny epsabs) over each band's support in both senses, with break points at
the resonances and at a geometric grading of widths 1/T around them.
"""

import math

import numpy as np
import scipy.integrate

import schuler_jax as sj


def roots_and_residues(design, earth=None):
    earth = earth or sj.Earth()
    A, H0 = float(design.A), float(design.H0)
    c, kappa = float(design.damping), float(design.erection)
    s = float(design.velocity_correction)
    k = float(design.m * earth.g * design.z_M - 3 * earth.g / earth.R * (design.C - A))
    R, g = float(earth.R), float(earth.g)
    pend = float(design.m * design.z_M) - A / R
    # The larger root from the quadratic formula, the smaller from Vieta
    # (np.roots loses |w1/w2| ~ 1e6 in the precession root's relative error),
    # each polished by Newton steps on the characteristic polynomial.
    b, c0 = H0 + 1j * c, k - 1j * kappa
    q = np.sqrt(b * b + 4 * A * c0)
    big = (b + q if abs(b + q) >= abs(b - q) else b - q) / (2 * A)
    w = [big, -c0 / (A * big)]
    for _ in range(3):
        w = [x - (A * x * x - b * x - c0) / (2 * A * x - b) for x in w]
    w = np.array(sorted(w, key=lambda x: -x.real))  # nutation first

    def N(W):
        return pend + (1 - s) * H0 / (R * W) - 1j * kappa / g

    def Dp(W):
        return H0 - 2 * A * W + 1j * c

    return w, np.array([N(x) / Dp(x) for x in w])


def kernel(W, w, cres, T):
    """$\\sum_{\\nu\\mu} c_\\nu\\bar c_\\mu M_{\\nu\\mu}(W; T)$ (numpy, real W array);
    T = inf gives $|\\sum c_\\nu/(W - \\omega_\\nu)|^2$."""
    W = np.asarray(W, dtype=float)
    if math.isinf(T):
        return np.abs(sum(c / (W - x) for c, x in zip(cres, w, strict=True))) ** 2
    out = np.zeros_like(W)
    for cn, wn in zip(cres, w, strict=True):
        for cm, wm in zip(cres, w, strict=True):
            Yn, Ym = (W - wn) * T, (W - wm) * T
            M = T**2 * (1 / (1 + 1j * Yn) + 1 / (1 - 1j * np.conj(Ym)))
            M = M / (1 - 1j * (wn - np.conj(wm)) * T)
            out = out + (cn * np.conj(cm) * M).real
    return out


def one_sided_density(band):
    """$h(w) = \\frac12\\sigma^2 p(w)$ in numpy, the support (lo, hi) [rad/s]
    and the points where h has a kink."""
    rms2 = float(band.rms) ** 2
    if isinstance(band, sj.LogNormalBand):
        w0, s = 2 * math.pi / float(band.period), float(band.width)

        def h(w):
            z = np.log(w / w0) / s
            return 0.5 * rms2 * np.exp(-0.5 * z**2) / (w * s * math.sqrt(2 * math.pi))

    elif isinstance(band, sj.WaveBand):
        wp, gam = 2 * math.pi / float(band.peak_period), float(band.gamma)
        # The normalisation the library computes (its definition of the shape).
        norm = float(band._raw(wp) / band.shape(wp))

        def h(w):
            x = w / wp
            sig = np.where(x <= 1, 0.07, 0.09)
            peak = np.exp(-((x - 1) ** 2) / (2 * sig**2))
            raw = 5 * x**-5.0 * np.exp(-1.25 * x**-4.0) * gam**peak / wp
            return 0.5 * rms2 * raw / norm

    elif isinstance(band, sj.TabulatedBand):
        om, dens = np.asarray(band.omega), np.asarray(band.density)

        def h(w):
            return 0.5 * np.interp(w, om, dens, left=0.0, right=0.0)

        return h, (float(om[0]), float(om[-1])), list(om)
    else:
        raise TypeError(f"no reference density for {type(band).__name__}")
    edges = np.asarray(band._log_panels())
    return h, (math.exp(edges[0]), math.exp(edges[-1])), []


def band_mean_squares(design, spectrum, horizon, earth=None):
    """dict band -> reference mean square [rad^2]; `horizon` [s] or None."""
    w, cres = roots_and_residues(design, earth)
    if np.any(w.imag < 0):
        return {k: math.inf for k in spectrum.bands}
    T = math.inf if horizon is None else float(horizon)
    width = max(1 / T if T < math.inf else 0.0, 1e-300)
    out = {}
    for name, band in spectrum.bands.items():
        h, (lo, hi), kinks = one_sided_density(band)
        a = float(band.asymmetry)
        total = 0.0
        for sign, fac in ((1.0, 1 + a), (-1.0, 1 - a)):
            pts = [lo, hi, *kinks]
            if isinstance(band, sj.WaveBand):
                pts.append(2 * math.pi / float(band.peak_period))
            for x in w:
                ww = max(abs(x.imag), width)
                r = sign * x.real
                for m in (0.0, *np.geomspace(0.1, 1e6, 36)):
                    for q in (r - m * ww, r + m * ww):
                        if lo < q < hi:
                            pts.append(q)
            pts = np.unique(np.asarray(pts))

            def f(x, sign=sign, fac=fac, h=h):
                return fac * h(x) * kernel(sign * x, w, cres, T)

            for x0, x1 in zip(pts[:-1], pts[1:], strict=True):
                val, _ = scipy.integrate.quad(
                    f, x0, x1, epsabs=1e-300, epsrel=1e-13, limit=400
                )
                total += val
        out[name] = total
    return out


__all__ = ["band_mean_squares", "kernel", "one_sided_density", "roots_and_residues"]
