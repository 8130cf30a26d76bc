"""Replay along a recorded voyage: the program's default run with the known
truth of the shipped synthetic voyage, its bad-input messages, the
smoother's noise draws, and (must show) the deviation along the smoothed
track against the deviation along the true track, within the uncertainty the
replay reports.

Compilation dominates (the linear batch, the nonlinear model: ~15-25 s CPU
each), so the program runs once, on the whole voyage, and the uncertainty
check reads its netCDF."""

import importlib.util
import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

import schuler_jax as sj

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VOYAGES = os.path.join(ROOT, "examples", "voyages")
# A real moving receiver (68 fixes, .log: the format told by content) and a
# real PX4 flight (tests/data/README.md).
NMEA = os.path.join(ROOT, "tests", "data", "nmea", "haicom-305N.log")
ULOG = os.path.join(ROOT, "tests", "data", "ulog", "sample_log_small.ulg")
ARCSEC = math.pi / (180 * 3600)


def _module(name, path):
    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, path))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def program():
    return _module("replay_program", os.path.join("optimise", "replay.py"))


@pytest.fixture(scope="module")
def design():
    g = sj.GyroPendulum.floated_gyro_vertical()
    return g.replace(z_M=sj.tuning(g).z_M_nu2)


@pytest.fixture(scope="module")
def log():
    return sj.read_csv(os.path.join(VOYAGES, "voyage.csv"))


# --------------------------------------------------------------------------
# The program
# --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def program_run(program, tmp_path_factory):
    """The default run (shipped voyage, tuned design, 32 noise draws) with the
    voyage's true track as the reference."""
    out = tmp_path_factory.mktemp("replay")
    truth = os.path.join(VOYAGES, "truth.csv")
    rc = program.main(["--truth", truth, "--out", str(out)])
    return rc, out


