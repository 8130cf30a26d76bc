"""Design objectives (issue: optax tuning): kernel truths, gradients, Magnus's
results rediscovered by the optimiser, checkpoint/resume, bad input."""

import json
import math
import os
import subprocess
import sys

import equinox as eqx
import jax
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

import schuler_jax as sj
from schuler_jax import (
    DesignSpace,
    FrequencyObjective,
    LogObjective,
    MixedSpectrum,
    atomic_write_json,
    default_ship_spectrum,
    horizon_kernel,
    horizon_mean_squares,
    modal_coefficients,
    optimise,
    transfer_function,
)


def gyro(z_M=1e-4, H0=2.513274):
    return sj.GyroPendulum(m=2.0, A=4e-3, C=2e-3, z_M=z_M, H0=H0)


@pytest.fixture(scope="module")
def spectrum():
    return default_ship_spectrum()


def only(spectrum, *bands):
    return MixedSpectrum({b: spectrum.bands[b] for b in bands})


# --- the kernel --------------------------------------------------------------


def test_partial_fractions_give_the_transfer_function():
    d = gyro(z_M=1.7e-4)
    w1, w2, c1, c2 = modal_coefficients(d)
    assert all(float(x.imag) == 0 for x in (w1, w2, c1, c2))  # undamped: real
    for W in (-3.0, -1e-3, 2e-4, 0.7, 900.0):
        pf = complex(c1 / (W - w1) + c2 / (W - w2))
        G = complex(transfer_function(d, W).acceleration)
        assert pf == pytest.approx(G, rel=1e-11)


@pytest.mark.parametrize("offset", [-0.5, 1e-3, "w2", "w1", 2.0])
def test_horizon_kernel_is_the_time_average(offset):
    # Brute force: a(t) = sum_nu c_nu (e^{iWt} - e^{i w_nu t}) / (W - w_nu), the
    # acceleration terms of (24) for vdot = e^{iWt}, averaged with the weight
    # e^{-t/T}/T over [0, 60 T] by composite Gauss-Legendre in t.
    d = gyro(z_M=1.7e-4, H0=0.12)  # nutation 30 rad/s: cheap to resolve in t
    w1, w2, c1, c2 = (float(x.real) for x in modal_coefficients(d))
    W = {"w2": w2 * (1 + 1e-4), "w1": w1 + 1e-4}.get(offset, offset)
    T = 200.0
    x, w = np.polynomial.legendre.leggauss(20)
    edges = np.linspace(0, 60 * T, 6001)
    a_, b_ = edges[:-1, None], edges[1:, None]
    t = ((a_ + b_) / 2 + (b_ - a_) / 2 * x).ravel()
    wt = ((b_ - a_) / 2 * w).ravel() * np.exp(-t / T) / T
    a = sum(
        c * (np.exp(1j * W * t) - np.exp(1j * wn * t)) / (W - wn)
        for c, wn in ((c1, w1), (c2, w2))
    )
    brute = np.sum(wt * np.abs(a) ** 2)
    assert float(horizon_kernel(d, W, T)) == pytest.approx(brute, rel=1e-9)


def test_horizon_kernel_limits():
    d = gyro(z_M=1.7e-4)
    w1, w2, c1, c2 = (float(x.real) for x in modal_coefficients(d))
    W = 0.37
    # Short memory: a(t) ~ i t (c1 + c2) and E[t^2] = 2 T^2.
    T = 1e-4
    short = float(horizon_kernel(d, W, T))
    assert short == pytest.approx(2 * T**2 * (c1 + c2) ** 2, rel=1e-6)
    # Long horizon, away from the poles: steady |G|^2 plus the free modes the
    # forcing excited, (c_nu / Delta_nu)^2 each; the rest is O(1/(Delta T)).
    G = float(transfer_function(d, W).acceleration.real)
    long = G**2 + (c1 / (W - w1)) ** 2 + (c2 / (W - w2)) ** 2
    assert float(horizon_kernel(d, W, 1e9)) == pytest.approx(long, rel=1e-6)


