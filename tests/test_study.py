"""Parameter studies: grid = loop, sharded = unsharded, chunked = one chunk,
netCDF round trip and atomic writes, failed points masked, bad input refused."""

import os
import subprocess
import sys
import textwrap

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

import schuler_jax as sj
from schuler_jax import (
    Metric,
    frequency_domain,
    linear_time_domain,
    run_study,
    simulate_linear,
    velocity_error,
    write_netcdf,
)

Z = np.array([5e-5, 1.6e-4, 4e-4])  # [m]
H = np.array([1.0, 2.5])  # [kg m^2/s]


@pytest.fixture(scope="module")
def design():
    return sj.GyroPendulum(2.0, 4e-3, 1.5e-3, 1.6e-4, 2.5)


@pytest.fixture(scope="module")
def freq_base(design):
    return {"design": design, "spectrum": sj.default_ship_spectrum()}


@pytest.fixture(scope="module")
def acc():
    # One metric object for the module: same object, same compiled chunk.
    return frequency_domain()


@pytest.fixture(scope="module")
def grid(acc, freq_base):
    axes = {"design.z_M": Z, "design.H0": H}
    return run_study(acc, freq_base, axes, chunk_size=64, progress=False)


def test_grid_equals_python_loop(acc, freq_base, grid, design):
    assert grid["acc_rms"].dims == ("design.z_M", "design.H0")
    assert grid["design.z_M"].attrs["units"] == "m"
    assert grid["design.H0"].attrs["units"] == "kg m^2/s"
    assert grid["acc_rms"].attrs["units"] == "rad"
    one = jax.jit(acc)
    for i, z in enumerate(Z):
        for j, h in enumerate(H):
            s = dict(freq_base, design=design.replace(z_M=z, H0=h))
            ref = one(s)
            for k in ("acc_rms", "acc_rms_manoeuvre", "acc_rms_roll"):
                np.testing.assert_allclose(
                    grid[k].values[i, j], float(ref[k]), rtol=1e-13, atol=0
                )
    assert not grid["failed"].any()
    # total = root of summed band variances
    bands = sum(grid[f"acc_rms_{b}"] ** 2 for b in ("manoeuvre", "roll", "vibration"))
    np.testing.assert_allclose(grid["acc_rms"] ** 2, bands, rtol=1e-12)


def test_acceleration_deviation_converged_where_stationary_variance_is_not(design):
    # Mistuned (precession period 111 min): an uncancelled pole in the
    # manoeuvre band. The stationary variance is infinite there, and its
    # quadrature a node-dependent number; the 4 h memory of
    # `horizon_mean_squares` is finite and resolved by the pole-graded nodes.
    s = {"design": design.replace(z_M=1.2e-4), "spectrum": sj.default_ship_spectrum()}

    def rms(n, horizon):
        m = frequency_domain(n=n, horizon=horizon)
        return float(jax.jit(m)(s)["acc_rms_manoeuvre"])

    np.testing.assert_allclose(rms(16, 4 * 3600.0), rms(64, 4 * 3600.0), rtol=1e-8)
    assert abs(rms(64, None) / rms(16, None) - 1) > 0.5
    with pytest.raises(ValueError, match="`horizon` must be > 0"):
        frequency_domain(horizon=0.0)


def test_velocity_error_grid_equals_loop(design):
    base = {"design": design, "motion": sj.Course(45.0, speed=10.0)}
    lat, speed = np.array([-60.0, 0.0, 30.0]), np.array([0.0, 20.0])
    m = velocity_error()
    ds = run_study(
        m, base, {"motion.lat_deg": lat, "motion.speed": speed}, progress=False
    )
    assert ds["motion.lat_deg"].attrs["units"] == "deg"
    # At t = 0 heading north: inertial v = Omega R cos(lat) east + speed north.
    e = sj.Earth()
    k = float(sj.stiffness(design, e))
    v_east = float(e.Omega * e.R) * np.cos(np.deg2rad(lat))[:, None]
    ref = float(design.H0) / (float(e.R) * k) * np.hypot(v_east, speed[None, :])
    np.testing.assert_allclose(ds["velocity_error"].values, ref, rtol=1e-12)


