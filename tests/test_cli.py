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
    }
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
    }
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
            "`C` must be finite and in [0, 2 A]",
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
