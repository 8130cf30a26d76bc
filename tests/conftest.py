import jax
import pytest
from hypothesis import settings

# Physics in float64 (see README: float64 policy); strict promotion so that a
# silent int->float or float32->float64 promotion fails loudly, as in diffrax.
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

# JIT compilation dominates; keep property tests small and free of deadlines.
settings.register_profile("ci", max_examples=25, deadline=None, print_blob=True)
settings.load_profile("ci")


@pytest.fixture(scope="session")
def earth():
    import schuler_jax

    return schuler_jax.Earth()