def test_velocity_error_is_the_quasi_steady_deviation(design):
    # With a corrector or erection the metric is |quasi_steady_state|, the one
    # velocity term i(1 - s) H0 v/(R(k - i kappa)); Magnus's |H0 v/(R k)|, the
    # metric's old formula, differs there by the factor |1 - s|/|1 - i kappa/k|.
    motion = sj.Course(30.0, speed=10.0)
    e, v = motion.earth, motion.horizontal(0.0).v
    erected = {"erection": 5e-3, "damping": 0.05}  # damped: nutation stable
    for kw in (
        {"velocity_correction": 0.6},
        erected,
        {**erected, "velocity_correction": 0.3},
    ):
        d = design.replace(**kw)
        got = velocity_error()({"design": d, "motion": motion})
        want = abs(complex(sj.quasi_steady_state(d, motion)[0]))
        np.testing.assert_allclose(float(got["velocity_error"]), want, rtol=1e-12)
        assert not bool(got["failed"])
        old = abs(float(d.H0) / (float(e.R) * float(sj.stiffness(d, e)))) * abs(v)
        assert abs(old / want - 1) > 0.4


def test_points_and_lhs(acc, freq_base, grid):
    zz, hh = np.meshgrid(Z, H, indexing="ij")
    pts = run_study(
        acc,
        freq_base,
        {"design.z_M": zz.ravel(), "design.H0": hh.ravel()},
        mode="points",
        chunk_size=64,
        progress=False,
    )
    assert pts["acc_rms"].dims == ("point",)
    np.testing.assert_allclose(
        pts["acc_rms"].values, grid["acc_rms"].values.ravel(), rtol=1e-13
    )
    key = jax.random.key(3)
    n = 6
    lhs = run_study(
        acc,
        freq_base,
        {"design.z_M": [1e-4, 3e-4], "design.H0": [1.0, 4.0]},
        mode="lhs",
        n_samples=n,
        key=key,
        chunk_size=64,
        progress=False,
    )
    for p, (lo, hi) in {"design.z_M": (1e-4, 3e-4), "design.H0": (1.0, 4.0)}.items():
        x = (lhs[p].values - lo) / (hi - lo)
        # Latin hypercube: exactly one sample in each of the n strata.
        assert sorted(np.floor(x * n).astype(int)) == list(range(n))
    again = run_study(
        acc,
        freq_base,
        {"design.z_M": [1e-4, 3e-4], "design.H0": [1.0, 4.0]},
        mode="lhs",
        n_samples=n,
        key=key,
        chunk_size=64,
        progress=False,
    )
    xr.testing.assert_identical(lhs, again)


def test_chunked_equals_one_chunk(acc, freq_base, grid):
    # 6 points in chunks of 4: two chunks, the last one padded.
    small = run_study(
        acc, freq_base, {"design.z_M": Z, "design.H0": H}, chunk_size=4, progress=False
    )
    assert small.attrs["chunk_size"] == 4
    for k in grid.data_vars:
        np.testing.assert_allclose(small[k].values, grid[k].values, rtol=1e-14)
    # Memory is set by the chunk, not by the grid: ten times the points at
    # the same chunk size need the same bytes per chunk.
    big = run_study(
        acc,
        freq_base,
        {"design.z_M": np.geomspace(5e-5, 4e-4, 30), "design.H0": H},
        chunk_size=4,
        progress=False,
    )
    assert big.attrs["chunk_bytes"] == small.attrs["chunk_bytes"] > 0
    assert grid.attrs["chunk_bytes"] > small.attrs["chunk_bytes"]
    limit = (grid.attrs["chunk_bytes"] + small.attrs["chunk_bytes"]) // 2
    axes = {"design.z_M": Z, "design.H0": H}
    with pytest.raises(ValueError, match="lower `chunk_size`"):
        run_study(acc, freq_base, axes, chunk_size=64, progress=False, max_memory=limit)
    run_study(acc, freq_base, axes, chunk_size=4, progress=False, max_memory=limit)