def test_program_writes_netcdf_and_figure(program_run):
    rc, out = program_run
    assert rc == 0
    with open(out / "replay.png", "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    with xr.open_dataset(out / "replay.nc") as ds:
        np.testing.assert_array_equal(ds["time"].values, np.arange(1201.0))
        assert ds["time"].attrs["units"] == "s"
        for model in ("linear", "nonlinear", "truth"):
            for axis in ("east", "north"):
                d = ds[f"deviation_{model}_{axis}"]
                assert d.attrs["units"] == "rad" and np.all(np.isfinite(d.values))
        assert ds["deviation_sigma_east"].attrs["units"] == "rad"
        assert ds["acceleration_sigma_north"].attrs["units"] == "m/s^2"
        # Quasi-steady at 54 N: the Earth-rate offset iH0 v/(Rk), ~35 mrad North.
        assert 0.03 < float(ds["deviation_linear_north"][0]) < 0.04
        # The two models agree to arc-seconds over the voyage: (8) has the
        # stiffness change |v|^2/(gR) of the Earth-rate speed that (17) drops.
        diff = ds["deviation_nonlinear_east"] - ds["deviation_linear_east"]
        assert 0.1 * ARCSEC < float(np.abs(diff).max()) < 20 * ARCSEC
        assert ds.attrs["ensemble"] == 32 and ds.attrs["source"].endswith("voyage.csv")
        # The solver's steps land on the fixes: at least one step per fix
        # interval, over the fixes padded to the length bucket (2048 for 1201
        # fixes; measured 2295 and 2053 steps).
        assert ds.attrs["padded_to"] == 2048
        for model in ("linear", "nonlinear"):
            assert 2047 <= ds.attrs[f"steps_{model}"] < 1.2 * 2048
        # The steady offset i H0 v/(R k) is nearly all of the deviation.
        steady = ds["deviation_steady_north"].values
        assert 0.03 < steady[0] < 0.04
        np.testing.assert_allclose(
            steady[0], ds["deviation_linear_north"].values[0], rtol=1e-9
        )
    assert not [p for p in os.listdir(out) if p.startswith(".tmp")]


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--span", "-5"], ["--span", "> 0 s"]),
        (["--span", "0.5"], ["--span", "fewer than 2 samples"]),
        (["--span", "abc"], ["--span", "invalid float"]),
        (["--design", "A=-1"], ["--design", "`A`", "> 0 kg m^2"]),
        (["--design", "C=1"], ["--design", "`C`", "in [0, 2 A - 2 m z_M^2]"]),
        (["--design", "Q=1"], ["--design", "unknown field 'Q'"]),
        (["--design", "z_M=abc"], ["--design", "z_M must be a number [m]"]),
        (["--design", "H0=0,z_M=-1e-3"], ["--design", "not stable"]),
        (["--ensemble", "-1"], ["--ensemble", ">= 0"]),
        (["--seed", "-3"], ["--seed", ">= 0"]),
        (["--sigma", "0"], ["--sigma", "> 0 m"]),
        (["nowhere.csv"], ["LOG", "no such file"]),
        ([os.path.join(ROOT, "pyproject.toml")], ["LOG", "unknown format", "--format"]),
        (["--max-gap", "-1"], ["--max-gap", "> 0 s"]),
        (["--jerk-psd", "0"], ["--jerk-psd", "> 0 m^2/s^5"]),
        (["--uere", "nan"], ["--uere", "> 0 m"]),
        (["--optional", "speed"], ["--optional", "NMEA logs only"]),
        ([NMEA, "--optional", "speed,depth"], ["--optional", "'depth'"]),
        ([NMEA, "--max-gap", "0.5"], ["line", "`--max-gap`", "pass a larger"]),
        ([NMEA, "--format", "csv"], ["line 11", "no column `time`"]),
        ([ULOG, "--imu", os.path.join(VOYAGES, "imu.csv")], ["--imu", "--gps-only"]),
        (["--imu", "nowhere.csv"], ["--imu", "no such file"]),
    ],
)
def test_program_bad_input_exits_2_with_one_line(program, capsys, argv, words):
    try:
        rc = program.main(argv)
    except SystemExit as exc:  # argparse's own checks
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("replay: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in err, err


@pytest.fixture(scope="module")
def real_runs(program, tmp_path_factory):
    """The program end to end on the real capture and then on the real
    flight's GPS (`--gps-only`): logs of 68 and 32 fixes, one length bucket
    (256), so the second run reuses the first one's compiled programs."""
    import contextlib
    import io

    runs = {}
    for name, argv in (("nmea", [NMEA]), ("ulog", [ULOG, "--gps-only"])):
        out = tmp_path_factory.mktemp(f"replay_{name}")
        text, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(text), contextlib.redirect_stderr(err):
            rc = program.main(argv + ["--ensemble", "8", "--out", str(out)])
        runs[name] = rc, out, text.getvalue(), err.getvalue()
    return runs


@pytest.mark.parametrize("name, fixes", [("nmea", 68), ("ulog", 32)])
def test_program_replays_real_logs(real_runs, name, fixes):
    rc, out, text, err = real_runs[name]
    assert rc == 0, err
    assert "Traceback" not in err
    assert "steady offset (Earth rate and velocity" in text
    assert "motion's deviation, linear (17)" in text
    with xr.open_dataset(out / "replay.nc") as ds:
        assert ds["time"].shape == (fixes,) and ds.attrs["padded_to"] == 256
        dev = ds["deviation_linear_east"] + 1j * ds["deviation_linear_north"]
        steady = ds["deviation_steady_east"] + 1j * ds["deviation_steady_north"]
        motion = np.abs((dev - steady).values)
        sigma = np.hypot(ds["deviation_sigma_east"], ds["deviation_sigma_north"])
        assert np.all(np.isfinite(motion)) and np.all(np.isfinite(sigma.values))
        # The steady offset (tens of mrad) dwarfs what the motion causes
        # (arc-seconds on a walk or a short hop).
        assert np.all(np.abs(steady.values) > 0.02)
        assert motion.max() < 100 * ARCSEC
        # The models differ by the stiffness change |v|^2/(gR) of the
        # Earth-rate speed that (17) drops: a slow drift of ~1 arcsec/min,
        # here more than the motion causes (0.03 arcsec on this walk).
        nl = ds["deviation_nonlinear_east"] + 1j * ds["deviation_nonlinear_north"]
        assert float(np.abs(nl - dev).max()) < 20 * ARCSEC


def test_a_padded_accelerometer_log_holds_its_last_value():
    """`sj.replay` pads an accelerometer log to its length bucket and solves
    over the padding too: the padded log is the log up to its last sample and
    holds the last value after it (the last piece's cubic, extrapolated over
    the padding, ran the PX4 flight's solve out of steps)."""
    from schuler_jax.voyage import _imu

    flight = sj.read_ulog(ULOG)
    track = sj.SmoothedTrack.from_log(flight.gps)
    log = sj.SpecificForceReplay.from_log(track, flight.imu)
    t = np.asarray(log.times)
    extra = t[-1] + 0.005 * np.arange(1, 41)
    padded = _imu._simulation_copy(log, track, extra)
    inside = np.linspace(t[0], t[-1], 4001)
    a, b = (np.asarray(jax.vmap(m._logged)(inside)) for m in (log, padded))
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.abs(a).max())
    after = np.asarray(jax.vmap(padded._logged)(np.concatenate([extra, extra + 1])))
    np.testing.assert_array_equal(after, np.broadcast_to(after[0], after.shape))
    np.testing.assert_allclose(after[0], a[-1], rtol=0, atol=1e-12 * np.abs(a).max())


