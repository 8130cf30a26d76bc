"""Magnus (1966) closed forms: the paper's numbers, exact roots, limits, gradients."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_matches_reference, ridders
from hypothesis import given, strategies as st

import schuler_jax as sj

R, G = 6.371e6, 9.81
T_S = 2 * math.pi * math.sqrt(R / G)


def gyro(spin=2 * math.pi * 400, C_over_A=0.75, m=2.0, A=4e-3, z_M=0.0):
    """A floated gyro vertical: rotor C_R = 1e-3 kg m^2 at `spin` rad/s."""
    return sj.GyroPendulum(m=m, A=A, C=C_over_A * A, z_M=z_M, H0=1e-3 * spin)


# --- body pendulum, eqs. (11), (14) ------------------------------------------


@pytest.mark.parametrize(
    "C_over_A, minutes", [(0.0, 42.2), (1.0, 84.4)], ids=["rod", "C=A"]
)
def test_body_pendulum_period_paper_numbers(earth, C_over_A, minutes):
    d = sj.GyroPendulum(m=1.0, A=0.01, C=0.01 * C_over_A)
    T = float(sj.body_pendulum_period(d, earth))
    assert round(T / 60, 1) == minutes
    expected = T_S / 2 if C_over_A == 0 else T_S
    assert T == pytest.approx(expected, rel=1e-14)


def test_body_pendulum_period_general_and_limits(earth):
    A = 0.01
    for c in (0.3, 1.2, 1.33):
        d = sj.GyroPendulum(m=1.0, A=A, C=c * A)
        assert float(sj.body_pendulum_period(d, earth)) == pytest.approx(
            T_S * math.sqrt(1 / (4 - 3 * c)), rel=1e-14
        )
        assert bool(sj.body_pendulum_stable(d))
    neutral = sj.GyroPendulum(m=1.0, A=0.03, C=0.04)  # C = 4A/3 exactly
    assert math.isinf(float(sj.body_pendulum_period(neutral, earth)))
    assert not bool(sj.body_pendulum_stable(neutral))
    unstable = sj.GyroPendulum(m=1.0, A=A, C=1.5 * A)
    T = float(sj.body_pendulum_period(unstable, earth))
    assert math.isinf(T) and not math.isnan(T)
    assert not bool(sj.body_pendulum_stable(unstable))
    # ...and the modes of the tuned unstable pendulum say so too (no NaN flag).
    md = sj.modes(unstable.replace(z_M=sj.body_pendulum_tuning(unstable, earth)), earth)
    assert not bool(md.stable)


def test_body_pendulum_tuning_gives_eq14_stiffness(earth):
    d = sj.GyroPendulum(m=3.0, A=0.02, C=0.011)
    z = sj.body_pendulum_tuning(d, earth)
    assert float(z) == pytest.approx(0.02 / (3.0 * R), rel=1e-15)
    k = sj.stiffness(d.replace(z_M=z), earth)
    assert float(k) == pytest.approx(G * (4 * 0.02 - 3 * 0.011) / R, rel=1e-13)
    md = sj.modes(d.replace(z_M=z), earth)
    assert float(md.period_nutation) == pytest.approx(
        float(sj.body_pendulum_period(d, earth)), rel=1e-13
    )


# --- modes, eqs. (18), (19) ---------------------------------------------------


def test_modes_satisfy_characteristic_equation_and_vieta(earth):
    d = gyro(z_M=2.5e-5)
    md = sj.modes(d, earth)
    w1, w2, k = float(md.omega_nutation), float(md.omega_precession), float(md.k)
    A, H0 = 4e-3, float(d.H0)
    assert w1 > 0 > w2
    assert (w1 + w2) == pytest.approx(H0 / A, rel=1e-15)
    assert w1 * w2 == pytest.approx(-k / A, rel=1e-14)
    # The precession root has |w2| ~ 1e-3 next to w1 ~ 600: computed without
    # cancellation, it satisfies A w^2 - H0 w - k = 0 to round-off of its terms.
    assert abs(A * w2**2 - H0 * w2 - k) <= 1e-15 * abs(k)
    fast = sj.fast_gyro_modes(d, earth)
    eps = 4 * A * k / H0**2
    assert float(fast.omega_nutation) == pytest.approx(w1, rel=2 * eps)
    assert float(fast.omega_precession) == pytest.approx(w2, rel=2 * eps)
    assert float(md.period_precession) == pytest.approx(
        2 * math.pi / abs(w2), rel=1e-15
    )


def test_modes_negative_spin_mirror(earth):
    md = sj.modes(gyro(z_M=2e-5), earth)
    mdm = sj.modes(gyro(spin=-2 * math.pi * 400, z_M=2e-5), earth)
    assert float(mdm.omega_nutation) == pytest.approx(
        -float(md.omega_nutation), rel=1e-15
    )
    assert float(mdm.omega_precession) == pytest.approx(
        -float(md.omega_precession), rel=1e-15
    )


def test_modes_body_pendulum_limit(earth):
    d = sj.GyroPendulum(m=1.0, A=0.01, C=0.005, z_M=1e-3, H0=0.0)
    md = sj.modes(d, earth)
    k = float(sj.stiffness(d, earth))
    assert float(md.omega_nutation) == pytest.approx(math.sqrt(k / 0.01), rel=1e-15)
    assert float(md.omega_precession) == pytest.approx(-math.sqrt(k / 0.01), rel=1e-15)
    # H0 -> 0 is continuous: a tiny spin shifts both modes by H0/(2A).
    small = sj.modes(d.replace(H0=1e-9), earth)
    shift = 1e-9 / (2 * 0.01)
    dw1 = float(small.omega_nutation) - float(md.omega_nutation)
    dw2 = float(small.omega_precession) - float(md.omega_precession)
    assert dw1 == pytest.approx(shift, rel=1e-6)
    assert dw2 == pytest.approx(shift, rel=1e-6)


def test_modes_stability(earth):
    # Centre of mass above A (k < 0) is stable only with enough spin.
    top = sj.GyroPendulum(m=1.0, A=0.01, C=0.005, z_M=-1e-3, H0=0.0)
    assert not bool(sj.modes(top, earth).stable)
    k = float(sj.stiffness(top, earth))
    H_crit = math.sqrt(-4 * 0.01 * k)
    assert bool(sj.modes(top.replace(H0=1.01 * H_crit), earth).stable)
    unstable = sj.modes(top.replace(H0=0.99 * H_crit), earth)
    assert not bool(unstable.stable)
    assert math.isnan(float(unstable.omega_nutation))


# --- tuning, eqs. (25), (26) --------------------------------------------------


def rel_residual(design, nu, earth):
    md = sj.modes(design, earth)
    w = float(md.omega_nutation if nu == 1 else md.omega_precession)
    terms = [
        float(design.m * design.z_M),
        float(design.A) / R,
        float(design.H0) / (R * w),
    ]
    res = float(sj.tuning_residual(design, nu, earth))
    return abs(res) / max(abs(t) for t in terms)


@given(
    log_spin=st.floats(0.0, 4.0),
    C_over_A=st.floats(0.0, 1.3),
    m=st.floats(0.1, 50.0),
    log_A=st.floats(-4.0, 0.0),
)
def test_exact_roots_satisfy_25(earth, log_spin, C_over_A, m, log_A):
    A = 10.0**log_A
    d = sj.GyroPendulum(m=m, A=A, C=C_over_A * A, H0=0.25 * A * 10.0**log_spin)
    tn = sj.tuning(d, earth)
    z2 = float(tn.z_M_nu2)
    assert z2 > 0
    assert rel_residual(d.replace(z_M=z2), 2, earth) < 1e-12
    z1 = float(tn.z_M_nu1)
    assert math.isfinite(z1)
    assert rel_residual(d.replace(z_M=z1), 1, earth) < 1e-12


def test_roots_of_the_cubic(earth):
    d = gyro()
    tn = sj.tuning(d, earth)
    z2 = float(tn.z_M_nu2)
    # Each root zeroes the cubic relative to its largest term m^3 g R^2 z^3.
    for z in (tn.z_M_nu1, tn.z_M_nu2, tn.z_M_third):
        val = float(sj.tuning_cubic(z, d, earth))
        assert abs(val) < 1e-12 * float(d.m) ** 3 * G * R**2 * z2**3
    # Third root: centre of mass above A, ~ -H0/(m sqrt(gR)).
    assert float(tn.z_M_third) == pytest.approx(-float(tn.z_M_fast_gyro), rel=1e-4)
    # nu = 1 ~ -3 g (C - A) A^2 / (m R^2 H0^2): tiny, positive for C < A.
    A, C, m, H0 = 4e-3, 3e-3, 2.0, float(d.H0)
    approx = -3 * G * (C - A) * A**2 / (m * R**2 * H0**2)
    assert float(tn.z_M_nu1) == pytest.approx(approx, rel=1e-6)


def test_tuned_precession_period_is_schuler_like(earth):
    tn = sj.tuning(gyro(), earth)
    # w2^2 = (g/R)[1 - 3(C - A)/(m z R)] at any tuned root.
    w2 = float(tn.omega_precession)
    z = float(tn.z_M_nu2)
    assert w2**2 == pytest.approx(
        (G / R) * (1 - 3 * (3e-3 - 4e-3) / (2 * z * R)), rel=1e-12
    )
    assert float(tn.period_precession) / 60 == pytest.approx(84.39, abs=0.01)


def test_approximations_fast_gyro(earth):
    # x = m R z / A; h = (H0/A)^2 R/g. Exact: x = sqrt(h) + (3c - 1)/2 + O(1/sqrt h);
    # quadratic: sqrt(h) + (3c - 2)/2; eq. (26): sqrt(h). So the quadratic is off by
    # w_S / (2 w1) relatively, (26) by (3c - 1) w_S / (2 w1).
    d = gyro()
    tn = sj.tuning(d, earth)
    A, c = 4e-3, 0.75
    sqrt_h = float(d.H0) / A * math.sqrt(R / G)
    z2 = float(tn.z_M_nu2)
    err_q = (float(tn.z_M_quadratic) - z2) / z2
    err_26 = (float(tn.z_M_fast_gyro) - z2) / z2
    assert err_q == pytest.approx(-1 / (2 * sqrt_h), rel=1e-4)
    assert err_26 == pytest.approx(-(3 * c - 1) / (2 * sqrt_h), rel=1e-4)
    assert abs(err_q) < 1e-5  # a few 1e-6 for a real gyro


def test_approximations_fail_for_slow_rotor(earth):
    # A rotor of 0.01 rad/s-ish: h ~ 1, the quadratic and (26) are visibly wrong.
    d = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=4e-3 * 2e-3)
    tn = sj.tuning(d, earth)
    z2 = float(tn.z_M_nu2)
    assert rel_residual(d.replace(z_M=z2), 2, earth) < 1e-12
    assert abs(float(tn.z_M_quadratic) - z2) / z2 > 0.1
    assert abs(float(tn.z_M_fast_gyro) - z2) / z2 > 0.1


def test_body_pendulum_root_of_cubic(earth):
    d = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.0)
    tn = sj.tuning(d, earth)
    zb = 4e-3 / (2.0 * R)
    assert float(tn.z_M_body) == pytest.approx(zb, rel=1e-15)
    assert float(tn.z_M_nu2) == pytest.approx(zb, rel=1e-9)  # double root at H0 = 0
    # ...and zb zeroes the cubic exactly up to round-off of its terms (relative to m^3 g R^2 z^3).
    assert abs(float(sj.tuning_cubic(zb, d, earth))) < 1e-15 * 8 * G * R**2 * zb**3


# --- gradients ---------------------------------------------------------------


def central_difference(f, x, rel_step=1e-3):
    """Ridders-extrapolated central difference and its error estimate."""
    return ridders(f, x, rel_step * abs(x))


FIELDS = ("m", "A", "C", "H0")


@pytest.mark.parametrize("field", FIELDS)
def test_gradient_of_tuning_root(earth, field):
    base = gyro()
    tune = jax.jit(lambda d: sj.tuning(d, earth).z_M_nu2)
    g = jax.grad(tune)(base)
    x0 = float(getattr(base, field))
    fd = central_difference(lambda x: float(tune(base.replace(**{field: x}))), x0)
    assert_matches_reference(getattr(g, field), *fd)


@pytest.mark.parametrize("field", (*FIELDS, "z_M"))
@pytest.mark.parametrize("which", ("omega_nutation", "omega_precession"))
def test_gradient_of_modes(earth, field, which):
    base = gyro(z_M=2.5e-5)
    fn = jax.jit(lambda d: getattr(sj.modes(d, earth), which))
    g = jax.grad(fn)(base)
    x0 = float(getattr(base, field))

    def w2(x):
        return float(sj.modes(base.replace(**{field: x}), earth).omega_precession)

    def h0_over_a(x):
        d = base.replace(**{field: x})
        return float(d.H0) / float(d.A)

    if which == "omega_precession":
        fd = central_difference(w2, x0)
    else:
        # w1 ~ 600 rad/s moves by ~1e-9 relative under some design changes: its
        # finite difference drowns in round-off. w1 = H0/A - w2 (Vieta) gives a
        # well-conditioned reference for the same derivative.
        (a, ea), (b, eb) = central_difference(h0_over_a, x0), central_difference(w2, x0)
        fd = (a - b, ea + eb)
    assert_matches_reference(getattr(g, field), *fd)


def test_gradient_of_nu1_root(earth):
    base = gyro()
    fn = jax.jit(lambda d: sj.tuning(d, earth).z_M_nu1)
    g = jax.grad(fn)(base)
    fd = central_difference(lambda x: float(fn(base.replace(H0=x))), float(base.H0))
    assert_matches_reference(g.H0, *fd)


# --- vmap, jit ---------------------------------------------------------------


def test_vmap_over_designs(earth):
    spins = jnp.linspace(100.0, 3000.0, 7)
    cs = jnp.linspace(0.1, 1.2, 7)

    def one(spin, c):
        d = sj.GyroPendulum(m=2.0, A=4e-3, C=c * 4e-3, H0=1e-3 * spin)
        tn = sj.tuning(d, earth)
        return tn.z_M_nu2, sj.modes(d.replace(z_M=tn.z_M_nu2), earth).period_precession

    z, T = jax.jit(jax.vmap(one))(spins, cs)
    for i in range(7):
        zi, Ti = one(spins[i], cs[i])
        assert float(z[i]) == pytest.approx(float(zi), rel=1e-14)
        assert float(T[i]) == pytest.approx(float(Ti), rel=1e-14)
    # And a batched module from a vmapped constructor works with every closed form.
    designs = jax.vmap(lambda s: sj.GyroPendulum(2.0, 4e-3, 3e-3, 2e-5, s))(
        spins * 1e-3
    )
    assert designs.H0.shape == (7,)
    per = jax.vmap(lambda d: sj.modes(d, earth).omega_nutation)(designs)
    loop = [
        float(
            sj.modes(
                sj.GyroPendulum(2.0, 4e-3, 3e-3, 2e-5, float(s)), earth
            ).omega_nutation
        )
        for s in spins * 1e-3
    ]
    np.testing.assert_allclose(np.asarray(per), loop, rtol=1e-14)
