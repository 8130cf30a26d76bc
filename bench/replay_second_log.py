"""`optimise/replay.py` on a first log and a second log of another length:
in one process (the compiled programs reused: the fixes are padded to a
length bucket) and in a fresh process (JAX's persistent cache; the program's
tracing is redone).

    python bench/replay_second_log.py

Logs: tests/data/nmea/haicom-305N.log (68 fixes, a moving receiver), then
tests/data/ulog/sample_log_small.ulg with --gps-only (32 fixes), both in the
bucket of 256. The cache folder is a fresh temporary one (cold first run).
"""

import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIRST = [os.path.join(ROOT, "tests", "data", "nmea", "haicom-305N.log")]
SECOND = [
    os.path.join(ROOT, "tests", "data", "ulog", "sample_log_small.ulg"),
    "--gps-only",
]
COMMON = ["--ensemble", "8"]

DRIVER = """
import sys, time, importlib.util
spec = importlib.util.spec_from_file_location("replay", sys.argv[1])
replay = importlib.util.module_from_spec(spec)
spec.loader.exec_module(replay)
runs = [a.split("|") for a in sys.argv[2:]]
for argv in runs:
    t0 = time.perf_counter()
    rc = replay.main(argv)
    print(f"TIMING {time.perf_counter() - t0:.1f} s rc={rc} {argv[0]}", flush=True)
"""


def run(cache, out, *argvs):
    env = dict(os.environ, SCHULER_JAX_CACHE=cache)
    args = [sys.executable, "-c", DRIVER, os.path.join(ROOT, "optimise", "replay.py")]
    args += ["|".join(a + COMMON + ["--out", out]) for a in argvs]
    t0 = time.perf_counter()
    res = subprocess.run(args, env=env, capture_output=True, text=True)
    lines = [x for x in res.stdout.splitlines() if x.startswith("TIMING")]
    return time.perf_counter() - t0, lines, res


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        cache, out = os.path.join(tmp, "cache"), os.path.join(tmp, "out")
        wall, lines, res = run(cache, out, FIRST, SECOND)
        print(f"one process, cold cache ({wall:.1f} s with start-up):")
        print("\n".join("  " + x for x in lines) or res.stderr[-2000:])
        wall, lines, res = run(cache, out, SECOND)
        print(f"fresh process, warm persistent cache ({wall:.1f} s with start-up):")
        print("\n".join("  " + x for x in lines) or res.stderr[-2000:])
    return 0


if __name__ == "__main__":
    sys.exit(main())
