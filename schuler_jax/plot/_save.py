"""Saving figures atomically, like every other result of the library."""

import os

from .._io import atomic_write


def save_figure(
    fig, path: str | os.PathLike, *, dpi: int = 130, close: bool = False
) -> str:
    """Write a matplotlib figure to `path` atomically (`atomic_write`: an
    interrupted write leaves the old file or none), its format from the
    file's extension, cropped to its content.

    **Arguments:**

    - `fig`: a matplotlib `Figure`.
    - `path`: the target file, e.g. `results/landscape.png`.
    - `dpi`: resolution [dots per inch].
    - `close`: close the figure afterwards (`matplotlib.pyplot.close`).

    **Returns:** the path written.
    """
    fmt = os.path.splitext(os.fspath(path))[1].lstrip(".").lower() or "png"
    out = atomic_write(
        path, lambda f: fig.savefig(f, format=fmt, dpi=dpi, bbox_inches="tight")
    )
    if close:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return out


__all__ = ["save_figure"]