def test_program_replays_the_flight_with_its_accelerometer(program, tmp_path):
    """The PX4 flight end to end with its own accelerometer (the default for a
    ULog): the deviation its motion causes is finite, within arc-seconds,
    and the linear and nonlinear models agree."""
    import contextlib
    import io

    text, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(text), contextlib.redirect_stderr(err):
        rc = program.main([ULOG, "--ensemble", "8", "--out", str(tmp_path)])
    assert rc == 0, err.getvalue()
    with xr.open_dataset(tmp_path / "replay.nc") as ds:
        dev = ds["deviation_linear_east"] + 1j * ds["deviation_linear_north"]
        steady = ds["deviation_steady_east"] + 1j * ds["deviation_steady_north"]
        motion = np.abs((dev - steady).values)
        assert np.all(np.isfinite(motion)) and motion.max() < 100 * ARCSEC
        nl = ds["deviation_nonlinear_east"] + 1j * ds["deviation_nonlinear_north"]
        assert float(np.abs(nl - dev).max()) < 20 * ARCSEC


def test_program_messages_name_its_own_options(program):
    """A library or diffrax message, reprinted, names what this program has:
    its options, not the library's arguments (it has no `max_steps`)."""
    text = program.options(
        "pass a larger `max_gap`. The maximum number of solver steps was "
        "reached. Try increasing `max_steps`."
    )
    assert "`--max-gap`" in text and "`--gps-only`" in text
    assert "max_steps" not in text and "`max_gap`" not in text


def test_program_bad_file_names_the_line(program, capsys, tmp_path):
    rows = open(os.path.join(VOYAGES, "voyage.csv")).read().splitlines()
    fields = rows[12].split(",")
    fields[1] = "91.0"
    rows[12] = ",".join(fields)
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(rows) + "\n")
    assert program.main([str(path)]) == 2
    err = capsys.readouterr().err
    assert "line 13" in err and "`lat`" in err and "[-90, 90]" in err, err


# --------------------------------------------------------------------------
# The smoother's error model and the library function
# --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_track(log):
    return sj.SmoothedTrack.from_log(log.head(150))


def test_noise_samples_have_the_reported_noise_variance(short_track):
    draws = short_track.noise_samples(400, seed=3)
    assert draws.shape == (400, 151, 3, 3)
    # acceleration_sigma^2 = noise variance + bias^2 at each fix.
    sd = np.asarray(short_track.acceleration_sigma)
    bias = np.asarray(short_track.state_bias)[:, :, 2]
    ratio = np.mean(draws[:, :, :, 2] ** 2, axis=0) / (sd**2 - bias**2)
    # Monte Carlo: 400 draws give the variance to ~7 % at each fix, ~1 % mean.
    assert 0.97 < ratio.mean() < 1.03
    assert 0.75 < ratio.min() and ratio.max() < 1.3
    # Reproducible, and the draws are correlated over the smoother's memory.
    np.testing.assert_array_equal(draws[:2], short_track.noise_samples(2, seed=3))
    a = draws[:, 40:110, 0, 2]
    lag1 = np.mean(a[:, 1:] * a[:, :-1]) / np.mean(a**2)
    assert lag1 > 0.9


