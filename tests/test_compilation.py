"""`configure_compilation`: the persistent compilation cache (shared by
processes, never a different result) and XLA's CPU emitters flag."""

import json
import os
import subprocess
import sys
import textwrap

import jax
import pytest

import schuler_jax as sj

# One program, run in fresh processes: the main job's objective and its
# gradient at the built-in design (a few seconds to compile), its bits, and
# how many of its compilations came from the cache.
_PROGRAM = textwrap.dedent(
    """
    import json, sys
    import jax
    import jax.monitoring
    jax.config.update("jax_enable_x64", True)
    import schuler_jax as sj

    hits = []
    jax.monitoring.register_event_listener(
        lambda event, **kw: hits.append(1)
        if event == "/jax/compilation_cache/cache_hits" else None
    )
    settings = sj.configure_compilation()
    objective = sj.FrequencyObjective(sj.default_ship_spectrum())
    d = sj.GyroPendulum.floated_gyro_vertical()
    J, g = jax.jit(jax.value_and_grad(objective))(d)
    print(json.dumps({
        "cache_dir": settings.cache_dir,
        "fast_compile": settings.fast_compile,
        "bits": [float(J).hex(), float(g.z_M).hex(), float(g.H0).hex()],
        "hits": len(hits),
    }))
    """
)


def _start(cache):
    env = {**os.environ, "SCHULER_JAX_CACHE": cache}
    return subprocess.Popen(
        [sys.executable, "-c", _PROGRAM],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _result(proc):
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-2000:]
    return json.loads(out.strip().splitlines()[-1])


def test_two_processes_share_a_cache_and_get_the_same_bits(tmp_path):
    # Without a cache: the reference bits.
    reference = _result(_start("0"))
    assert reference["cache_dir"] is None and reference["hits"] == 0
    # Two processes filling one new folder at the same time, then a third that
    # finds everything there: all three give the reference's bits.
    folder = str(tmp_path / "cache")
    first = [_result(p) for p in [_start(folder), _start(folder)]]
    warm = _result(_start(folder))
    for r in (*first, warm):
        assert r["bits"] == reference["bits"]
        assert r["cache_dir"] == folder and r["fast_compile"]
    assert warm["hits"] > 0
    assert len(os.listdir(folder)) > 0


def test_settings_follow_the_arguments_and_the_environment(tmp_path, monkeypatch):
    before = jax.config.jax_compilation_cache_dir  # type: ignore[attr-defined]
    try:
        folder = tmp_path / "named"
        s = sj.configure_compilation(str(folder))
        assert s.cache_dir == str(folder) and folder.is_dir()
        assert sj.configure_compilation(False).cache_dir is None
        monkeypatch.setenv("SCHULER_JAX_CACHE", "off")
        assert sj.configure_compilation().cache_dir is None
        # A folder named in the call wins over the environment's "off".
        assert sj.configure_compilation(str(folder)).cache_dir == str(folder)
        monkeypatch.setenv("SCHULER_JAX_CACHE", str(tmp_path / "env"))
        assert sj.configure_compilation().cache_dir == str(tmp_path / "env")
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


def test_emitters_flag_only_before_the_backend_starts(monkeypatch):
    # This process has computed already: the flag cannot apply any more, and
    # XLA_FLAGS is left as it is.
    jax.numpy.zeros(()).block_until_ready()
    monkeypatch.setenv("XLA_FLAGS", "")
    s = sj.configure_compilation(False)
    assert not s.fast_compile and os.environ["XLA_FLAGS"] == ""
    # A user's own choice of emitters is kept.
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=true")
    assert not sj.configure_compilation(False).fast_compile
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_use_fusion_emitters=true"


@pytest.mark.parametrize("bad", [1, 2.5, ["dir"]])
def test_bad_cache_argument_is_refused(bad):
    with pytest.raises(ValueError, match="`cache`"):
        sj.configure_compilation(bad)
