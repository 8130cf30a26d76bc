"""Bad input across the public constructors, the library's entry points, the
command line and the programs (issue 18): every case gives a clear error that
names the parameter (and, where it has one, its range), never a traceback, a
raw numpy/MLIR/equinox error or a silent wrong answer.

Library: a `ValueError` (or a `TypeError` that is also one) whose first line
names the parameter in backticks. Command line and programs: exit status 2 and
one line on stderr naming the option.
"""

import importlib.util
import json
import math
import pathlib
import sys

import jax
import jax.numpy as jnp
import pytest

import schuler_jax as sj
from schuler_jax.cli import main as cli_main

ROOT = pathlib.Path(__file__).resolve().parent.parent
INF, NAN = math.inf, math.nan


def gyro(**kw):
    return sj.GyroPendulum(
        **{"m": 2.0, "A": 4e-3, "C": 3e-3, "z_M": 1e-4, "H0": 2.5, **kw}
    )


def rotor(**kw):
    args = {
        "rotor_mass": 1.2,
        "rotor_A": 1.5e-3,
        "rotor_C": 1e-3,
        "spin": 2513.3,
        "housing_mass": 0.8,
        "housing_A": 2.5e-3,
    }
    return sj.GyroPendulum.from_rotor(**{**args, **kw})


SHIP = sj.default_ship_spectrum()
REST = sj.AtRest(45.0)
# The rigid-body range of C, as the message states it.
RIGID = "`C` must be finite and in [0, 2 A - 2 m z_M^2]"
KEY = jax.random.key(0)

