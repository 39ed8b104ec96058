"""Shared test setup: float64 (via ``import jaxarray``) and JAX's persistent compilation cache."""

import os
import pathlib

import jax

import jaxarray  # noqa: F401  (enables float64)

_cache = pathlib.Path(os.environ.get("JAXARRAY_TEST_CACHE", pathlib.Path(__file__).parent.parent / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(_cache))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

#: Test files that take minutes, started first so that pytest-xdist (``--dist loadfile``) runs the short
#: files on the other worker meanwhile instead of after them.
LONG_FILES = ("test_reproduce.py", "test_notebooks.py")


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda item: item.path.name not in LONG_FILES)  # stable: other files keep their order