def test_perturbed_and_head(short_track, log):
    moved = short_track.perturbed(np.ones((151, 3, 3)))
    np.testing.assert_allclose(moved.states, short_track.states + 1.0)
    with pytest.raises(ValueError, match="`delta` must have shape"):
        short_track.perturbed(np.ones((3, 3)))
    assert len(log.head(60.0)) == 61 and log.head(60.0).places[-1] == log.places[60]
    with pytest.raises(ValueError, match="`span` must be finite and > 0"):
        log.head(-1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(ensemble=-1), "`ensemble` must be an integer >= 0"),
        (dict(models=("exact",)), "`models` must be a subset"),
        (dict(models=("nonlinear",)), "need the linear model"),
        (dict(rtol=0.0), r"`rtol` must be in \(0, 0.001\]"),
        (dict(references={"linear": sj.AtRest(0.0)}), "a name must be"),
        (dict(ts=[0.0, 2.0, 1.0]), "`ts` must be finite and strictly increasing"),
    ],
)
def test_replay_bad_arguments(design, short_track, kwargs, match):
    with pytest.raises(ValueError, match=match):
        sj.replay(design, short_track, **kwargs)


def test_replay_refuses_unstable_design_and_ensemble_without_smoother(design):
    unstable = design.replace(H0=0.0, z_M=-1e-3)  # a hanging-up pendulum
    course = sj.Course(54.0, 10.0, 60.0, 8.0)
    with pytest.raises(ValueError, match="`design` is not stable"):
        sj.replay(unstable, course, ts=[0.0, 1.0], ensemble=0)
    with pytest.raises(ValueError, match="need a SmoothedTrack"):
        sj.replay(design, course, ts=[0.0, 1.0])


# --------------------------------------------------------------------------
# Must show: the deviation along the reconstruction is within its reported
# uncertainty of the deviation along the true track
# --------------------------------------------------------------------------


def test_truth_file_is_the_true_track():
    """The program's reference is the exact spline through the true positions
    of truth.csv (written to 1e-9 deg); its kinematics are the generator's
    own (the file's velocity and acceleration columns, written from the
    `Course` of examples/make_voyages.py before rounding)."""
    truth = np.loadtxt(os.path.join(VOYAGES, "truth.csv"), delimiter=",", skiprows=1)
    spline = sj.read_csv(os.path.join(VOYAGES, "truth.csv")).recorded_track()
    kin = jax.jit(jax.vmap(sj.voyage.earth_relative_kinematics, in_axes=(None, 0)))
    got = np.asarray(kin(spline, jnp.asarray(truth[:, 0])))[:, :, :2]
    assert np.abs(got[:, 0] - truth[:, 3:5]).max() < 1e-3  # m/s
    # < 1e-3 m/s^2: the file's 0.1 mm rounding, differentiated twice; ten
    # times below the smoother's error, and the gyro filters it (with the
    # generator's Course as the reference instead, the deviation changes by
    # ~1e-8 rad, 0.5 % of the reported sigma).
    assert np.abs(got[:, 1] - truth[:, 5:7]).max() < 1e-3  # m/s^2


def test_deviation_within_reported_uncertainty_of_the_truth(program_run):
    _, out = program_run
    with xr.open_dataset(out / "replay.nc") as ds:
        for axis in ("east", "north"):
            diff = (
                ds[f"deviation_linear_{axis}"] - ds[f"deviation_truth_{axis}"]
            ).values
            sigma = ds[f"deviation_sigma_{axis}"].values
            within = {k: float(np.mean(np.abs(diff) <= k * sigma)) for k in (1, 2, 3)}
            rms_diff = float(np.sqrt(np.mean(diff**2)))
            rms_sigma = float(np.sqrt(np.mean(sigma**2)))
            truth = ds[f"deviation_truth_{axis}"].values
            swing = float(np.ptp(truth))
            print(
                f"{axis}: |smoothed - true| rms {rms_diff / ARCSEC:.3f} arcsec, "
                f"sigma rms {rms_sigma / ARCSEC:.3f} arcsec, within 1/2/3 sigma "
                f"{within[1]:.3f}/{within[2]:.3f}/{within[3]:.3f}; the voyage "
                f"moves the deviation by {swing / ARCSEC:.0f} arcsec"
            )
            # Within the reported uncertainty: 3 sigma at >= 95 % of the times
            assert within[3] >= 0.95
            # ... with a sigma that is not inflated to get there (one 3 times
            # too wide puts ~99 % within 1 sigma and fails here).
            assert 0.5 <= within[1] <= 0.9
            assert 0.5 < rms_diff / rms_sigma < 2.0
            # Teeth: the carrier moves the deviation by far more than that.
            assert swing > 100 * rms_sigma