# (case id, call, the words the first line of the message must contain)
LIBRARY = [
    ("m<0", lambda: gyro(m=-1.0), "`m`"),
    ("m=0", lambda: gyro(m=0.0), "`m`"),
    ("m nan", lambda: gyro(m=NAN), "`m`"),
    ("m str", lambda: gyro(m="2"), "`m`"),
    ("m bool", lambda: gyro(m=True), "`m`"),
    ("m None", lambda: gyro(m=None), "`m`"),
    ("m shape", lambda: gyro(m=jnp.ones(3)), "`m`"),
    ("A=0", lambda: gyro(A=0.0), "`A`"),
    ("A str", lambda: gyro(A="heavy"), "`A`"),
    ("C<0", lambda: gyro(C=-1e-3), "`C`"),
    ("C>2A", lambda: gyro(C=9e-3), "`C`"),
    ("z_M nan", lambda: gyro(z_M=NAN), "`z_M`"),
    ("z_M complex", lambda: gyro(z_M=1j), "`z_M`"),
    ("H0 inf", lambda: gyro(H0=INF), "`H0`"),
    ("Earth R<0", lambda: sj.Earth(R=-1.0), "`R`"),
    ("Earth g=0", lambda: sj.Earth(g=0.0), "`g`"),
    ("Earth Omega nan", lambda: sj.Earth(Omega=NAN), "`Omega`"),
    ("AtRest lat 91", lambda: sj.AtRest(91.0), "`lat`"),
    ("AtRest lat nan", lambda: sj.AtRest(NAN), "`lat`"),
    ("AtRest lat str", lambda: sj.AtRest("north"), "`lat`"),
    ("Course speed<0", lambda: sj.Course(45.0, 0.0, 0.0, -1.0), "`speed`"),
    ("Course lat 95", lambda: sj.Course(95.0), "`lat`"),
    ("Course bad change", lambda: sj.Course(45.0, speed_changes=(1.0,)), "SpeedChange"),
    ("Turn rate 0", lambda: sj.Turn(0.0, 90.0, 0.0), "`rate`"),
    ("Turn ramp<0", lambda: sj.Turn(0.0, 90.0, 0.5, -1.0), "`ramp`"),
    ("SpeedChange duration 0", lambda: sj.SpeedChange(0.0, 1.0, 0.0), "`duration`"),
    (
        "SpeedChange below 0 m/s",
        lambda: sj.Course(45.0, speed=5.0, speed_changes=(sj.SpeedChange(0, -6, 10),)),
        "`speed_changes`",
    ),
    ("Roll period 0", lambda: sj.Roll(5.0, 0.0), "`period`"),
    ("Roll amplitude<0", lambda: sj.Roll(-5.0, 10.0), "`amplitude`"),
    ("Roll lever shape", lambda: sj.Roll(5.0, 10.0, lever=(1.0, 2.0)), "`lever`"),
    ("Pitch period nan", lambda: sj.Pitch(2.0, NAN), "`period`"),
    ("Heave period nan", lambda: sj.Heave(1.0, NAN), "`period`"),
    ("Vibration shape", lambda: sj.Vibration(0.1, -50.0), "`amplitude`"),
    ("Composite carrier", lambda: sj.Composite("ship", ()), "`carrier`"),
    (
        "Composite perturbation",
        lambda: sj.Composite(sj.AtRest(45.0), ("x",)),
        "`perturbations`",
    ),
    (
        "RecordedTrack backward",
        lambda: sj.RecordedTrack([0.0, 2.0, 1.0], [0.0] * 3, [0.0] * 3),
        "`times`",
    ),
    (
        "RecordedTrack too short",
        lambda: sj.RecordedTrack([0.0, 1.0], [0.0] * 2, [0.0] * 2),
        "`times`",
    ),
    (
        "RecordedTrack lat 91",
        lambda: sj.RecordedTrack([0.0, 1.0, 2.0], [91.0] * 3, [0.0] * 3),
        "`lat`",
    ),
    ("MixedSpectrum empty", lambda: sj.MixedSpectrum({}), "`bands`"),
    ("MixedSpectrum band", lambda: sj.MixedSpectrum({"a": 1}), "`bands['a']`"),
    ("LogNormalBand rms<0", lambda: sj.LogNormalBand(-1.0, 1.0, 1.0), "`rms`"),
    ("frequency_grid n=0", lambda: sj.frequency_grid(SHIP, n=0), "`n`"),
    ("variance n=0", lambda: sj.stationary_variance(gyro(), SHIP, n=0), "`n`"),
    (
        "realise_lines n=-1",
        lambda: sj.realise_lines(SHIP, KEY, n_lines=-1),
        "`n_lines`",
    ),
    ("realise_lines n=0", lambda: sj.realise_lines(SHIP, KEY, n_lines=0), "`n_lines`"),
    ("FreeFall height<0", lambda: sj.FreeFall(-1.0, 0.8), "`height`"),
    ("FreeFall height 1e7", lambda: sj.FreeFall(1e7, 0.8), "`height`"),
    ("FreeFall lat 2 rad", lambda: sj.FreeFall(100.0, 2.0), "`latitude`"),
    (
        "DesignSpace field",
        lambda: sj.DesignSpace(gyro(), {"nope": (1.0, 2.0)}),
        "`bounds`",
    ),
    (
        "DesignSpace bounds",
        lambda: sj.DesignSpace(gyro(), {"z_M": (2e-4, 1e-4)}),
        "`bounds['z_M']`",
    ),
    (
        "optimise steps 0",
        lambda: sj.optimise(lambda x: jnp.sum(x**2), jnp.ones(2), steps=0),
        "`steps`",
    ),
    (
        "optimise lr<0",
        lambda: sj.optimise(lambda x: jnp.sum(x**2), jnp.ones(2), learning_rate=-1.0),
        "`learning_rate`",
    ),
    (
        "optimise optimiser",
        lambda: sj.optimise(lambda x: jnp.sum(x**2), jnp.ones(2), optimiser="sgd"),
        "`optimiser`",
    ),
    ("check_writable file", lambda: sj.check_writable(__file__ + "/sub"), "`--out`"),
    # A design no rigid body has: C <= 2 (A - m z_M^2) (parallel-axis theorem and
    # the triangle inequality about the centre of mass), so A >= m z_M^2.
    ("z_M 1 m: A < m z_M^2", lambda: gyro(z_M=1.0), RIGID + " kg m^2"),
    ("z_M -0.05 m: C > 2 A_cm", lambda: gyro(z_M=-0.05), "which is [0, -0.002]"),
    ("erection_limit<0", lambda: gyro(erection_limit=-1.0), "`erection_limit` must"),
    # from_rotor: each part alone (the housing cannot make up for the rotor).
    ("rotor_mass<0", lambda: rotor(rotor_mass=-0.2), "`rotor_mass` must be finite"),
    ("rotor_A<0", lambda: rotor(rotor_A=-1e-3), "`rotor_A` must be finite and > 0"),
    ("rotor_C>2 rotor_A", lambda: rotor(rotor_C=4e-3), "`rotor_C` must be finite and"),
    ("housing_C>2 housing_A", lambda: rotor(housing_C=6e-3), "in [0, 2 housing_A]"),
    ("housing_A<0", lambda: rotor(housing_A=-1e-4), "`housing_A` must be finite"),
    ("rotor_mass str", lambda: rotor(rotor_mass="1.2"), "`rotor_mass` must be a real"),
    ("DesignSpace infeasible corner", lambda: sj.DesignSpace(
        gyro(), {"z_M/z_26": (0.01, 100.0), "H0": (0.5, 10.0)}), "`bounds`: a corner"),
    # Times: refused before any solve (not a solver failure, not 2^20 steps).
    ("simulate_linear t1<t0", lambda: sj.simulate_linear(gyro(), REST, 0.0, -10.0),
        "`t1` = -10 s is before `t0` = 0 s"),
    ("simulate_linear t1 nan", lambda: sj.simulate_linear(gyro(), REST, 0.0, NAN),
        "`t1` must be a finite time"),
    ("simulate_linear t0 inf", lambda: sj.simulate_linear(gyro(), REST, INF, 1.0),
        "`t0` must be a finite time"),
    ("simulate_nonlinear t1<t0",
        lambda: sj.simulate_nonlinear(gyro(), REST, 0.0, -10.0), "`t1` = -10 s"),
    ("simulate_nonlinear t1 nan",
        lambda: sj.simulate_nonlinear(gyro(), REST, 0.0, NAN), "`t1` must be a finite"),
    ("simulate_nonlinear t1 inf",
        lambda: sj.simulate_nonlinear(gyro(), REST, 0.0, INF), "`t1` must be a finite"),
    ("linear_closed_form ts back",
        lambda: sj.linear_closed_form(gyro(), REST, jnp.array([10.0, 0.0])),
        "`ts` must be increasing"),
    ("linear_closed_form ts nan",
        lambda: sj.linear_closed_form(gyro(), REST, jnp.array([0.0, NAN])),
        "`ts` must be finite"),
    ("compare_models ts inf",
        lambda: sj.compare_models(gyro(), REST, jnp.array([0.0, INF])),
        "`ts` must be finite"),
]  # fmt: skip

