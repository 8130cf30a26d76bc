"""The evaluation of a function over many points, the points shared over the
devices: written once for the parameter studies (`design/_study.py`) and the
robust objective's tolerance points (`design/_robust.py`).

`jax.shard_map`, not sharding propagation: every device runs the same
program on its own share of the points whatever the number of devices, so
the results are identical, bit for bit, on 1 or N devices (propagation was
free to gather the points and vectorise them differently). The result is
then gathered to every device (and every host, under `jax.distributed`), so
each process can read all of it back.
"""

import equinox as eqx
import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

# The one mesh axis: the points.
POINTS = "points"


def points_mesh(devices=None) -> Mesh:
    """A one-dimensional mesh (axis `"points"`) over `devices`: `None` (all of
    `jax.devices()`), a number n (the first n), or a sequence of devices.

    **Raises:** `ValueError` naming `devices` if there are not that many.
    """
    if devices is None:
        devs = jax.devices()
    elif isinstance(devices, int):
        all_devs = jax.devices()
        if not 1 <= devices <= len(all_devs):
            raise ValueError(
                f"`devices` = {devices}, but {len(all_devs)} device(s) are available."
            )
        devs = all_devs[:devices]
    else:
        devs = list(devices)
        if not devs:
            raise ValueError("`devices` is empty.")
    return Mesh(np.asarray(devs), (POINTS,))


def map_over_points(f, tree, rows, mesh: Mesh):
    """`f(tree, rows)` with the leading axis of `rows` split over the mesh's
    points (each device gets its share; `tree`, a pytree of parameters, goes
    to every device whole) and the result gathered to every device.

    **Arguments:**

    - `f`: `(tree, local_rows) -> pytree` whose leaves have the local rows as
        their leading axis; written for one device's rows.
    - `tree`: the pytree `f` is evaluated with (its arrays are replicated,
        the rest is static).
    - `rows`: the points, leading axis divisible by the number of devices.
    - `mesh`: from `points_mesh`.
    """
    dyn, static = eqx.partition(tree, eqx.is_array)

    def local(dyn, rows):
        return f(eqx.combine(dyn, static), rows)

    out = jax.shard_map(
        local,
        mesh=mesh,
        in_specs=(P(), P(POINTS)),
        out_specs=P(POINTS),
        check_vma=False,
    )(dyn, rows)
    return jax.lax.with_sharding_constraint(out, NamedSharding(mesh, P()))