_SHARDED = textwrap.dedent(
    """
    import jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    import schuler_jax as sj
    from schuler_jax import frequency_domain, run_study
    assert len(jax.devices()) == 8, jax.devices()
    base = {"design": sj.GyroPendulum(2.0, 4e-3, 1.5e-3, 1.6e-4, 2.5),
            "spectrum": sj.default_ship_spectrum()}
    axes = {"design.z_M": np.geomspace(5e-5, 5e-4, 5),
            "design.H0": np.array([1.0, 2.5, 6.0])}  # 15 points: padded on 8
    m = frequency_domain()
    one = run_study(m, base, axes, chunk_size=2, devices=1, progress=False)
    two = run_study(m, base, axes, chunk_size=2, devices=2, progress=False)
    many = run_study(m, base, axes, chunk_size=2, progress=False)
    assert one.attrs["n_devices"] == 1 and many.attrs["n_devices"] == 8
    for k in one.data_vars:
        # 2 and 8 devices run the same partitioned program: bit for bit.
        assert np.array_equal(two[k].values, many[k].values), k
        # 1 device is compiled without the SPMD partitioner: round-off.
        np.testing.assert_allclose(one[k].values, many[k].values, rtol=1e-15)
    print("IDENTICAL", len(one.data_vars))
    """
)


def test_sharded_over_8_host_devices_equals_unsharded():
    env = dict(os.environ)
    env["XLA_FLAGS"] = (
        env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=8"
    )
    env["JAX_ENABLE_X64"] = "1"
    env["JAX_PLATFORMS"] = "cpu"
    r = subprocess.run(
        [sys.executable, "-c", _SHARDED],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert "IDENTICAL 5" in r.stdout


def test_netcdf_round_trip_and_atomic_write(grid, tmp_path, monkeypatch):
    path = tmp_path / "study.nc"
    write_netcdf(grid, path)
    with xr.open_dataset(path, engine="scipy") as back:
        xr.testing.assert_identical(back.load(), grid)
    assert back["failed"].dtype == bool
    before = path.read_bytes()

    real = xr.Dataset.to_netcdf

    def interrupted(self, *args, **kwargs):
        real(self, *args, **kwargs)  # the work is done, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(xr.Dataset, "to_netcdf", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_netcdf(grid, path)
    with pytest.raises(KeyboardInterrupt):
        write_netcdf(grid, tmp_path / "new.nc")
    # No partial file, no temporary left; the old file is untouched.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.nc"]
    assert path.read_bytes() == before


def test_failed_points_are_masked_not_fatal(acc, freq_base):
    # z_M < 0 with a slow rotor: k < 0 and H0^2 + 4 A k < 0, unstable.
    ds = run_study(
        acc,
        freq_base,
        {"design.z_M": [-3.5e-2, 1.6e-4], "design.H0": [0.1, 2.5]},
        chunk_size=64,
        progress=False,
    )
    # M above A: unstable for the slow rotor, gyroscopically stable (so
    # computed) for the fast one, H0^2 + 4 A k = 6.24 > 0 (|z_M| = 3.5 cm: a
    # rigid body needs C <= 2 (A - m z_M^2), so |z_M| <= 3.54 cm here).
    failed = np.array([[True, False], [False, False]])
    np.testing.assert_array_equal(ds["failed"].values, failed)
    assert np.isnan(ds["acc_rms"].values[failed]).all()
    assert np.isfinite(ds["acc_rms"].values[~failed]).all()
    assert ds.attrs["n_failed"] == 1


@pytest.mark.slow
def test_linear_time_domain_failures_from_sol_result(design):
    # A fast rotor (nutation 5000 rad/s) needs more steps than max_steps
    # allows: diffrax's result (throw=False) marks it; an unstable design
    # (M above A, slow rotor) is masked; the rest equal simulate_linear.
    m = linear_time_domain(t1=0.2, n_save=5, max_steps=400)
    base = {"design": design, "motion": sj.AtRest(45.0)}
    ds = run_study(
        m,
        base,
        {"design.z_M": [-3.5e-2, 1.6e-4], "design.H0": [0.1, 20.0]},
        progress=False,
    )
    np.testing.assert_array_equal(ds["failed"].values, [[True, True], [False, True]])
    assert np.isnan(ds["acc_peak"].values[ds["failed"].values]).all()
    import diffrax

    d = design.replace(z_M=1.6e-4, H0=0.1)
    sol = simulate_linear(
        d,
        sj.AtRest(45.0),
        0.0,
        0.2,
        saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, 0.2, 5)),
        stepsize_controller=diffrax.PIDController(rtol=1e-8, atol=1e-12),
        max_steps=400,
    )
    ref = float(jnp.max(jnp.abs(sol.acceleration_term)))
    np.testing.assert_allclose(ds["acc_peak"].values[1, 0], ref, rtol=1e-10)


