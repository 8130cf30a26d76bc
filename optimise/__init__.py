"""Design-optimisation programs built on schuler_jax (run from the repo root)."""
