"""An :class:`~jaxarray.optimize.hierarchical.Optimization` stored as data, never as code.

One ``.npz`` file (read with ``allow_pickle=False``): every array of the result under a numbered key,
and one JSON skeleton (key ``tree``) that names each dataclass by its class name from a fixed
allow-list, so loading a file can only ever construct these classes from numbers and strings. A file
that is damaged, of another format version, or names anything else raises :class:`ArchiveError`
(a ``ValueError``) with the file's name; nothing in it is executed.
"""

from __future__ import annotations

import dataclasses
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..results import atomic_open
from ..surrogate import RBFSurrogate
from .hierarchical import (
    Choice,
    FeasibleRegion,
    HierarchicalSettings,
    Optimization,
    ParetoFront,
    Round,
    TrainingSet,
    Verification,
)

__all__ = ["ArchiveError", "save_optimization_archive", "load_optimization_archive", "ARCHIVE_FORMAT"]

#: Format version written into every archive; another version is refused on load.
ARCHIVE_FORMAT = 1
#: The only classes an archive may name.
_CLASSES = {c.__name__: c for c in (Optimization, HierarchicalSettings, Round, TrainingSet, FeasibleRegion,
                                    ParetoFront, Choice, Verification, RBFSurrogate)}


class ArchiveError(ValueError):
    """An optimization archive that cannot be read back (damaged, foreign, or of another format)."""


def _encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return {"int": int(value)}
    if isinstance(value, (float, np.floating)):
        return {"float": repr(float(value))}
    if isinstance(value, (np.ndarray, jax.Array)):
        key = f"a{len(arrays)}"
        arrays[key] = np.asarray(value)
        return {"array": key, "jax": isinstance(value, jax.Array)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        name = type(value).__name__
        if _CLASSES.get(name) is not type(value):
            raise TypeError(f"cannot archive a {type(value).__qualname__}")
        return {"class": name, "fields": {f.name: _encode(getattr(value, f.name), arrays)
                                          for f in dataclasses.fields(value)}}
    if isinstance(value, tuple):
        return {"tuple": [_encode(v, arrays) for v in value]}
    if isinstance(value, list):
        return {"list": [_encode(v, arrays) for v in value]}
    if isinstance(value, dict):
        return {"dict": [[_encode(k, arrays), _encode(v, arrays)] for k, v in value.items()]}
    raise TypeError(f"cannot archive a {type(value).__qualname__}")


def _decode(node: Any, arrays: Any) -> Any:
    if node is None or isinstance(node, (bool, str)):
        return node
    if not (isinstance(node, dict) and len(node) >= 1):
        raise ArchiveError(f"unexpected node {str(node)[:60]!r}")
    if "int" in node:
        return int(node["int"])
    if "float" in node:
        return float(node["float"])
    if "array" in node:
        a = arrays[str(node["array"])]
        return jnp.asarray(a) if node.get("jax") else a
    if "tuple" in node:
        return tuple(_decode(v, arrays) for v in node["tuple"])
    if "list" in node:
        return [_decode(v, arrays) for v in node["list"]]
    if "dict" in node:
        return {_decode(k, arrays): _decode(v, arrays) for k, v in node["dict"]}
    if "class" in node:
        cls = _CLASSES.get(node["class"])
        if cls is None:
            raise ArchiveError(f"names the class {str(node['class'])[:60]!r}, which an archive may not hold")
        fields = {f.name for f in dataclasses.fields(cls)}
        given = node.get("fields")
        if not isinstance(given, dict) or set(given) != fields:
            raise ArchiveError(f"{cls.__name__} has fields {sorted(fields)}, the file {sorted(given or ())}")
        return cls(**{k: _decode(v, arrays) for k, v in given.items()})
    raise ArchiveError(f"unexpected node {str(node)[:60]!r}")


def save_optimization_archive(path: str | os.PathLike, opt: Optimization) -> Path:
    """Write ``opt`` to ``path`` (an ``.npz`` file, atomically)."""
    arrays: dict[str, np.ndarray] = {}
    tree = _encode(opt, arrays)
    head = json.dumps({"format": ARCHIVE_FORMAT, "kind": "jaxarray optimization", "tree": tree})
    path = Path(path)
    with atomic_open(path) as fh:
        np.savez(fh, tree=np.asarray(head), **arrays)
    return path


def load_optimization_archive(path: str | os.PathLike) -> Optimization:
    """The :class:`Optimization` stored at ``path``; :class:`ArchiveError` if it cannot be trusted."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            head = json.loads(str(data["tree"]))
            if not isinstance(head, dict) or head.get("format") != ARCHIVE_FORMAT:
                raise ArchiveError(f"not an optimization archive of format {ARCHIVE_FORMAT}")
            opt = _decode(head.get("tree"), {k: data[k] for k in data.files if k != "tree"})
    except ArchiveError as e:
        raise ArchiveError(f"{path}: {e}") from None
    except (OSError, EOFError, KeyError, TypeError, ValueError, RecursionError, zipfile.BadZipFile) as e:
        raise ArchiveError(f"{path}: unreadable optimization archive ({type(e).__name__}: {e})") from None
    if not isinstance(opt, Optimization):
        raise ArchiveError(f"{path}: holds a {type(opt).__name__}, not an Optimization")
    return opt
