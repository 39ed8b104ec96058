"""Parameter files (TOML) and the shipped presets.

A parameter file is a TOML table of :class:`~jaxarray.Params` fields in SI units (vector fields as
arrays), optionally under a ``[params]`` header; unknown names and non-numeric values are refused
with the file, the name and the value. Presets are such files shipped in ``jaxarray/presets/``:

- ``calibrated``: the package defaults (MODEL.md §2 with the post-latch values calibrated in issue 8,
  README "Calibration");
- ``model``: MODEL.md §2's values as they stood before the calibration.

``load_params(source)`` takes a preset name or a path; ``params_toml(params)`` writes one.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from importlib import resources
from pathlib import Path

from .params import InvalidParameterError, Params

__all__ = ["PRESETS", "load_params", "params_toml", "preset_path"]

PRESETS = ("calibrated", "model")


def preset_path(name: str) -> Path:
    """The shipped TOML file of preset ``name``."""
    if name not in PRESETS:
        raise InvalidParameterError(f"preset {name!r} is unknown (presets: {', '.join(PRESETS)})")
    return Path(str(resources.files("jaxarray") / "presets" / f"{name}.toml"))


def _read(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as e:
        raise InvalidParameterError(f"parameter file {str(path)!r}: cannot be read ({e.strerror or e})") from None
    except tomllib.TOMLDecodeError as e:
        raise InvalidParameterError(f"parameter file {str(path)!r}: not valid TOML ({e})") from None
    if "params" in data or any(isinstance(v, dict) for v in data.values()):
        extra = sorted(set(data) - {"params"})
        if extra or not isinstance(data["params"], dict):
            raise InvalidParameterError(f"parameter file {str(path)!r}: only a [params] table is allowed "
                                        f"(found {', '.join(extra) or 'params = a value'})")
        data = data["params"]
    return data


def load_params(source: str | os.PathLike, base: Params | None = None) -> tuple[Params, dict]:
    """Params from a preset name or a TOML file, over ``base`` (default ``Params()``); returns
    (params, the values the file sets). Raises InvalidParameterError naming the file and field."""
    text = os.fspath(source)
    path = preset_path(text) if text in PRESETS else Path(text)
    data = _read(path)
    base = Params() if base is None else base
    fields = {f.name: f.default for f in dataclasses.fields(Params)}
    changes: dict = {}
    for name, value in data.items():
        if name not in fields:
            raise InvalidParameterError(f"parameter file {str(path)!r}: unknown parameter {name!r} "
                                        "(see `jaxarray params`)")
        vector = isinstance(fields[name], (tuple, list))
        values = value if isinstance(value, list) else [value]
        if vector != isinstance(value, list) or not values or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            shape = f"an array of {len(fields[name])} numbers" if vector else "a number"
            raise InvalidParameterError(f"parameter file {str(path)!r}: {name} = {value!r} must be {shape}")
        if vector and len(values) != len(fields[name]):
            raise InvalidParameterError(f"parameter file {str(path)!r}: {name} = {value!r} needs "
                                        f"{len(fields[name])} values")
        if not all(math.isfinite(float(v)) for v in values):
            raise InvalidParameterError(f"parameter file {str(path)!r}: {name} = {value!r} is not finite")
        changes[name] = tuple(float(v) for v in values) if vector else float(value)
    return base.replace(**changes), changes


def params_toml(params: Params | None = None, header: str = "") -> str:
    """Every field of ``params`` (default ``Params()``) as a TOML ``[params]`` table, SI units."""
    params = Params() if params is None else params
    lines = [f"# {line}" if line else "#" for line in header.splitlines()] if header else []
    lines.append("[params]")
    for name, value in params.as_dict().items():
        text = "[" + ", ".join(repr(float(v)) for v in value) + "]" if isinstance(value, list) else repr(float(value))
        lines.append(f"{name} = {text}")
    return "\n".join(lines) + "\n"
