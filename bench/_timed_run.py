"""Run one program or CLI command and report where its time went.

    python bench/_timed_run.py OUT.json optimise/tune_gyro.py [ARGS...]
    python bench/_timed_run.py OUT.json -m schuler_jax modes [ARGS...]

Writes `OUT.json`: wall time [s] of the whole run, `import` (jax and
schuler_jax), and the totals of JAX's own compile events
(`jax.monitoring`): `trace` (Python tracing to a jaxpr), `lower` (jaxpr to
MLIR), `compile` (XLA, including loads from the persistent cache), the
number of compilations and of persistent-cache hits; `run` is what remains
(the computation itself, and Python). Used by `bench_startup.py`.
"""

import json
import os
import runpy
import sys
import time

T0 = time.perf_counter()
out_path, *target = sys.argv[1:]

import jax  # noqa: E402
import jax.monitoring  # noqa: E402

totals = {"trace": 0.0, "lower": 0.0, "compile": 0.0, "cache_load": 0.0}
counts = {"compilations": 0, "cache_hits": 0}
EVENTS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
    "/jax/core/compile/backend_compile_duration": "compile",
    "/jax/compilation_cache/cache_retrieval_time_sec": "cache_load",
}


def on_duration(event, duration, **kwargs):
    key = EVENTS.get(event)
    if key is not None:
        totals[key] += duration
        if key == "compile":
            counts["compilations"] += 1


def on_event(event, **kwargs):
    if event == "/jax/compilation_cache/cache_hits":
        counts["cache_hits"] += 1


jax.monitoring.register_event_duration_secs_listener(on_duration)
jax.monitoring.register_event_listener(on_event)
jax.config.update("jax_enable_x64", True)
import schuler_jax  # noqa: E402, F401

t_import = time.perf_counter() - T0
status = 0
try:
    if target[0] == "-m":
        sys.argv = [target[1], *target[2:]]
        runpy.run_module(target[1], run_name="__main__", alter_sys=True)
    else:
        sys.argv = target
        sys.path.insert(0, os.path.dirname(os.path.abspath(target[0])))
        runpy.run_path(target[0], run_name="__main__")
except SystemExit as stop:
    status = (
        stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    )
wall = time.perf_counter() - T0
accounted = t_import + totals["trace"] + totals["lower"] + totals["compile"]
report = {
    "status": status,
    "wall": wall,
    "import": t_import,
    **totals,
    **counts,
    "run": max(wall - accounted, 0.0),
}
with open(out_path, "w") as f:
    json.dump(report, f)
sys.exit(status)