# Wrong types: a `TypeError` (that is also a `ValueError`) naming the argument
# and the type expected, not an AttributeError from inside.
TYPES = [
    ("simulate_linear design dict",
        lambda: sj.simulate_linear({"m": 2.0}, REST, 0.0, 1.0), "`design`"),
    ("simulate_linear motion float",
        lambda: sj.simulate_linear(gyro(), 45.0, 0.0, 1.0), "`motion`"),
    ("simulate_linear t1 str",
        lambda: sj.simulate_linear(gyro(), REST, 0.0, "10"), "`t1`"),
    ("simulate_nonlinear design float",
        lambda: sj.simulate_nonlinear(1.0, REST, 0.0, 1.0), "`design`"),
    ("simulate_nonlinear motion str",
        lambda: sj.simulate_nonlinear(gyro(), "ship", 0.0, 1.0), "`motion`"),
    ("linear_closed_form design dict",
        lambda: sj.linear_closed_form({}, REST, jnp.array([0.0, 1.0])), "`design`"),
    ("compare_models motion str",
        lambda: sj.compare_models(gyro(), "ship", jnp.array([0.0, 1.0])), "`motion`"),
    ("modes design dict", lambda: sj.modes({"m": 2.0}), "`design`"),
    ("modes earth float", lambda: sj.modes(gyro(), 6.371e6), "`earth`"),
    ("tuning design float", lambda: sj.tuning(2.0), "`design`"),
    ("fast_gyro_tuning design dict", lambda: sj.fast_gyro_tuning({}), "`design`"),
    ("transfer_function design dict",
        lambda: sj.transfer_function({}, 1.0), "`design`"),
]  # fmt: skip


