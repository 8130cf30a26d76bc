"""Where a user waits: import, trace, compile and run time of every program
and command-line command, on a cold and on a warm persistent cache.

    python bench/bench_startup.py [--only NAME[,NAME...]] [--repeat N]

Each command runs in a fresh process (`bench/_timed_run.py`, which sums
JAX's own compile events) twice against a new, empty cache folder: "cold"
(the first run after an install) and "warm" (the second). The table gives
wall time [s] and its parts: `import` (jax and schuler_jax), `trace` (Python
to jaxpr), `lower` (jaxpr to MLIR), `compile` (XLA, including loads from the
cache), `run` (the rest: the computation and Python), the number of
compilations and of cache hits. `--repeat` > 1 reports the median of the
wall times. Programs write into a temporary folder. Run from the repository
root.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNNER = os.path.join(ROOT, "bench", "_timed_run.py")
GYRO = ["--m", "2", "--A", "4e-3", "--C", "3e-3", "--H0", "2.513"]


def commands(out):
    return {
        "tune_gyro": ["optimise/tune_gyro.py", "--out", f"{out}/tune"],
        "tune_gyro --classical": [
            "optimise/tune_gyro.py",
            "--classical",
            "--out",
            f"{out}/classical",
        ],
        "sweep": ["optimise/sweep.py", "--out", f"{out}/sweep"],
        "replay": ["optimise/replay.py", "--out", f"{out}/replay"],
        "cli modes": ["-m", "schuler_jax", "modes", *GYRO, "--z-M", "2.5e-5"],
        "cli tune": ["-m", "schuler_jax", "tune", *GYRO],
        "cli response": [
            "-m",
            "schuler_jax",
            "response",
            *GYRO,
            "--z-M",
            "1.59e-4",
            "--period",
            "600",
        ],
        "cli freefall": ["-m", "schuler_jax", "freefall", "--height", "100"],
    }


def run_once(argv, cache):
    env = {**os.environ, "SCHULER_JAX_CACHE": cache}
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        report = f.name
    r = subprocess.run(
        [sys.executable, RUNNER, report, *argv],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed:\n{r.stderr[-2000:]}")
    with open(report) as f:
        out = json.load(f)
    os.unlink(report)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", default="", help="comma-separated command names")
    p.add_argument("--repeat", type=int, default=1, help="runs per cache state")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as out:
        cmds = commands(out)
        names = [n.strip() for n in args.only.split(",") if n.strip()] or list(cmds)
        unknown = [n for n in names if n not in cmds]
        if unknown:
            raise SystemExit(f"unknown commands {unknown}; choose from {list(cmds)}")
        cols = ("wall", "import", "trace", "lower", "compile", "run")
        head = f"{'command':24s} {'cache':5s} " + " ".join(f"{c:>8s}" for c in cols)
        print(head + f" {'compiles':>8s} {'hits':>6s}")
        print("-" * (len(head) + 16))
        for name in names:
            walls = {"cold": [], "warm": []}
            last = {}
            for _ in range(args.repeat):
                with tempfile.TemporaryDirectory() as cache:
                    for state in ("cold", "warm"):
                        r = run_once(cmds[name], cache)
                        walls[state].append(r["wall"])
                        last[state] = r
            for state in ("cold", "warm"):
                r = {**last[state], "wall": statistics.median(walls[state])}
                print(
                    f"{name:24s} {state:5s} "
                    + " ".join(f"{r[c]:8.2f}" for c in cols)
                    + f" {r['compilations']:8d} {r['cache_hits']:6d}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
