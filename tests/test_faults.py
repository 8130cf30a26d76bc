"""Fault injection on the main job (issue 18): kills at random moments, Ctrl-C,
corrupt and altered checkpoints, unwritable output folders.

Every case runs `optimise/tune_gyro.py` in a subprocess on short settings. A run
killed with SIGKILL at a seeded random moment and then rerun must end with the
same results, to the last bit, as an uninterrupted run; a bad checkpoint is
refused (exit 2, a message naming the file and `--fresh`, no traceback), never
resumed.
"""

import json
import os
import pathlib
import random
import shutil
import signal
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PROGRAM = [sys.executable, str(ROOT / "optimise" / "tune_gyro.py")]
# The classical problem (z_M, H0): the fault handling is the same for the
# robust one, which `test_objectives` runs.
SHORT = ["--classical", "--steps", "4", "--no-figures"]
# results.json entries that describe the run, not the result.
RUN_ONLY = ("resumed_from_step",)


def run(out, *extra, timeout=600):
    return subprocess.run(
        [*PROGRAM, *SHORT, "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def results(out):
    with open(pathlib.Path(out) / "results.json") as f:
        data = json.load(f)
    return {k: v for k, v in data.items() if k not in RUN_ONLY}


def assert_one_line_error(proc, *needles, code=2):
    assert proc.returncode == code, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    last = proc.stderr.strip().splitlines()[-1]
    for needle in needles:
        assert needle in last, last


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run: its folder (results and final checkpoint)."""
    out = tmp_path_factory.mktemp("reference")
    proc = run(out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


def test_sigkill_at_random_moments_then_resume_is_bit_identical(reference, tmp_path):
    rng = random.Random(18)
    want = results(reference)
    for trial in range(3):
        out = tmp_path / f"trial{trial}"
        proc = subprocess.Popen(
            [*PROGRAM, *SHORT, "--out", str(out)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            cwd=ROOT,
        )
        # Anywhere from the imports to the last steps (a run takes ~10-30 s).
        time.sleep(rng.uniform(2.0, 16.0))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
        done = run(out)
        assert done.returncode == 0, done.stderr[-2000:]
        assert results(out) == want, f"trial {trial}"
        # A kill can leave a temporary only; the rerun cleaned it up.
        assert not [p for p in os.listdir(out) if p.endswith(".tmp")]


def test_ctrl_c_says_where_to_resume_and_resumes(reference, tmp_path):
    proc = subprocess.Popen(
        [*PROGRAM, *SHORT, "--out", str(tmp_path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    # Interrupt once the optimiser runs (its progress bar is on stderr).
    seen = ""
    while "optax" not in seen:
        line = proc.stderr.readline()
        assert line, "the program ended before its optimiser started"
        seen += line
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    proc.wait(timeout=60)
    last = (seen + rest).strip().splitlines()[-1]
    assert proc.returncode == 130, (proc.returncode, rest[-2000:])
    assert "Traceback" not in rest
    assert "interrupted" in last and "resume from step" in last, last
    done = run(tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "resuming from step" in done.stderr
    assert results(tmp_path) == results(reference)


def _copy(reference, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    return out, out / "checkpoint.eqx"


def test_garbage_checkpoint_is_refused(reference, tmp_path):
    out, ckpt = _copy(reference, tmp_path)
    ckpt.write_bytes(b"\x00garbage\xff" * 50)
    assert_one_line_error(run(out), "checkpoint.eqx", "--fresh")


def test_truncated_checkpoint_is_refused_and_fresh_starts_over(reference, tmp_path):
    out, ckpt = _copy(reference, tmp_path)
    blob = ckpt.read_bytes()
    ckpt.write_bytes(blob[: len(blob) // 2])
    assert_one_line_error(run(out), "checkpoint.eqx", "--fresh")
    fresh = run(out, "--fresh")
    assert fresh.returncode == 0, fresh.stderr[-2000:]
    assert results(out) == results(reference)


def test_altered_checkpoint_is_refused(reference, tmp_path):
    # A structurally valid file with one saved number changed (issue 18: 0.3
    # added to a parameter was resumed silently): the checksum refuses it.
    out, ckpt = _copy(reference, tmp_path)
    blob = bytearray(ckpt.read_bytes())
    blob[-20] ^= 0x40
    ckpt.write_bytes(bytes(blob))
    assert_one_line_error(run(out), "altered", "--fresh")


def test_checkpoint_of_another_problem_is_refused(reference, tmp_path):
    out, _ = _copy(reference, tmp_path)
    assert_one_line_error(run(out, "--z0", "2e-4"), "different problem", "--fresh")


@pytest.mark.parametrize("where", ["file", "proc"])
def test_unwritable_output_folder_is_refused_before_any_work(tmp_path, where):
    if where == "file":
        blocker = tmp_path / "a-file"
        blocker.write_text("not a folder")
        out = blocker / "results"
    else:
        out = pathlib.Path("/proc/schuler-jax-results")
    t = time.time()
    proc = run(out)
    assert_one_line_error(proc, "--out", str(out))
    assert time.time() - t < 60  # refused up front, not after the optimisation