class _Counting:
    """A metric that counts how often it is traced: bad input must be refused
    before any work (tracing, compiling) starts."""

    def __init__(self):
        self.calls = 0

    def __call__(self, s):
        self.calls += 1
        return {"k": sj.stiffness(s["design"])}


@pytest.mark.parametrize(
    "axes, kwargs, match",
    [
        ({"design.zM": [1e-4]}, {}, r"axis `design.zM` names no field"),
        ({"spectrum.bands.swell.rms": [0.1]}, {}, r"`spectrum.bands` has no `swell`"),
        ({"motion.speed": [1.0]}, {}, r"`the scenario` has no `motion`"),
        ({"design.z_M": []}, {}, r"axis `design.z_M` is empty"),
        ({"design.z_M": [1e-4, np.nan]}, {}, r"non-finite values at indices \[1\]"),
        ({"design.z_M": [[1e-4]]}, {}, r"must be 1-D"),
        ({"design.m": [1.0, -2.0]}, {}, r"axis `design.m`: value -2"),
        ({"spectrum.bands.roll.rms": [-0.1]}, {}, r"outside the allowed range"),
        # The messages name the parameter, the value and the range that the
        # parameter's class states (`constraints_of`).
        (
            {"design.m": [1.0, -2.0]},
            {},
            r"value -2 is outside the allowed range \(0, inf\) kg of `GyroPendulum.m`",
        ),
        (
            {"spectrum.bands.roll.gamma": [3.3, 0.5]},
            {},
            r"value 0.5 is outside the allowed range \[1, inf\) of `WaveBand.gamma`",
        ),
        (
            {"design.A": [4e-3, 5e-4]},
            {},
            r"axis `design.A`: value 0.0005 is not allowed: `GyroPendulum.C` = "
            r"0.0015 must lie in \[0, 2 A - 2 m z_M\^2\] kg m\^2 .*, which is "
            r"\[0, 0.000999898\]",
        ),
        (
            {"design.z_M": [1e-4], "design.H0": [1, 2]},
            {"mode": "points"},
            "equal-length",
        ),
        ({"design.z_M": [1e-4]}, {"mode": "sobol"}, r"`mode` must be"),
        ({"design.z_M": [1e-4]}, {"mode": "lhs"}, r"needs `n_samples`"),
        ({"design.z_M": [1e-4]}, {"chunk_size": 0}, r"`chunk_size` must be"),
        (
            {
                "design.z_M": np.linspace(1e-4, 2e-4, 10_000),
                "design.H0": np.ones(10_000),
            },
            {"max_memory": 2**28},
            r"1e\+08 points|100,000,000 points",
        ),
    ],
)
def test_bad_input_refused_before_work(freq_base, axes, kwargs, match):
    m = _Counting()
    with pytest.raises(ValueError, match=match):
        run_study(m, freq_base, axes, progress=False, **kwargs)
    assert m.calls == 0


