"""Shared test setup: float64 (via ``import jaxarray``) and JAX's persistent compilation cache."""

import os
import pathlib

import jax

import jaxarray  # noqa: F401  (enables float64)

_cache = pathlib.Path(os.environ.get("JAXARRAY_TEST_CACHE", pathlib.Path(__file__).parent.parent / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(_cache))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
