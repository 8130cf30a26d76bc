"""The `schuler-jax` command line: JSON contract, tables, errors (exit 2)."""

import json
import math
import subprocess
import sys

import pytest

import schuler_jax as sj
from schuler_jax.cli import main

GYRO = ["--m", "2", "--A", "4e-3", "--C", "3e-3", "--H0", "2.513274"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_modes_json_contract(capsys):
    code, out, _ = run(capsys, "modes", *GYRO, "--z-M", "2.5e-5", "--json")
    assert code == 0
    data = json.loads(out)
    assert set(data) == {
        "k",
        "omega_nutation",
        "omega_precession",
        "period_nutation_s",
        "period_precession_s",
        "stable",
        "decay_time_nutation_s",
        "decay_time_precession_s",
    }
    # Undamped: both decay times are null (issue 14's contract).
    assert data["decay_time_nutation_s"] is None
    assert data["decay_time_precession_s"] is None
    md = sj.modes(sj.GyroPendulum(2.0, 4e-3, 3e-3, 2.5e-5, 2.513274))
    assert data["omega_precession"] == float(md.omega_precession)
    assert data["period_nutation_s"] == float(md.period_nutation)
    assert data["stable"] is True


def test_modes_body_pendulum_plus_minus(capsys):
    _, out, _ = run(
        capsys,
        "modes",
        "--m",
        "1",
        "--A",
        "0.01",
        "--C",
        "0.005",
        "--z-M",
        "1e-3",
        "--json",
    )
    data = json.loads(out)
    assert data["omega_nutation"] == pytest.approx(-data["omega_precession"], rel=1e-15)
    assert data["omega_nutation"] == pytest.approx(
        math.sqrt(data["k"] / 0.01), rel=1e-15
    )


def test_modes_unstable_reported_not_nan(capsys):
    _, out, _ = run(
        capsys,
        "modes",
        "--m",
        "1",
        "--A",
        "0.01",
        "--C",
        "0.005",
        "--z-M=-1e-3",
        "--json",
    )
    data = json.loads(out)
    assert data["stable"] is False
    assert data["period_nutation_s"] is None  # JSON null, not NaN
    assert "NaN" not in out


def test_modes_damped_decay_times_and_growth(capsys):
    code, out, _ = run(
        capsys, "modes", *GYRO, "--z-M", "2.5e-5", "--damping", "2e-3",
        "--erection", "1e-2", "--json",
    )  # fmt: skip
    assert code == 0
    data = json.loads(out)
    d = sj.GyroPendulum(2.0, 4e-3, 3e-3, 2.5e-5, 2.513274, damping=2e-3, erection=1e-2)
    md = sj.modes(d)
    assert data["decay_time_nutation_s"] == 1 / float(md.root_nutation.imag)
    assert data["decay_time_precession_s"] == 1 / float(md.root_precession.imag)
    assert data["decay_time_nutation_s"] > 0 and data["stable"] is True
    # Erection alone: the nutation grows (negative decay time), `stable`
    # false, and the verdict on stderr names the mode.
    code, out, err = run(
        capsys, "modes", *GYRO, "--z-M", "2.5e-5", "--erection", "1e-2", "--json"
    )
    data = json.loads(out)
    assert code == 0 and data["stable"] is False
    assert data["decay_time_nutation_s"] < 0 < data["decay_time_precession_s"]
    assert "nutation GROWS" in err
    # R and g are honoured.
    _, out, _ = run(
        capsys, "modes", *GYRO, "--z-M", "2.5e-5", "--damping", "2e-3",
        "--R", "6.4e6", "--g", "9.8", "--json",
    )  # fmt: skip
    md = sj.modes(
        sj.GyroPendulum(2.0, 4e-3, 3e-3, 2.5e-5, 2.513274, damping=2e-3),
        sj.Earth(R=6.4e6, g=9.8),
    )
    assert json.loads(out)["k"] == float(md.k)


def test_response_json_contract(capsys):
    argv = [*GYRO, "--z-M", "2.5e-5", "--period", "10"]
    torques = [
        "--damping",
        "1e-3",
        "--erection",
        "2e-3",
        "--velocity-correction",
        "0.5",
    ]
    code, out, _ = run(capsys, "response", *argv, *torques, "--json")
    assert code == 0
    data = json.loads(out)
    assert set(data) == {"G_plus", "G_minus", "phase_plus_deg", "phase_minus_deg"}
    d = sj.GyroPendulum(
        2.0, 4e-3, 3e-3, 2.5e-5, 2.513274,
        damping=1e-3, erection=2e-3, velocity_correction=0.5,
    )  # fmt: skip
    W = 2 * math.pi / 10
    for key, w in (("plus", W), ("minus", -W)):
        G = complex(sj.transfer_function(d, w).total)
        assert data[f"G_{key}"] == abs(G)
        assert data[f"phase_{key}_deg"] == pytest.approx(
            math.degrees(math.atan2(G.imag, G.real)), abs=1e-12
        )
    # Undamped, uncorrected, 84.4 min: Magnus's G(W) for both senses.
    code, out, _ = run(
        capsys, "response", *GYRO, "--z-M", "2.5e-5", "--period", "5063.48", "--json"
    )
    data = json.loads(out)
    und = sj.GyroPendulum(2.0, 4e-3, 3e-3, 2.5e-5, 2.513274)
    W = 2 * math.pi / 5063.48
    assert data["G_plus"] == abs(complex(sj.transfer_function(und, W).total))
    assert data["G_minus"] == abs(complex(sj.transfer_function(und, -W).total))
    # A perfect corrector at the body tuning: insensitive at any period.
    z = 4e-3 / (2 * 6.371e6)
    for period in ("0.02", "10", "5063.48"):
        _, out, _ = run(
            capsys, "response", *GYRO, f"--z-M={z!r}", "--period", period,
            "--velocity-correction", "1", "--json",
        )  # fmt: skip
        data = json.loads(out)
        assert data["G_plus"] < 1e-18 and data["G_minus"] < 1e-18


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--damping=-1e-3"], "`damping` must be finite and >= 0 N m s"),
        (["--erection=-1"], "`erection` must be finite and >= 0 N m/rad"),
        (["--erection", "nan"], "`erection` must be finite and >= 0 N m/rad"),
        (["--velocity-correction", "2.5"], "`velocity_correction` must be finite and in [0, 2]"),
        (["--velocity-correction=-0.1"], "`velocity_correction` must be finite and in [0, 2]"),
    ],
)  # fmt: skip
@pytest.mark.parametrize("command", ["modes", "response"])
def test_bad_torques_exit_2_with_message(capsys, command, extra, words):
    if command == "modes" and extra[0].startswith("--velocity"):
        pytest.skip("`modes` has no corrector (the modes do not depend on it)")
    argv = [command, *GYRO, "--z-M", "2.5e-5", *extra]
    if command == "response":
        argv += ["--period", "10"]
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert words in err
    assert "Traceback" not in err and out == ""