@pytest.mark.parametrize(
    "call, words", [c[1:] for c in TYPES], ids=[c[0] for c in TYPES]
)
def test_library_wrong_type_raises_a_type_error_naming_it(call, words):
    with pytest.raises(TypeError) as err:
        call()
    assert isinstance(err.value, ValueError)  # one `except ValueError` catches all
    first = str(err.value).splitlines()[0]
    assert first.startswith(words + " must be "), first


@pytest.mark.parametrize(
    "call, words", [c[1:] for c in LIBRARY], ids=[c[0] for c in LIBRARY]
)
def test_library_bad_input_raises_a_clear_error(call, words):
    with pytest.raises(ValueError) as err:
        call()
    first = str(err.value).splitlines()[0]
    assert words in first, first


def assert_exits_2(capsys, main, argv, words):
    """`main(argv)` exits 2 with one last line on stderr containing `words`."""
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's own errors
        code = stop.code
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert words in last, last


GYRO = ["--m", "2", "--A", "4e-3", "--C", "3e-3"]
CLI = [
    (
        "modes m<0",
        ["modes", "--m", "-1", "--A", "4e-3", "--C", "3e-3", "--z-M", "1e-4"],
        "`m`",
    ),
    (
        "modes m nan",
        [
            "modes",
            *GYRO[:0],
            "--m",
            "nan",
            "--A",
            "4e-3",
            "--C",
            "3e-3",
            "--z-M",
            "1e-4",
        ],
        "`m`",
    ),
    (
        "modes m abc",
        ["modes", "--m", "abc", "--A", "4e-3", "--C", "3e-3", "--z-M", "1e-4"],
        "--m",
    ),
    ("modes missing", ["modes", "--m", "2"], "--A"),
    (
        "modes C>2A",
        ["modes", "--m", "2", "--A", "4e-3", "--C", "9e-3", "--z-M", "1e-4"],
        "`C`",
    ),
    ("tune A=0", ["tune", "--m", "2", "--A", "0", "--C", "3e-3", "--H0", "2.5"], "`A`"),
    ("unknown command", ["spin"], "invalid choice"),
    ("freefall height<0", ["freefall", "--height", "-1", "--lat", "45"], "height"),
    ("freefall height 1e7", ["freefall", "--height", "1e7", "--lat", "45"], "height"),
    ("freefall height 1e12", ["freefall", "--height", "1e12", "--lat", "45"], "height"),
    (
        "freefall v0 1e5",
        [
            "freefall",
            "--height",
            "100",
            "--lat",
            "45",
            "--v0",
            "1e5",
            "--cos-gamma",
            "1",
        ],
        "v0",
    ),
    ("freefall lat 91", ["freefall", "--height", "100", "--lat", "91"], "--lat"),
    # Negative numbers in scientific notation parse, then meet the range check.
    ("modes z_M -1", ["modes", *GYRO, "--z-M", "-1"], RIGID),
    ("modes z_M 1 (A < m z_M^2)", ["modes", *GYRO, "--z-M", "1", "--H0", "2.5"],
        "for A = 0.004, m = 2, z_M = 1"),
    ("modes z_M -inf", ["modes", *GYRO, "--z-M", "-inf"], "`z_M` must be finite"),
    ("modes m -2e-1", ["modes", "--m", "-2e-1", *GYRO[2:], "--z-M", "1e-4"],
        "`m` must be finite and > 0 kg"),
    ("modes damping -1e-3", ["modes", *GYRO, "--z-M", "1e-4", "--damping", "-1e-3"],
        "`damping` must be finite and >= 0 N m s"),
    ("modes erection -1e+2", ["modes", *GYRO, "--z-M", "1e-4", "--erection", "-1e+2"],
        "`erection` must be finite and >= 0 N m/rad"),
    ("response s 2.5", ["response", *GYRO, "--z-M", "1e-4", "--period", "10",
        "--velocity-correction", "2.5"], "`velocity_correction` must be finite and in"),
    ("response period -1e1", ["response", *GYRO, "--z-M", "1e-4", "--period", "-1e1"],
        "`period`"),
    ("tune C -3e-3", ["tune", "--m", "2", "--A", "4e-3", "--C", "-3e-3"],
        "`C` must be finite and in [0, 2 A - 2 m z_M^2] kg m^2"),
]  # fmt: skip