def test_tuned_body_pendulum_has_zero_objective(spectrum):
    bp = sj.GyroPendulum(m=2.0, A=4e-3, C=2e-3)
    bp = bp.replace(z_M=sj.body_pendulum_tuning(bp))
    obj = FrequencyObjective(spectrum)
    assert float(obj(bp)) < 1e-40
    assert all(float(v) < 1e-40 for v in obj.bands(bp).values())


def test_no_gyro_reaches_zero_on_a_mixed_spectrum(spectrum):
    # Magnus's impossibility result: H0 != 0 leaves an acceleration error in
    # some band whatever z_M is. Over a grid through the Schuler valley and at
    # the exact nu = 1 and nu = 2 tunings, the objective stays far above 0.
    obj = eqx.filter_jit(FrequencyObjective(spectrum))
    base = gyro()
    floor = []
    for H0 in (0.5, 2.5, 10.0):
        tn = sj.tuning(base.replace(H0=H0))
        zs = [tn.z_M_nu1 + 1e-12, tn.z_M_nu2, *np.geomspace(1e-7, 1e-2, 25)]
        floor.append(min(float(obj(base.replace(H0=H0, z_M=z))) for z in zs))
    # 1e-3 arcsec rms is 5e-9 rad: every gyro design is far above it.
    assert min(floor) > (5e-9) ** 2


@pytest.mark.parametrize("field", ["z_M", "H0", "A", "C"])
def test_objective_gradient_matches_finite_differences(spectrum, field):
    obj = FrequencyObjective(
        spectrum, {"manoeuvre": 1.0, "roll": 3.0, "vibration": 0.5}
    )
    f = eqx.filter_jit(obj)
    base = gyro(z_M=1.7e-4)
    g = jax.grad(f)(base)
    x0 = float(getattr(base, field))
    # d ln J / d ln C is ~1e-4: a small step drowns in round-off, so C starts
    # from a larger step (Ridders' extrapolation removes the truncation error).
    h = (2e-2 if field == "C" else 1e-3) * abs(x0)
    assert_derivative_close(
        float(getattr(g, field)), lambda x: f(base.replace(**{field: x})), x0, h
    )


def test_quadrature_converged(spectrum):
    d = gyro(z_M=1.7e-4)
    a = horizon_mean_squares(d, spectrum, n=32, method="quadrature")
    b = horizon_mean_squares(d, spectrum, n=96, method="quadrature")
    for k in a:
        assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-4), k


# --- the optimiser rediscovers Magnus ----------------------------------------


SPACE = {"z_M/z_26": (0.01, 50.0), "H0": (0.5, 10.0)}


def run(spectrum, weights, start, steps=30, **kw):
    # One problem structure for every optimisation test (weights are data), so
    # the compiled L-BFGS step is shared.
    obj = FrequencyObjective(spectrum, weights)
    space = DesignSpace(start, SPACE)
    loss = LogObjective(obj, space)
    res = optimise(loss, space.from_design(start), steps=steps, progress=False, **kw)
    return space.to_design(res.theta), res, obj


def test_manoeuvre_only_optimum_is_the_exact_schuler_root(spectrum):
    best, _, _ = run(spectrum, {"manoeuvre": 1.0}, gyro())
    z2 = float(sj.tuning(best).z_M_nu2)  # at the optimum's own H0
    assert abs(float(best.z_M) / z2 - 1) < 1e-5


def test_vibration_only_optimum_moves_toward_nu1(spectrum):
    start = gyro(z_M=1.6e-4)
    best, _, obj = run(spectrum, {"vibration": 1.0}, start)
    assert float(best.z_M) < 0.5 * float(sj.tuning(best).z_M_nu2)
    assert float(obj(best)) < float(obj(start))


