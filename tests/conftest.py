"""Shared test setup: float64 (via ``import jaxarray``) and JAX's persistent compilation cache."""

import os
import pathlib

#: XLA's classic CPU code generator, not the new fusion emitters: it compiles these programs ~40 % faster for the
#: same run time (flexible clearance-joint batch of 8: compile 5.4 -> 3.1 s, step 8.7-9.1 vs 9.0-9.4 us per
#: design), and a cold test run is mostly compiles. Its transcendental functions round differently, which the
#: chaotic indices amplify; tests that compare programs use their round-off spread (helpers.roundoff_spread).
#: Subprocesses (CLI, notebook and multi-process tests) inherit it; an XLA_FLAGS that names it wins.
_FLAG = "--xla_cpu_use_fusion_emitters=false"
if _FLAG.split("=")[0] not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {_FLAG}".strip()

import jax  # noqa: E402

import jaxarray  # noqa: E402,F401  (enables float64)

_cache = pathlib.Path(os.environ.get("JAXARRAY_TEST_CACHE", pathlib.Path(__file__).parent.parent / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(_cache))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

#: Test files longest first (cold-cache wall seconds in benchmarks/results/suite_compile.json, AMD machine: 231, 172,
#: 157, 155, 149, 83, 68, 67, 67, 62, 61, 31; the rest < 23 each), so that pytest-xdist (``--dist loadfile
#: --no-loadscope-reorder``) hands them out in that order and the short files even out the two workers' ends.
LONG_FILES = ("test_sensitivity.py", "test_sweep.py", "test_system.py", "test_integrator.py", "test_reproduce.py",
              "test_nsga2.py", "test_latch_system.py", "test_notebooks.py", "test_hierarchical.py",
              "test_distributed.py", "test_robust.py", "test_reliability.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: k for k, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FILES)))  # stable: the rest keep their order


#: ``JAXARRAY_COMPILE_LOG=FILE`` appends one JSON line per test (setup, call and teardown together) with the
#: seconds JAX spent tracing, lowering and compiling and reading its persistent cache (jax.monitoring events),
#: and how many of each: where a cold run's time goes (``benchmarks/suite_compile.py`` summarizes it).
_COMPILE_LOG = os.environ.get("JAXARRAY_COMPILE_LOG")
_EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace",
           "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
           "/jax/core/compile/backend_compile_duration": "compile",
           "/jax/compilation_cache/cache_retrieval_time_sec": "cache_read"}
_totals: dict[str, float] = {}

if _COMPILE_LOG:
    import json
    import time

    import pytest

    def _listen(event: str, duration: float, **_) -> None:
        if event in _EVENTS:
            name = _EVENTS[event]
            _totals[f"{name}_s"] = _totals.get(f"{name}_s", 0.0) + duration
            _totals[f"{name}_n"] = _totals.get(f"{name}_n", 0) + 1

    jax.monitoring.register_event_duration_secs_listener(_listen)

    @pytest.hookimpl(wrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        _totals.clear()
        start = time.perf_counter()
        try:
            return (yield)
        finally:
            row = {"test": item.nodeid, "wall_s": time.perf_counter() - start, "pid": os.getpid(), **_totals}
            with open(_COMPILE_LOG, "a") as f:
                f.write(json.dumps(row) + "\n")
