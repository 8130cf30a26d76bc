"""The figure of a replay along a recorded voyage (matplotlib, Agg-safe)."""

import math

_ARCSEC = math.pi / (180 * 3600)  # rad
_AXES = (("east", "C0"), ("north", "C3"))


def plot_replay(ds, axes=None, title: str | None = None):
    """Four panels of a `replay` dataset against time [min]: the deviation
    $d_E$ and $d_N$ of each model [mrad]; nonlinear minus linear [arcsec] with
    the reported $\\pm 1\\sigma$ of the deviation (where the dataset has both)
    and, with a reference named `truth`, the linear model's error against it;
    the Earth-relative acceleration [m/s^2] with its $\\pm 2\\sigma$ band (where
    it has one).

    **Arguments:**

    - `ds`: an `xarray.Dataset` from `replay`.
    - `axes`: four matplotlib Axes (default: a new figure).
    - `title`: the figure's title (default: from the dataset).

    **Returns:** the four Axes.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(4, 1, figsize=(8, 11), sharex=True)
    else:
        fig = axes[0].figure
    minutes = ds["time"].values / 60.0
    models = [m for m in ("linear", "nonlinear") if f"deviation_{m}_east" in ds]
    # One panel per axis: d_N carries the Earth-rate offset (tens of mrad),
    # which would flatten d_E on a shared scale.
    for ax, (axis, colour) in zip(axes[:2], _AXES, strict=True):
        for model, style in zip(models, ("-", "--"), strict=False):
            d = ds[f"deviation_{model}_{axis}"].values
            ax.plot(minutes, d * 1e3, style, color=colour, label=f"{model} model")
        ax.set_ylabel(f"d_{axis[0].upper()} [mrad]")
        ax.set_title(f"Deviation of the indicated vertical, {axis} component")
        ax.legend(fontsize=8)
    ax = axes[2]
    for axis, colour in _AXES:
        if len(models) == 2:
            diff = ds[f"deviation_nonlinear_{axis}"] - ds[f"deviation_linear_{axis}"]
            ax.plot(
                minutes,
                diff.values / _ARCSEC,
                color=colour,
                label=f"nonlinear - linear, {axis}",
            )
        if f"deviation_truth_{axis}" in ds:
            err = ds[f"deviation_linear_{axis}"] - ds[f"deviation_truth_{axis}"]
            ax.plot(
                minutes,
                err.values / _ARCSEC,
                ":",
                color=colour,
                label=f"linear: track - truth, {axis}",
            )
        if f"deviation_sigma_{axis}" in ds:
            s = ds[f"deviation_sigma_{axis}"].values / _ARCSEC
            ax.fill_between(
                minutes,
                -s,
                s,
                color=colour,
                alpha=0.2,
                lw=0,
                label=f"reconstruction +-1 sigma, {axis}",
            )
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_ylabel("deviation [arcsec]")
    ax.set_title("Model difference and error against the track's uncertainty")
    if ax.has_data():
        ax.legend(fontsize=8, ncol=2)
    ax = axes[3]
    for axis, colour in _AXES:
        a = ds[f"acceleration_{axis}"].values
        ax.plot(minutes, a, color=colour, label=f"{axis}")
        if f"acceleration_sigma_{axis}" in ds:
            s = 2 * ds[f"acceleration_sigma_{axis}"].values
            ax.fill_between(
                minutes,
                a - s,
                a + s,
                color=colour,
                alpha=0.25,
                lw=0,
                label=f"+-2 sigma, {axis}",
            )
    ax.set_ylabel("acceleration [m/s^2]")
    ax.set_xlabel("time [min]")
    ax.set_title(f"Earth-relative acceleration ({ds.attrs.get('motion', 'track')})")
    ax.legend(fontsize=8, ncol=2)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    design = (
        f"z_M = {ds.attrs['design_z_M_m'] * 1e6:.3f} um, H0 = {ds.attrs['design_H0_kgm2_s']:.4g} kg m^2/s"
        if "design_z_M_m" in ds.attrs
        else ""
    )
    fig.suptitle(title or f"Gyro vertical replayed along a recorded voyage ({design})")
    fig.tight_layout()
    return axes


__all__ = ["plot_replay"]