@pytest.mark.parametrize("period", ["0", "-10", "nan"])
def test_bad_period_exits_2_with_message(capsys, period):
    code, out, err = run(
        capsys, "response", *GYRO, "--z-M", "2.5e-5", f"--period={period}"
    )
    assert code == 2
    assert "`period` must be finite and > 0 s" in err
    assert "Traceback" not in err and out == ""


def test_response_subprocess_help_and_bad_input():
    r = subprocess.run(
        [sys.executable, "-m", "schuler_jax", "response", "--help"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "--velocity-correction" in r.stdout
    r = subprocess.run(
        [sys.executable, "-m", "schuler_jax", "response", *GYRO, "--z-M", "1e-5",
         "--period", "10", "--damping=-1"],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert r.returncode == 2
    assert "`damping` must be finite and >= 0" in r.stderr
    assert "Traceback" not in r.stderr


def test_tune_json_contract(capsys):
    code, out, _ = run(capsys, "tune", *GYRO, "--json")
    assert code == 0
    data = json.loads(out)
    assert set(data) == {
        "z_M_body",
        "z_M_nu1",
        "z_M_nu2",
        "z_M_quadratic",
        "z_M_fast_gyro",
        "period_precession_s",
        "feasible",
        "stable",
        "body_pendulum_stable",
    }
    assert data["feasible"] is data["stable"] is data["body_pendulum_stable"] is True
    tn = sj.tuning(sj.GyroPendulum(2.0, 4e-3, 3e-3, 0.0, 2.513274))
    assert data["z_M_nu2"] == float(tn.z_M_nu2) and data["z_M_nu2"] > 0
    assert data["period_precession_s"] / 60 == pytest.approx(84.39, abs=0.01)


def test_tune_earth_options(capsys):
    _, out, _ = run(capsys, "tune", *GYRO, "--R", "6.4e6", "--g", "9.8", "--json")
    z = json.loads(out)["z_M_body"]
    assert z == pytest.approx(4e-3 / (2 * 6.4e6), rel=1e-15)


def test_table_has_units(capsys):
    code, out, _ = run(capsys, "tune", *GYRO)
    assert code == 0
    assert "eq. (26)" in out and " m" in out and "min" in out


@pytest.mark.parametrize(
    "argv, words",
    [
        (
            ["modes", "--m", "-1", "--A", "1", "--C", "1", "--z-M", "0"],
            "`m` must be finite and > 0 kg",
        ),
        (
            ["tune", "--m", "1", "--A", "1", "--C", "5"],
            "`C` must be finite and in [0, 2 A - 2 m z_M^2]",
        ),
        (
            ["tune", "--m", "1", "--A", "1", "--C", "1", "--R", "0"],
            "`R` must be finite",
        ),
    ],
)
def test_bad_input_exits_2_with_message(capsys, argv, words):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert words in err
    assert "Traceback" not in err and out == ""


def test_console_entry_point_subprocess():
    """`python -m schuler_jax`: --help on every subcommand, exit 2 without traceback."""
    for sub in ("modes", "tune", "freefall"):
        r = subprocess.run(
            [sys.executable, "-m", "schuler_jax", sub, "--help"],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0 and "--json" in r.stdout
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "schuler_jax",
            "tune",
            "--m",
            "0",
            "--A",
            "1",
            "--C",
            "1",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "`m` must be finite and > 0 kg" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("z", ["-1e-3", "-1E-3", "-.001", "-0.001"])
def test_negative_numbers_in_any_notation_are_values(capsys, z):
    # argparse alone takes '-1e-3' for an option ("expected one argument").
    code, out, err = run(capsys, "modes", *GYRO, "--z-M", z, "--json")
    assert code == 0, err
    md = sj.modes(sj.GyroPendulum(2.0, 4e-3, 3e-3, -1e-3, 2.513274))
    assert json.loads(out)["k"] == float(md.k) < 0  # M above A: k < 0
    assert json.loads(out)["stable"] is True  # ... gyroscopically stable


def test_options_and_their_values_are_not_confused():
    from schuler_jax.cli import join_negative_values as join

    assert join(["--z-M", "-1e-3", "--json"]) == ["--z-M=-1e-3", "--json"]
    assert join(["--z-M=-1e-3"]) == ["--z-M=-1e-3"]
    assert join(["--m", "-inf", "--A", "4e-3"]) == ["--m=-inf", "--A", "4e-3"]
    # Not a number, or not after an option: left to argparse.
    assert join(["--z-M", "--json"]) == ["--z-M", "--json"]
    assert join(["-1e-3"]) == ["-1e-3"]
    assert join(["--z-M", "-x"]) == ["--z-M", "-x"]


def test_help_and_errors_read_the_design_constraints(capsys):
    # The ranges are stated once, in GyroPendulum.__constraints__.
    cs = sj.constraints_of(sj.GyroPendulum)
    with pytest.raises(SystemExit):
        main(["modes", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for field in ("m", "A", "C", "damping", "erection"):
        assert f"{cs[field].description}: {cs[field].words}" in out, field
    code, _, err = run(capsys, "modes", *GYRO, "--z-M", "1e-4", "--damping=-1")
    assert code == 2 and f"`damping` must be finite and {cs['damping'].words}" in err


def test_tune_table_flags_an_infeasible_tuning(capsys):
    code, out, err = run(capsys, "tune", *GYRO[:6], "--H0", "1e6")
    assert code == 0
    row = next(r for r in out.splitlines() if "feasible: C <= 2 (A - m z_M^2)" in r)
    assert row.split()[-1] == "no"
    assert err.startswith("schuler-jax tune: infeasible: no rigid body")
    assert len(err.strip().splitlines()) == 1
