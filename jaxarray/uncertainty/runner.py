"""The robust design study of one system end to end: spec -> :func:`robust_optimize` -> the report."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..config import Config
from ..params import Params
from .evaluation import BatchSimulator, sweep_simulator
from .report import robust_report
from .robust import RobustSettings, RobustStudy, robust_optimize
from .spec import UncertaintySpec, load_spec

__all__ = ["run_robust"]


def run_robust(spec: UncertaintySpec | str | Path, system: str = "rigid", out_dir: str | Path | None = None, *,
               params: Params | None = None, config: Config | None = None, settings: RobustSettings | None = None,
               joints: str = "clearance", t_end: float | None = None, chunk_size: int | None = None,
               progress: bool = True, log: Callable[[str], Any] | None = print,
               simulator: BatchSimulator | None = None) -> RobustStudy:
    """The robust study of one system end to end: load the spec (a TOML path or an UncertaintySpec), run
    :func:`robust_optimize` (the simulations stored under ``out_dir/sweeps/``, resumable) and write
    :func:`robust_report` to ``out_dir``. ``config`` overrides system/joints/t_end."""
    params = Params() if params is None else params
    if not isinstance(spec, UncertaintySpec):
        spec = load_spec(spec, params)
    if config is None:
        config = Config(system=system, joints=joints, **({} if t_end is None else {"t_end": float(t_end)}))
    out = None if out_dir is None else Path(out_dir)
    if simulator is None:
        grid_sim = sweep_simulator(chunk_size=chunk_size, progress=progress,
                                   out=None if out is None else out / "sweeps" / "grid")
        fresh_sim = sweep_simulator(chunk_size=chunk_size, progress=progress,
                                    out=None if out is None else out / "sweeps" / "fresh")
    else:
        grid_sim = fresh_sim = simulator
    study = robust_optimize(params, config, spec, settings, simulator=grid_sim, fresh_simulator=fresh_sim, log=log)
    if out is not None:
        robust_report(study, out)
    return study
