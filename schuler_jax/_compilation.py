r"""Compilation set-up: the persistent cache and XLA's faster CPU emitters.

Where a person waits for schuler-jax, most of the wait is XLA compiling the
traced programs on their first call (a `FastGyro` solve of a manoeuvring
carrier: 10-40 s on 2 cores; the main job: about a minute in all). Two
settings shorten it, and `configure_compilation` applies both. The programs
(`optimise/`), the command line, the notebooks and the test suite call it
before their first computation; a library import changes nothing by itself.

1. **JAX's persistent compilation cache** (`jax_compilation_cache_dir`): an
   executable compiled once is stored on disk under a key of everything JAX
   keys it by (the program's HLO, the compile options, the XLA flags, the
   jaxlib and backend versions), so a second run of the same program loads it
   instead of compiling; a changed program, flag or version is a new key,
   never a wrong result. The folder is the user's cache folder
   (`platformdirs.user_cache_dir("schuler-jax")`, e.g.
   `~/.cache/schuler-jax/jax` on Linux) unless named. Several processes may
   share the folder (the test suite's workers and notebook kernels do): JAX
   writes an entry once per key and never rewrites it, and an entry that a
   reader meets half-written (or damaged) fails its decompression check and
   is compiled afresh, with JAX's warning. It has no size cap: JAX's cap
   rescans the whole folder on every write (quadratic in the entries: 46 s
   for 1500 of them, measured), and the project's programs and test suite
   take about 30 MB; delete the folder to empty it. Programs that contain
   host callbacks (`eqx.error_if` checks, diffrax's `throw=True`, progress
   meters) are compiled as before: JAX does not store them.
2. **XLA's legacy CPU emitters** (`--xla_cpu_use_fusion_emitters=false` in
   `XLA_FLAGS`): the newer fusion emitters of XLA's CPU backend take about
   1.5x the compile time on this project's programs (measured: a `FastGyro`
   solve of a turning aircraft and its closed form, 30 against 46 CPU-s)
   for no faster runs. XLA reads its flags when JAX starts its backend, so
   this applies only if called before the first computation; afterwards it
   is skipped and `CompilationSettings.fast_compile` says so.

The environment overrides both without a code change: `SCHULER_JAX_CACHE`
(a folder, or `0`/`off` to switch the cache off) and `SCHULER_JAX_FAST_COMPILE=0`
(keep XLA's default emitters). A cache folder set by the user for JAX itself
(`JAX_COMPILATION_CACHE_DIR`) is kept, and so is a user's own
`--xla_cpu_use_fusion_emitters` flag.
"""

import dataclasses
import os

CACHE_ENV = "SCHULER_JAX_CACHE"
FAST_COMPILE_ENV = "SCHULER_JAX_FAST_COMPILE"
_OFF = ("0", "off", "false", "no", "")
_FAST_FLAG = "--xla_cpu_use_fusion_emitters=false"


@dataclasses.dataclass(frozen=True)
class CompilationSettings:
    """What `configure_compilation` applied.

    **Fields:**

    - `cache_dir`: the persistent cache's folder [path], or `None` when off.
    - `fast_compile`: whether XLA's legacy CPU emitters are in use (False
        when asked for after JAX had started its backend, or switched off).
    """

    cache_dir: str | None
    fast_compile: bool


def default_cache_dir() -> str:
    """The persistent cache's default folder: `jax` in the user's cache
    folder for schuler-jax (`platformdirs.user_cache_dir`)."""
    import platformdirs

    return os.path.join(platformdirs.user_cache_dir("schuler-jax"), "jax")


def _backend_started() -> bool:
    from jax._src import xla_bridge

    return xla_bridge.backends_are_initialized()


def configure_compilation(
    cache: str | bool | None = None,
    *,
    fast_compile: bool | None = None,
) -> CompilationSettings:
    """Switch on the persistent compilation cache and XLA's faster-compiling
    CPU emitters (module docstring), before the first computation.

    **Arguments:**

    - `cache`: a folder [path]; `True` or `None` (default): the folder named
        by `SCHULER_JAX_CACHE`, else JAX's own `JAX_COMPILATION_CACHE_DIR`,
        else `default_cache_dir()`; `False`: no cache. `SCHULER_JAX_CACHE=0`
        (or `off`) switches it off whatever `cache` says, except a folder
        named here.
    - `fast_compile`: use XLA's legacy CPU emitters (default True unless
        `SCHULER_JAX_FAST_COMPILE=0`). Applied only before JAX has started
        its backend.

    **Returns:** a `CompilationSettings` with what was applied.
    """
    import jax

    if cache is not None and not isinstance(cache, bool | str | os.PathLike):
        raise ValueError(
            f"`cache` must be a folder, True, False or None, got {cache!r}."
        )
    env = os.environ.get(CACHE_ENV)
    if isinstance(cache, str | os.PathLike):
        folder = os.fspath(cache)
    elif cache is False or (env is not None and env.strip().lower() in _OFF):
        folder = None
    elif env:
        folder = env
    else:
        folder = (
            getattr(jax.config, "jax_compilation_cache_dir", None)
            or default_cache_dir()
        )
    if folder is not None:
        folder = os.path.abspath(os.path.expanduser(folder))
        os.makedirs(folder, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", folder)
        # Every compilation is worth keeping: a program's small eager steps
        # take 20-60 ms each to compile, and there are hundreds of them.
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    else:
        jax.config.update("jax_compilation_cache_dir", None)

    if fast_compile is None:
        fast_compile = os.environ.get(FAST_COMPILE_ENV, "1").strip().lower() not in _OFF
    flags = os.environ.get("XLA_FLAGS", "")
    applied = "xla_cpu_use_fusion_emitters=false" in flags
    if fast_compile and "xla_cpu_use_fusion_emitters" not in flags:
        if not _backend_started():
            os.environ["XLA_FLAGS"] = f"{flags} {_FAST_FLAG}".strip()
            applied = True
    return CompilationSettings(folder, bool(applied))


__all__ = [
    "CACHE_ENV",
    "FAST_COMPILE_ENV",
    "CompilationSettings",
    "configure_compilation",
    "default_cache_dir",
]
