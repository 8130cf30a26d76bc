"""Atomic writes of results: checkpoints, JSON, netCDF studies, figures.

One writer for all of them: the bytes go to a fresh temporary file in the
target's folder, are flushed to disk, and `os.replace` puts the file in place,
so an interrupted write leaves the old file or none, never a half-written one,
and no temporary behind.
"""

import contextlib
import json
import os
import secrets
from collections.abc import Callable
from typing import IO

_Data = bytes | str | Callable[[IO[bytes]], object]


def _create_temporary(folder: str, name: str) -> tuple[int, str]:
    """A new file in `folder`, opened for writing, and its path. Mode 0o666 as
    `open` gives it, so the umask decides the final permissions (mkstemp's
    0o600 would make results private while figures are not)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = os.path.join(folder, f".{name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name for `{name}` in {folder}.")


def atomic_write(path: str | os.PathLike, data: _Data) -> str:
    """Write a file atomically: into a temporary file in the same folder, then
    `os.replace`. An exception (or Ctrl-C) at any point leaves the old file, or
    none, and removes the temporary. The file's mode follows the umask, as for
    `open`.

    **Arguments:**

    - `path`: the target file (its folder is created).
    - `data`: the content: `bytes`, a `str` (written as UTF-8), or a callable
        that writes to the open binary file it is given (e.g.
        `lambda f: fig.savefig(f, format="png")`).

    **Returns:** the path written (`str`).
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = _create_temporary(folder, os.path.basename(path))
    try:
        with os.fdopen(fd, "wb") as f:
            if callable(data):
                data(f)
            else:
                f.write(data.encode() if isinstance(data, str) else bytes(data))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def atomic_write_json(path: str | os.PathLike, obj) -> str:
    """Write `obj` as indented JSON to `path` atomically (`atomic_write`). An
    object that JSON cannot encode raises before anything is written.

    **Returns:** the path written.
    """
    return atomic_write(path, json.dumps(obj, indent=2) + "\n")


def write_netcdf(ds, path: str | os.PathLike) -> str:
    """Write a study's dataset to netCDF (netCDF3 via scipy) atomically
    (`atomic_write`), so an interrupted write leaves no partial file at `path`.

    **Arguments:**

    - `ds`: an `xarray.Dataset` (e.g. from `run_study`).
    - `path`: the target file (its folder is created).

    **Returns:** the path written.
    """
    # netCDF3 bytes from scipy's writer (no netCDF-C library needed).
    return atomic_write(path, lambda f: f.write(bytes(ds.to_netcdf(engine="scipy"))))


__all__ = ["atomic_write", "atomic_write_json", "write_netcdf"]