def test_resume_after_interrupt_gives_the_same_design(spectrum, tmp_path):
    w = {"manoeuvre": 1.0, "roll": 1.0, "vibration": 1.0}
    ck = str(tmp_path / "ck.eqx")
    _, r_full, _ = run(spectrum, w, gyro(), steps=12)
    _, r_part, _ = run(spectrum, w, gyro(), steps=12, checkpoint=ck, stop_after=5)
    assert r_part.steps == 5 and os.path.exists(ck)
    _, r_res, _ = run(spectrum, w, gyro(), steps=12, checkpoint=ck)
    assert r_res.resumed_from == 5 and r_res.steps == 12
    np.testing.assert_array_equal(np.asarray(r_res.theta), np.asarray(r_full.theta))
    np.testing.assert_array_equal(np.asarray(r_res.values), np.asarray(r_full.values))


# --- bad input ---------------------------------------------------------------


def test_bad_objective_input(spectrum):
    with pytest.raises(ValueError, match="weights\\['roll'\\]"):
        FrequencyObjective(spectrum, {"roll": -1.0})
    with pytest.raises(ValueError, match="every band has weight 0"):
        FrequencyObjective(spectrum, {"roll": 0.0})
    with pytest.raises(ValueError, match="does not have"):
        FrequencyObjective(spectrum, {"swell": 1.0})
    with pytest.raises(ValueError, match="no energy"):
        FrequencyObjective(spectrum.scaled(manoeuvre=0.0, roll=0.0, vibration=0.0))
    with pytest.raises(ValueError, match="`horizon`"):
        FrequencyObjective(spectrum, horizon=-1.0)


def test_objective_built_under_jit_is_the_eager_one(spectrum):
    # A spectrum scaled by a traced factor: its energy cannot be checked at
    # trace time, and must not be mistaken for zero.
    design = sj.GyroPendulum.floated_gyro_vertical()

    @jax.jit
    def f(scale):
        scaled = spectrum.scaled(manoeuvre=scale, roll=scale, vibration=scale)
        return FrequencyObjective(scaled)(design)

    eager = FrequencyObjective(spectrum)(design)
    np.testing.assert_allclose(f(1.0), eager, rtol=1e-13)
    np.testing.assert_allclose(f(2.0), 4 * eager, rtol=1e-13)


def test_bounds_that_exclude_stable_designs_are_refused():
    # C > A: the gravity-gradient moment makes k < 0 for tiny z_M; with a weak
    # rotor that corner is gyroscopically unstable.
    top_heavy = sj.GyroPendulum(m=2.0, A=4e-3, C=7e-3, z_M=1e-6, H0=1e-6)
    with pytest.raises(ValueError, match="unstable"):
        DesignSpace(top_heavy, {"z_M": (1e-12, 1e-9), "H0": (1e-9, 1e-8)})
    with pytest.raises(ValueError, match="0 < lower < upper"):
        DesignSpace(top_heavy, {"z_M": (1e-3, 1e-4)})
    with pytest.raises(ValueError, match="not a free field"):
        DesignSpace(top_heavy, {"speed": (1.0, 2.0)})
    with pytest.raises(ValueError, match="`rotor_C` is not given"):
        DesignSpace(top_heavy, {"spin": (1.0, 2.0)})


def test_atomic_json_never_half_written(tmp_path):
    path = str(tmp_path / "r.json")
    atomic_write_json(path, {"ok": 1})
    with pytest.raises(TypeError):
        atomic_write_json(path, {"bad": object()})
    assert json.load(open(path)) == {"ok": 1}
    assert os.listdir(tmp_path) == ["r.json"]


