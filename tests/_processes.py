"""One process of the several-process check (`test_processes.py`): a small
study and a robust objective, computed over every device of every process,
written to a `.npz` file by process 0.

    python tests/_processes.py OUT.npz [COORDINATOR PROCESSES PROCESS_ID]

With the last three arguments the process joins a `jax.distributed` job of
PROCESSES processes first (the README's multi-host recipe, as a user's script
would start it); without them it computes alone on its own devices.
"""

import sys

import jax

import schuler_jax as sj

# The test session's compilation cache (inherited `SCHULER_JAX_CACHE`): the
# processes of one job compile the same programs.
sj.configure_compilation()
if len(sys.argv) > 2:
    coordinator, n_proc, pid = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    # Cross-process collectives on CPU: gloo (the default of recent JAX;
    # older versions have none unless asked), set before the backend starts.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator, n_proc, pid, initialization_timeout=60)
jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

design = sj.GyroPendulum.floated_gyro_vertical(1.2e-4)
spectrum = sj.default_ship_spectrum()
# 6 points, 2 per device and chunk: 3 chunks on one device, 2 (the last
# padded) on two, so every device runs the same program on 2 points.
study = sj.run_study(
    sj.frequency_domain(),
    {"design": design, "spectrum": spectrum},
    {"design.z_M": np.geomspace(5e-5, 5e-4, 3), "design.H0": np.array([1.0, 6.0])},
    chunk_size=2,
    progress=False,
)
robust = sj.RobustObjective(
    sj.FrequencyObjective(spectrum),
    sj.Uncertainty(
        {"z_M": sj.UniformTolerance(1e-6)},
        {"spectrum.bands.roll.rms": sj.OperatingRange(0.1, 0.6)},
    ),
    "mean",
    order=2,
    chunk=1,
)
mean, terms = robust.evaluate(design)  # eagerly, as a user's script would
out = {f"study.{k}": study[k].values for k in study.data_vars}
out |= {"robust.values": np.asarray(robust.values(design)), "robust.mean": mean}
if jax.process_index() == 0:
    np.savez(sys.argv[1], n_devices=len(jax.devices()), **out)
