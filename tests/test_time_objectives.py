"""Time-domain objectives (issue 6): gradients vs central differences, the
linear time-domain mean square vs the frequency-domain kernel on a seeded
realisation, nonlinear vs linear agreement, jit/vmap over designs, the soft
peak, rotor-spin bounds, and bad input before any work.

Compilation dominates, so every simulation test shares ONE pytree structure
per model: the same closed-form realisation motion (`DisturbedRest`, its
`undisturbed()` reference simulated in the same vmapped batch), the same
sample count, memory as an array, constant steps, and the same weights (the
window's times are arrays: a shorter window reuses the compilation and runs
fewer steps). One jitted linear value-and-gradient (forward mode,
`gradient="forward"`) serves the gradient, agreement, kernel and vmap tests;
one vmapped forward serves the linear central differences and the vmap test;
one nonlinear forward the agreement test. The nonlinear gradient test
(FastGyro's forward-mode gradient compiles for ~20 s) is marked `slow`.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import (
    assert_matches_reference,
    central_steps,
    ridders_extrapolate,
)

import schuler_jax as sj
from schuler_jax import (
    DesignSpace,
    DisturbedRest,
    LogNormalBand,
    MixedSpectrum,
    TimeObjective,
    TimeScenario,
    horizon_kernel,
    realise_lines,
    soft_peak,
)

# The states are real; diffrax warns only because the motions carry the
# complex line amplitudes of the realisation.
pytestmark = pytest.mark.filterwarnings("ignore:Complex dtype support in Diffrax")

LAT = 45.0
# A narrow band around 8 s (0.28-2.1 rad/s): cheap lines to resolve.
BAND = MixedSpectrum({"swell": LogNormalBand(rms=0.05, period=8.0, width=0.15)})
# Memory of the exponential window [s], and the samples: 8 per second over
# the kernel test's window (0, 7 T), >= 10 per nutation period (1.3 s).
T = 20.0
N = int(7 * T * 8) + 1
# Constant steps [s]: the objective is then a smooth function of the design
# and AD gives the exact derivative of the discrete map. Tsit5 at 0.05 s
# (h w_nut = 0.25) is within 1e-5 of 0.01 s; FastGyro steps over the nutation.
DT = {"linear": 0.05, "nonlinear": 0.1}
SHORT = (0.0, 20.0)  # window of the gradient and agreement tests [s]


def slow_gyro():
    # Nutation 5 rad/s (explicit solvers stay cheap), Schuler-tuned (nu = 2),
    # so the Earth-rate velocity term is the full 0.04 rad at 45 deg.
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.02)
    return g.replace(z_M=sj.tuning(g).z_M_nu2)


def lines():
    return realise_lines(BAND, jax.random.PRNGKey(11), n_lines=24)


def scenario(window=SHORT, n=N, memory=T):
    motion = DisturbedRest(LAT, lines())
    return TimeScenario(
        motion, window, n=n, memory=memory, reference=motion.undisturbed()
    )


def objective(model, window=SHORT):
    return TimeObjective(
        {"swell": scenario(window)},
        peak_weights={"swell": 0.5},
        model=model,
        dt=DT[model],
        max_steps=3000,
    )


def with_params(x):
    return eqx.tree_at(lambda d: (d.z_M, d.H0), slow_gyro(), (x[0], x[1]))


def x0():
    d = slow_gyro()
    return jnp.array([d.z_M, d.H0])


# (J, terms), dJ/dx: one compilation per model.
_value_and_grad = eqx.filter_jit(
    jax.value_and_grad(lambda x, o: o.evaluate(with_params(x)), has_aux=True)
)
# J alone (the nonlinear agreement test, without the gradient's compile).
_value = eqx.filter_jit(lambda x, o: o(with_params(x)))
# J at a batch of designs (the central differences of Ridders' extrapolation
# in 2 parameters, one call).
_batch = eqx.filter_jit(
    eqx.filter_vmap(lambda x, o: o(with_params(x)), in_axes=(0, None))
)
LEVELS = 6  # steps h, h/1.4, ...: 4 * LEVELS designs per gradient check


def fd_points(x, h):
    # x +- h_k e_i for i = 0, 1 and the LEVELS steps h_k: shape (4 LEVELS, 2).
    steps = central_steps(np.asarray(h), levels=LEVELS)  # (2, LEVELS)
    E = np.eye(2)[:, None, :] * steps[:, :, None]  # (2, LEVELS, 2)
    X = np.asarray(x)[None, None, :]
    return jnp.asarray(np.concatenate([(X + E).reshape(-1, 2), (X - E).reshape(-1, 2)]))


def check_gradient(obj, values_at):
    # Ridders' extrapolation of central differences, with its own error
    # estimate: the nonlinear model's unit axis carries ~1e-16 absolute
    # round-off per step on a deviation of ~1e-6, so h must start large and the
    # truncation error be extrapolated away.
    x = x0()
    (value, _), grad = _value_and_grad(x, obj)
    assert float(value) > 0
    h = 2e-3 * np.asarray(x)
    J = np.asarray(values_at(fd_points(x, h))).reshape(2, 2, LEVELS)
    steps = central_steps(h, levels=LEVELS)
    for i in range(2):
        diffs = (J[0, i] - J[1, i]) / (2 * steps[i])
        assert_matches_reference(grad[i], *ridders_extrapolate(diffs))
        assert abs(float(grad[i])) * float(x[i]) > 1e-3 * float(value)  # not ~0


@pytest.fixture(scope="module")
def linear_problem():
    return objective("linear")


@pytest.fixture(scope="module")
def nonlinear_problem():
    return objective("nonlinear")


def test_linear_gradient_matches_central_differences(linear_problem):
    # All eight perturbed designs in one vmapped, jitted evaluation.
    check_gradient(linear_problem, lambda X: _batch(X, linear_problem))


@pytest.mark.slow  # compiling FastGyro's forward-mode gradient: ~20 s on 2 cores
def test_nonlinear_gradient_matches_central_differences(nonlinear_problem):
    # The central differences reuse the compiled value-and-gradient (eight
    # short runs cost less than compiling a vmapped nonlinear forward).
    def values_at(X):
        return jnp.stack([_value_and_grad(x, nonlinear_problem)[0][0] for x in X])

    check_gradient(nonlinear_problem, values_at)


def test_nonlinear_agrees_with_linear_to_the_expected_order(
    linear_problem, nonlinear_problem
):
    # The deviation the disturbance causes, against the undisturbed carrier:
    # (8) and (17) differ at relative order |d|^2 + |v|^2/(gR), here dominated
    # by the Earth-rate velocity term |d| ~ H0 |v|/(Rk) and |v| = Omega R cos(lat).
    x = x0()
    J_lin = float(_value_and_grad(x, linear_problem)[0][0])
    J_nl = float(_value(x, nonlinear_problem))
    d = slow_gyro()
    earth = sj.Earth()
    v = earth.Omega * earth.R * math.cos(math.radians(LAT))
    d_vel = float(d.H0 / (earth.R * sj.stiffness(d, earth))) * v
    order = d_vel**2 + v**2 / (earth.g * earth.R)
    rel = J_nl / J_lin - 1
    # J is quadratic in a: twice the relative order of a, with a margin of 2.
    assert abs(rel) < 4 * order, (rel, order)
    assert order < 1e-2
    # The correction is really there (a test that cannot fail is no test):
    # above the discretisation error (< 1e-5, module constants) by far.
    assert abs(rel) > 0.1 * order, (rel, order)


def test_linear_time_mean_square_matches_the_horizon_kernel(linear_problem):
    # The exponential window e^{-t/T} from the quasi-steady start is the
    # time-domain twin of horizon_mean_squares(horizon=T). For one realisation
    # a(t) = sum_k A_k e^{i W_k t} + sum_nu B_nu e^{i w_nu t}, A_k = c_k G_acc(W_k),
    # B_nu = -c_nu sum_k c_k/(W_k - w_nu) (the free modes the forcing excites,
    # module docstring of _objectives), so its weighted mean square is exactly
    # sum_jl X_j X_l^* / (1 - i (lam_j - lam_l) T). Its expectation over the
    # Gaussian amplitudes, sum_k |c_k|^2 K(W_k; T), is the spectrum's integral
    # up to the realisation's statistical error sd sqrt(sum (|c_k|^2 K_k)^2).
    from schuler_jax import modal_coefficients

    d = slow_gyro()
    obj = objective("linear", window=(0.0, 7 * T))
    (_, terms), _ = _value_and_grad(x0(), obj)
    ms_time = float(terms["swell"])

    ls = lines()
    w1, w2, c1, c2 = (complex(x) for x in modal_coefficients(d))
    W, c = [complex(x) for x in ls.W], [complex(x) for x in ls.c]
    lam = W + [w1, w2]
    X = [ck * (c1 / (Wk - w1) + c2 / (Wk - w2)) for Wk, ck in zip(W, c, strict=True)]
    X += [
        -cn * sum(ck / (Wk - wn) for Wk, ck in zip(W, c, strict=True))
        for wn, cn in ((w1, c1), (w2, c2))
    ]
    exact = sum(
        Xj * Xl.conjugate() / (1 - 1j * (lj - ll).real * T)
        for Xj, lj in zip(X, lam, strict=True)
        for Xl, ll in zip(X, lam, strict=True)
    ).real
    # Truncation at 7 T (e^-7) and the frames' slow twist: well under 1 %.
    assert ms_time == pytest.approx(exact, rel=0.01)

    per_line = horizon_kernel(d, ls.W, T) * jnp.abs(ls.c) ** 2
    expected = float(sj.horizon_mean_squares(d, BAND, horizon=T)["swell"])
    sigma = float(jnp.sqrt(jnp.sum(per_line**2)))
    assert abs(float(jnp.sum(per_line)) - expected) < 4 * sigma
    assert sigma < 0.5 * expected  # the comparison has teeth
    # And so the time-domain mean square itself is the frequency-domain one
    # within the statistical error (cross terms included: 1/T wide lines).
    assert abs(ms_time - expected) < 4 * sigma + 0.01 * exact


def test_evaluate_gives_J_and_its_terms(linear_problem):
    # The objective's terms [rad^2]: the scenario's mean square and, as it
    # has a peak weight (0.5), its squared soft peak; J is their weighted sum.
    assert isinstance(linear_problem, sj.AbstractObjective)
    (J, terms), _ = _value_and_grad(x0(), linear_problem)
    assert set(terms) == {"swell", "swell_peak"}
    np.testing.assert_allclose(
        J, terms["swell"] + 0.5 * terms["swell_peak"], rtol=1e-14
    )
    assert 0 < float(terms["swell"]) <= float(terms["swell_peak"])


def test_default_time_scenarios():
    spectrum = sj.default_ship_spectrum()
    scenarios = sj.default_time_scenarios(20.0, seed=3, spectrum=spectrum)
    assert set(scenarios) == {"manoeuvre", "roll"}
    for s in scenarios.values():
        assert s.n == 201 and float(s.t_end) == 20.0 and s.reference is not None
    lines = scenarios["roll"].motion.multisine
    assert 0 < lines.W.size < 32 and float(jnp.max(jnp.abs(lines.W))) <= 12.0
    # The same seed, the same scenarios (the objective builds its own).
    obj = sj.default_time_objective("linear", span=20.0, seed=3)
    assert obj.model == "linear" and obj.dt == 0.05 and obj.max_steps == 416
    assert eqx.tree_equal(obj.scenarios, scenarios)
    with pytest.raises(ValueError, match="`span` must be > 0 s"):
        sj.default_time_scenarios(0.0)
    with pytest.raises(ValueError, match="no `roll` band"):
        sj.default_time_scenarios(
            20.0, spectrum=sj.MixedSpectrum({"swell": spectrum.bands["roll"]})
        )
    with pytest.raises(ValueError, match="`model` must be one of"):
        sj.default_time_objective("linear-time")


def test_jit_and_vmap_over_designs(linear_problem):
    base = x0()
    X = base[None, :] * jnp.array([[0.5, 1.0], [1.0, 1.0], [3.0, 1.0], [1.0, 1.5]] * 2)
    many = _batch(X, linear_problem)
    for i in range(4):
        one = _value_and_grad(X[i], linear_problem)[0][0]
        assert float(many[i]) == pytest.approx(float(one), rel=1e-10)
    assert len({float(m) for m in many[:4]}) == 4  # the designs differ


def test_soft_peak_is_a_smooth_lower_bound_of_the_max():
    t = jnp.linspace(0.0, 1.0, 4001)
    a2 = (2.0 * jnp.sin(2 * jnp.pi * 3 * t)) ** 2
    w = jnp.full(t.shape, 1.0 / t.size)
    assert float(soft_peak(a2, w, 2)) == pytest.approx(math.sqrt(2.0), rel=1e-3)
    # Hoelder mean of |sin|: (Gamma((p+1)/2) / (sqrt(pi) Gamma(p/2 + 1)))^(1/p).
    p = 16
    c = math.exp(math.lgamma((p + 1) / 2) - math.lgamma(p / 2 + 1)) / math.sqrt(math.pi)
    assert float(soft_peak(a2, w, p)) == pytest.approx(2.0 * c ** (1 / p), rel=1e-3)
    peaks = [float(soft_peak(a2, w, q)) for q in (4, 16, 64, 256)]
    assert all(b > a for a, b in zip(peaks, peaks[1:], strict=False))
    assert peaks[-1] < 2.0 and peaks[-1] > 1.95
    # Tiny values neither underflow nor lose the gradient.
    g = jax.grad(lambda s: soft_peak(s**2 * a2, w, 64))(1e-100)
    assert float(g) == pytest.approx(peaks[2], rel=1e-9)


def test_spin_bounds_map_to_H0_and_unstable_boxes_are_refused():
    base = sj.GyroPendulum.floated_gyro_vertical()
    space = DesignSpace(
        base, {"z_M/z_26": (0.5, 2.0), "spin": (500.0, 5000.0)}, rotor_C=1e-3
    )
    d = space.to_design(jnp.zeros(2))
    assert float(d.H0) == pytest.approx(1e-3 * math.sqrt(500.0 * 5000.0), rel=1e-12)
    assert jnp.allclose(space.from_design(d), 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="rotor_C"):
        DesignSpace(base, {"spin": (500.0, 5000.0)})
    with pytest.raises(ValueError, match="not both"):
        DesignSpace(base, {"spin": (1.0, 2.0), "H0": (1.0, 2.0)}, rotor_C=1e-3)
    # C > A with z_M too small: k < 0, and a spin too slow to stabilise it.
    with pytest.raises(ValueError, match="unstable"):
        DesignSpace(
            base,
            {"C": (5e-3, 7e-3), "z_M": (1e-10, 1e-9), "spin": (1e-3, 2e-3)},
            rotor_C=1e-3,
        )


def test_bad_input_is_refused_before_any_work():
    sc = scenario()
    with pytest.raises(ValueError, match="before the simulation starts"):
        scenario(window=(-1.0, 5.0))
    with pytest.raises(ValueError, match="empty"):
        scenario(window=(5.0, 5.0))
    with pytest.raises(ValueError, match="memory"):
        scenario(memory=-3.0)
    with pytest.raises(ValueError, match=">= 0"):
        TimeObjective({"s": sc}, weights={"s": -1.0})
    with pytest.raises(ValueError, match=">= 0"):
        TimeObjective({"s": sc}, peak_weights={"s": float("nan")})
    with pytest.raises(ValueError, match="weight 0"):
        TimeObjective({"s": sc}, weights={"s": 0.0})
    with pytest.raises(ValueError, match="not in"):
        TimeObjective({"s": sc}, weights={"t": 1.0})
    with pytest.raises(ValueError, match="model"):
        TimeObjective({"s": sc}, model="quadratic")
    with pytest.raises(ValueError, match="even"):
        TimeObjective({"s": sc}, p=3)
    with pytest.raises(ValueError, match="gradient"):
        TimeObjective({"s": sc}, gradient="backward")
    # No energy: a course without manoeuvres, a point at rest, a silent sea.
    silent = realise_lines(BAND, jax.random.PRNGKey(0), n_lines=4)
    silent = eqx.tree_at(lambda m: m.c, silent, 0 * silent.c)
    for motion in (
        sj.Course(LAT, speed=10.0),
        sj.GreatCircleCourse(LAT, speed=10.0),
        sj.AtRest(LAT),
        DisturbedRest(LAT, silent),
        sj.Composite(sj.AtRest(LAT), (sj.GeographicDisturbance(silent),)),
    ):
        with pytest.raises(ValueError, match="no disturbance"):
            TimeObjective({"s": TimeScenario(motion, (0.0, 10.0))})
    # A zero-weight silent scenario is allowed next to a live one.
    TimeObjective(
        {"s": sc, "quiet": TimeScenario(sj.AtRest(LAT), (0.0, 1.0))},
        weights={"s": 1.0},
    )