def test_atomic_write_follows_the_umask_and_leaves_no_temporary(tmp_path):
    old = os.umask(0o027)
    try:
        sj.atomic_write(tmp_path / "a.bin", b"first")
        atomic_write_json(tmp_path / "r.json", {"ok": 1})
        sj.atomic_write(tmp_path / "t.txt", lambda f: f.write(b"from a writer"))
    finally:
        os.umask(old)
    for name in ("a.bin", "r.json", "t.txt"):
        assert os.stat(tmp_path / name).st_mode & 0o777 == 0o640, name
    assert (tmp_path / "t.txt").read_bytes() == b"from a writer"

    def interrupted(f):
        f.write(b"half")
        raise KeyboardInterrupt

    for target in ("a.bin", "new.bin"):
        with pytest.raises(KeyboardInterrupt):
            sj.atomic_write(tmp_path / target, interrupted)
    assert (tmp_path / "a.bin").read_bytes() == b"first"
    assert sorted(os.listdir(tmp_path)) == ["a.bin", "r.json", "t.txt"]


def test_both_objectives_share_one_interface(spectrum):
    obj = FrequencyObjective(spectrum, {"manoeuvre": 2.0, "roll": 1.0})
    d = gyro()
    J, terms = jax.jit(lambda d: obj.evaluate(d))(d)
    assert set(terms) == set(spectrum.bands)  # unweighted, every band
    bands = obj.bands(d)
    for k in terms:
        np.testing.assert_allclose(terms[k], bands[k], rtol=1e-14)
    np.testing.assert_allclose(J, 2 * terms["manoeuvre"] + terms["roll"], rtol=1e-14)
    np.testing.assert_allclose(obj(d), J, rtol=1e-14)
    np.testing.assert_allclose(obj.rms(d), np.sqrt(J), rtol=1e-14)
    for cls in (FrequencyObjective, sj.TimeObjective):
        assert issubclass(cls, sj.AbstractObjective)
        # Leaves implement the abstract method only (equinox: override only
        # what is abstract).
        assert "evaluate" in vars(cls)
        assert not {"__call__", "rms"} & set(vars(cls))

    class NoEvaluate(sj.AbstractObjective):
        pass

    with pytest.raises(TypeError):
        NoEvaluate()


def test_main_job_runs_and_writes_results(tmp_path):
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "optimise/tune_gyro.py",
        "--classical",
        "--steps",
        "3",
        "--grid",
        "4",
        "--out",
        str(out),
    ]
    r = subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        cwd=os.path.dirname(os.path.dirname(__file__)),
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Schuler exact nu=2" in r.stdout and "optax optimum" in r.stdout
    res = json.load(open(out / "results.json"))
    assert [row["design"] for row in res["rows"]][-1] == "optax optimum"
    for fig in ("landscape.png", "tuning_curves.png", "bode.png"):
        assert (out / fig).stat().st_size > 10_000
    assert not [p for p in os.listdir(out) if "tmp" in p]
    assert math.isfinite(res["rows"][-1]["rms_total_arcsec"])


@pytest.mark.slow  # ~2.5 min on 2 cores: three compilations of the robust problem
def test_main_job_default_is_the_robust_design(tmp_path):
    # The default problem on short settings: three designs, each nominal and
    # under the tolerances, and the robust optimum's tolerance budget.
    out = tmp_path / "robust"
    cmd = [sys.executable, "optimise/tune_gyro.py", "--steps", "2", "--samples", "8"]
    cmd += ["--no-figures", "--out", str(out)]
    r = subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        cwd=os.path.dirname(os.path.dirname(__file__)),
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "tolerance budget" in r.stdout and "robust optimum" in r.stdout
    res = json.load(open(out / "results.json"))
    names = [row["design"] for row in res["rows"]]
    assert names == ["Schuler exact nu=2", "nominal optimum", "robust optimum"]
    for row in res["rows"]:
        # The quantile of the mean square is at least its median, and the
        # mean under tolerances and envelope is finite and positive.
        assert 0 < row["nominal_arcsec"] and 0 < row["mean_arcsec"] < math.inf
        assert row["q_arcsec"] > 0
    assert set(res["budget"]["alone"]) == {"z_M", "H0", "damping", "erection"}
    assert all(v > 0 for v in res["budget"]["shared"].values())
    assert not [p for p in os.listdir(out) if "tmp" in p]
