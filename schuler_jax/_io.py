"""Atomic writes of results: checkpoints, JSON, netCDF studies and replays,
figures; shared by design (checkpoints), plot (figures) and the programs.

One writer for all of them: the bytes go to a fresh temporary file in the
target's folder, are flushed to disk, and `os.replace` puts the file in place,
so an interrupted write leaves the old file or none, never a half-written one,
and no temporary behind.
"""

import contextlib
import json
import os
import re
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


_TEMPORARY = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp$")


def remove_stale_temporaries(folder: str | os.PathLike) -> list[str]:
    """Remove the temporaries that `atomic_write` leaves in `folder` only when
    the process is killed outright (SIGKILL, power loss: nothing can clean up
    then); every other exit removes its own. Call it before writing into a
    folder again.

    **Returns:** the paths removed.
    """
    folder = os.fspath(folder)
    removed = []
    with contextlib.suppress(FileNotFoundError):
        for name in os.listdir(folder):
            if _TEMPORARY.match(name):
                path = os.path.join(folder, name)
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(path)
                    removed.append(path)
    return removed


def check_writable(folder: str | os.PathLike, what: str = "--out") -> str:
    """Make sure results can be written into `folder` before any work starts:
    create it if needed and write and remove a probe file.

    **Raises:** `ValueError` naming `what`, the folder and the reason (a file
    where the folder should be, no permission, a read-only file system).

    **Returns:** the folder (`str`).
    """
    folder = os.fspath(folder)
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = _create_temporary(folder, "write-check")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise ValueError(
            f"`{what}`: cannot write into the output folder {folder!r} ({reason}); "
            "choose a writable folder."
        ) from None
    return folder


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


__all__ = [
    "atomic_write",
    "atomic_write_json",
    "check_writable",
    "remove_stale_temporaries",
    "write_netcdf",
]
