"""An objective's landscape over $(z_M, H_0)$ around the Schuler tunings: the
map behind the main job's landscape and tuning-curve figures."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..carrier import Earth, default_earth
from ..gyro import GyroPendulum, body_pendulum_tuning, tuning
from ._base import AbstractObjective
from ._metrics import objective_metric
from ._study import run_study


@eqx.filter_jit
def _tunings(base, H0, earth):
    # All tuning curves at once, vmapped over H0.
    return jax.vmap(lambda h: tuning(eqx.tree_at(lambda d: d.H0, base, h), earth))(H0)


def objective_landscape(
    objective: AbstractObjective,
    base: GyroPendulum,
    H0_range: tuple[float, float],
    n: int = 31,
    *,
    earth: Earth | None = None,
    name: str = "objective",
    progress: bool = False,
):
    """The root of an objective over a log-spaced grid of $(z_M, H_0)$ that
    spans the Schuler valley, with the tuning curves through it.

    $H_0$ runs over `H0_range`, and $z_M$ from a third of the smallest to three
    times the largest exact $\\nu = 2$ tuning (25) over that range; the other
    fields stay those of `base`. Evaluated with `run_study` and
    `objective_metric`.

    **Arguments:**

    - `objective`: an `AbstractObjective` (e.g. `FrequencyObjective`).
    - `base`: the design whose other fields are kept.
    - `H0_range`: (lowest, highest) $H_0$ [kg m^2/s], both > 0.
    - `n`: grid points along each axis.
    - `earth`: the Earth of the tunings (default `Earth()`).
    - `name`: the prefix of the objective's outputs (`objective_metric`).
    - `progress`: show `run_study`'s progress bar.

    **Returns:** the `xarray.Dataset` of `run_study` over dims `design.z_M` [m]
    and `design.H0` [kg m^2/s] (`<name>_rms` and its terms [rad]), plus the
    tunings along `design.H0`: `z_M_nu2` (exact (25)), `z_M_quadratic` (the
    paper's quadratic), `z_M_fast_gyro` ((26)) [m], and the scalar
    `z_M_body_pendulum` ((11), $A/(mR)$) [m].
    """
    lo, hi = (float(x) for x in H0_range)
    if not (0 < lo < hi < np.inf):
        raise ValueError(f"`H0_range` must be 0 < lowest < highest, got {H0_range}.")
    if int(n) < 2:
        raise ValueError(f"`n` must be >= 2 grid points, got {n}.")
    earth = default_earth(earth)
    H = np.geomspace(lo, hi, int(n))
    tns = _tunings(base, jnp.asarray(H), earth)
    z_nu2 = np.asarray(tns.z_M_nu2)
    Z = np.geomspace(z_nu2.min() / 3, z_nu2.max() * 3, int(n))
    ds = run_study(
        objective_metric(objective, name),
        {"design": base, "earth": earth},
        {"design.z_M": Z, "design.H0": H},
        progress=progress,
    )
    for k in ("z_M_nu2", "z_M_quadratic", "z_M_fast_gyro"):
        ds[k] = ("design.H0", np.asarray(getattr(tns, k)), {"units": "m"})
    ds["z_M_body_pendulum"] = (
        (),
        float(body_pendulum_tuning(base, earth)),
        {"units": "m"},
    )
    return ds


__all__ = ["objective_landscape"]
