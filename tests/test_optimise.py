"""The optax loop: both optimisers it offers run and descend."""

import jax.numpy as jnp
import numpy as np
import pytest

from schuler_jax import optimise


def _bowl(theta):
    # An elongated bowl with its minimum at (1, -2).
    return (theta[0] - 1) ** 2 + 10 * (theta[1] + 2) ** 2


@pytest.mark.parametrize("name, steps", [("lbfgs", 20), ("adam", 300)])
def test_optimisers_reach_the_minimum(name, steps):
    res = optimise(
        _bowl,
        jnp.array([-1.0, 1.5]),
        optimiser=name,
        steps=steps,
        learning_rate=0.2,
        progress=False,
    )
    assert res.path.shape == (steps + 1, 2)
    assert float(res.value) < 1e-3 * float(res.values[0])
    np.testing.assert_allclose(res.theta, [1.0, -2.0], atol=1e-2)
