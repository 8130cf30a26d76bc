"""Several processes for real: the README's multi-host recipe run as two
local CPU processes under `jax.distributed`, against one process alone."""

import os
import pathlib
import socket
import subprocess
import sys

import numpy as np
import pytest

WORKER = pathlib.Path(__file__).with_name("_processes.py")


def _has_gloo() -> bool:
    try:
        from jax._src.lib import _jax as xe
    except ImportError:  # older jaxlib
        from jax._src.lib import xla_extension as xe  # pyright: ignore
    return hasattr(xe, "make_gloo_tcp_collectives")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(
    not _has_gloo(),
    reason="the installed jaxlib has no gloo collectives: no cross-process CPU runs",
)
def test_two_processes_match_one_bit_for_bit(tmp_path):
    # One device per process (JAX_PLATFORMS=cpu, no forced device count):
    # the two processes together have a 2-device mesh, the lone one a
    # 1-device mesh. All three start at once (2 cores: about 30 s).
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JAX_ENABLE_X64": "1"}
    env.pop("XLA_FLAGS", None)
    coordinator = f"localhost:{_free_port()}"
    two, one = tmp_path / "two.npz", tmp_path / "one.npz"
    cmds = [
        [sys.executable, str(WORKER), str(two), coordinator, "2", str(pid)]
        for pid in (0, 1)
    ] + [[sys.executable, str(WORKER), str(one)]]
    procs = [
        subprocess.Popen(c, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        for c in cmds
    ]
    try:
        outs = [p.communicate(timeout=300)[0].decode() for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for p, out in zip(procs, outs, strict=True):
        assert p.returncode == 0, out[-3000:]

    a, b = np.load(two), np.load(one)
    assert int(a["n_devices"]) == 2 and int(b["n_devices"]) == 1
    keys = [k for k in a.files if k != "n_devices"]
    assert sorted(keys) == sorted(k for k in b.files if k != "n_devices")
    assert any(k.startswith("study.") for k in keys) and "robust.mean" in keys
    assert not a["study.failed"].any()
    for k in keys:
        # Every device runs the same program on the same number of points
        # (2 per chunk, 1 per robust point): the same numbers, bit for bit.
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # The robust mean is the weighted sum of the values, gathered to every
    # process (4 Gauss-Legendre points, weights 1/4).
    np.testing.assert_allclose(a["robust.mean"], a["robust.values"].mean(), rtol=1e-14)


def test_several_cpu_processes_without_collectives_are_refused(monkeypatch):
    # Older JAX starts CPU processes without cross-process collectives unless
    # asked; the mesh refuses them with the fix, before any computation.
    import jax

    from schuler_jax._sharding import points_mesh

    monkeypatch.setattr(jax, "process_count", lambda: 2)
    before = jax.config.jax_cpu_collectives_implementation
    jax.config.update("jax_cpu_collectives_implementation", None)
    try:
        with pytest.raises(ValueError, match='"gloo"\\)` in every process before'):
            points_mesh()
    finally:
        jax.config.update("jax_cpu_collectives_implementation", before)
    assert points_mesh(1).devices.size == 1