def test_bad_base_refused(freq_base, design):
    with pytest.raises(ValueError, match=r"both give|gives both `earth` and `motion`"):
        run_study(
            velocity_error(),
            {"design": design, "motion": sj.AtRest(45.0), "earth": sj.Earth()},
            {"design.z_M": [1e-4]},
            progress=False,
        )
    with pytest.raises(ValueError, match=r"needs `base\['motion'\]`"):
        run_study(velocity_error(), freq_base, {"design.z_M": [1e-4]}, progress=False)


def test_combined_axes_that_break_a_constraint_are_masked(design):
    # Each value alone is allowed with the base design (C = 1.5e-3, A = 4e-3),
    # but A = 1e-3 with C = 6e-3 breaks C <= 2 A: that point fails, the
    # others are computed.
    m = Metric(lambda s: {"k": sj.stiffness(s["design"])}, units="N m")
    ds = run_study(
        m,
        {"design": design},
        {"design.A": [1e-3, 4e-3], "design.C": [1.5e-3, 6e-3]},
        progress=False,
    )
    np.testing.assert_array_equal(ds["failed"].values, [[False, True], [False, False]])
    assert ds["design.C"].attrs["units"] == "kg m^2"


def test_a_class_that_states_its_constraints_is_checked_by_them(design):
    class SmallWorld(sj.Earth):
        __constraints__ = {
            **sj.constraints_of(sj.Earth),
            "g": ("m/s^2", "(0, 2]", "surface gravity of a small world"),
        }

    base = {"design": design, "motion": sj.AtRest(45.0, earth=SmallWorld(g=1.0))}
    m = _Counting()
    with pytest.raises(
        ValueError,
        match=r"axis `motion.earth.g`: value 3 is outside the allowed range "
        r"\(0, 2\] m/s\^2 of `SmallWorld.g` \(surface gravity of a small world\)",
    ):
        run_study(m, base, {"motion.earth.g": [1.0, 3.0]}, progress=False)
    assert m.calls == 0


def test_objective_landscape_is_the_objective_on_a_grid(design):
    ship = sj.default_ship_spectrum()
    spectrum = sj.MixedSpectrum({b: ship.bands[b] for b in ("manoeuvre", "roll")})
    objective = sj.FrequencyObjective(spectrum)
    ds = sj.objective_landscape(objective, design, (1.0, 4.0), n=3)
    assert ds["objective_rms"].dims == ("design.z_M", "design.H0")
    assert ds["objective_rms"].attrs["units"] == "rad"
    z, h = np.meshgrid(ds["design.z_M"], ds["design.H0"], indexing="ij")

    @jax.jit
    @jax.vmap
    def one(z, h):
        d = eqx.tree_at(lambda d: (d.z_M, d.H0), design, (z, h))
        return objective.rms(d), sj.tuning(d).z_M_nu2

    rms, z_nu2 = one(jnp.asarray(z.ravel()), jnp.asarray(h.ravel()))
    # vmapped in chunks vs vmapped at once: reductions vectorised differently.
    np.testing.assert_allclose(
        ds["objective_rms"].values.ravel(), rms, rtol=1e-12, atol=0
    )
    np.testing.assert_allclose(ds["z_M_nu2"], np.asarray(z_nu2)[:3], rtol=1e-13)
    bands = sum(ds[f"objective_rms_{b}"] ** 2 for b in spectrum.bands)
    np.testing.assert_allclose(ds["objective_rms"] ** 2, bands, rtol=1e-12)
    # z_M spans a third of the smallest to 3x the largest nu = 2 tuning.
    assert ds["design.z_M"][0] * 3 == pytest.approx(float(ds["z_M_nu2"].min()))


def test_old_names_are_the_new_ones():
    assert sj.acceleration_deviation is sj.frequency_domain
    assert sj.band_mean_squares is sj.horizon_mean_squares
    assert sj.acceleration_deviation().name == "frequency_domain"