# Answers that are right as numbers but describe no usable instrument: exit 0,
# the JSON flag false and one line on stderr saying why (the `tune` contract).
FLAGGED = [
    ("tune H0 1e6: z_M 63 m", ["tune", *GYRO, "--H0", "1e6"], "feasible",
        "infeasible: no rigid body has the nu = 2 tuning z_M = 63.2458 m"),
    ("tune C > 4A/3", ["tune", "--m", "2", "--A", "4e-3", "--C", "6e-3", "--H0", "2.5"],
        "body_pendulum_stable", "C > 4A/3"),
    ("tune body C > 4A/3", ["tune", "--m", "2", "--A", "4e-3", "--C", "6e-3"],
        "body_pendulum_stable", "the body pendulum (H0 = 0) at A/(mR) is unstable"),
    ("modes C > 4A/3 unstable", ["modes", "--m", "2", "--A", "4e-3", "--C", "6e-3",
        "--z-M", "1e-12"], "stable", "unstable"),
]  # fmt: skip


@pytest.mark.parametrize(
    "argv, key, words", [c[1:] for c in FLAGGED], ids=[c[0] for c in FLAGGED]
)
def test_cli_flags_what_no_instrument_can_be(capsys, argv, key, words):
    code = cli_main([*argv, "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and "Traceback" not in err
    assert json.loads(out)[key] is False
    assert words in err.strip().splitlines()[-1], err


@pytest.mark.parametrize("argv, words", [c[1:] for c in CLI], ids=[c[0] for c in CLI])
def test_cli_bad_input_exits_2_with_one_line(capsys, argv, words):
    assert_exits_2(capsys, cli_main, argv, words)


def _program(name):
    # As `python optimise/NAME.py` would: the program's folder on the path,
    # for the programs' shared command line (`optimise/_tune_options.py`).
    if str(ROOT / "optimise") not in sys.path:
        sys.path.insert(0, str(ROOT / "optimise"))
    spec = importlib.util.spec_from_file_location(
        name, ROOT / "optimise" / f"{name}.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


PROGRAMS = [
    ("tune steps 0", ["--steps", "0"], "--steps"),
    ("tune steps -1", ["--steps", "-1"], "--steps"),
    ("tune lr<0", ["--optimiser", "adam", "--lr", "-1"], "--lr"),
    ("tune lr nan", ["--lr", "nan"], "--lr"),
    ("tune z0 0", ["--z0", "0"], "--z0"),
    ("tune grid 0", ["--grid", "0"], "--grid"),
    ("tune horizon 0", ["--horizon-h", "0"], "--horizon-h"),
    ("tune bands", ["--bands", "foo"], "--bands"),
    ("tune weights", ["--weights", "roll=x"], "--weights"),
    ("tune weights band", ["--weights", "swell=1"], "--weights"),
    ("tune h0 bounds", ["--h0-bounds", "1"], "--h0-bounds"),
    ("tune span", ["--model", "linear-time", "--span", "-1"], "--span"),
    ("tune out is a file", ["--out", __file__], "--out"),
    # A box whose corner no rigid body has (z_M = 6.3 cm at H0 = 10 kg m^2/s).
    ("tune z box", ["--z-ratio-bounds", "0.01,100"], "a corner of the box is invalid"),
    ("tune samples", ["--samples", "2"], "--samples"),
    ("tune quantile", ["--quantile", "1.5"], "--quantile"),
    ("tune damping bounds", ["--damping-bounds", "1"], "--damping-bounds"),
    ("tune unstable box", ["--damping-bounds", "0,1"], "unstable"),
]


@pytest.mark.parametrize(
    "argv, words", [c[1:] for c in PROGRAMS], ids=[c[0] for c in PROGRAMS]
)
def test_program_bad_input_exits_2_with_one_line(capsys, tmp_path, argv, words):
    tune = _program("tune_gyro")
    if "--out" not in argv:
        argv = [*argv, "--out", str(tmp_path / "out")]
    assert_exits_2(capsys, tune.main, argv, words)
    assert not (tmp_path / "out" / "results.json").exists()


def test_the_table_is_large_enough():
    # Issue 18 asks for at least 60 cases across the three kinds.
    assert len(LIBRARY) + len(TYPES) + len(CLI) + len(PROGRAMS) + len(FLAGGED) >= 60
