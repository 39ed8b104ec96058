"""The optimization archive: a round trip keeps every number, and no file can make it run code."""

import json
import zipfile

import numpy as np
import pytest
from test_hierarchical import pipeline  # noqa: F401  (the module-scoped optimization fixture)

from jaxarray.optimize.archive import ArchiveError, load_optimization_archive, save_optimization_archive


def _leaves(x, path="opt"):
    """(path, value) of every leaf of a dataclass tree, for an exact comparison."""
    import dataclasses

    if dataclasses.is_dataclass(x):
        for f in dataclasses.fields(x):
            yield from _leaves(getattr(x, f.name), f"{path}.{f.name}")
    elif isinstance(x, dict):
        for k, v in x.items():
            yield from _leaves(v, f"{path}[{k!r}]")
    elif isinstance(x, (list, tuple)):
        yield path, type(x).__name__, len(x)
        for i, v in enumerate(x):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, np.asarray(x)


def test_round_trip_keeps_every_value_and_type(pipeline, tmp_path):  # noqa: F811
    opt = pipeline[3]
    back = load_optimization_archive(save_optimization_archive(tmp_path / "o.npz", opt))
    a, b = list(_leaves(opt)), list(_leaves(back))
    assert [x[0] for x in a] == [x[0] for x in b]
    for x, y in zip(a, b, strict=True):
        if len(x) == 3:
            assert x == y
        else:
            np.testing.assert_array_equal(x[1], y[1], err_msg=x[0])
            assert x[1].dtype == y[1].dtype, x[0]
    assert back.settings == opt.settings and type(back.final.surrogates["latch_time"]) is type(
        opt.final.surrogates["latch_time"])
    x = np.array([0.3, 1.5])
    assert float(back.final.surrogates["impulse_sum"](x)) == float(opt.final.surrogates["impulse_sum"](x))


def _damaged(tmp_path, good):
    raw = good.read_bytes()
    yield "empty", b""
    yield "truncated", raw[: len(raw) // 2]
    yield "garbage", b"\x00garbage" * 100
    yield "pickle", b"\x80\x04\x95" + raw[:50]


def test_damaged_files_are_refused_with_the_file_name(pipeline, tmp_path):  # noqa: F811
    good = save_optimization_archive(tmp_path / "good.npz", pipeline[3])
    for name, data in _damaged(tmp_path, good):
        p = tmp_path / f"{name}.npz"
        p.write_bytes(data)
        with pytest.raises(ArchiveError, match=name):
            load_optimization_archive(p)


def _rewrite(src, dst, edit):
    with np.load(src) as data:
        arrays = {k: data[k] for k in data.files}
    head = json.loads(str(arrays["tree"]))
    edit(head)
    arrays["tree"] = np.asarray(json.dumps(head))
    np.savez(dst, **arrays)


def test_a_file_naming_another_class_or_format_is_refused(pipeline, tmp_path):  # noqa: F811
    good = save_optimization_archive(tmp_path / "good.npz", pipeline[3])

    def foreign(head):
        head["tree"]["fields"]["settings"]["class"] = "Popen"

    def version(head):
        head["format"] = 99

    def missing_field(head):
        del head["tree"]["fields"]["converged"]

    for edit, message in ((foreign, "Popen"), (version, "format"), (missing_field, "fields")):
        _rewrite(good, tmp_path / "bad.npz", edit)
        with pytest.raises(ArchiveError, match=message):
            load_optimization_archive(tmp_path / "bad.npz")
    # An object array (what a pickle would need) is never loaded.
    with np.load(good) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["a0"] = np.array([{"x": 1}], dtype=object)
    np.savez(tmp_path / "obj.npz", **arrays)
    with pytest.raises(ArchiveError, match="obj.npz"):
        load_optimization_archive(tmp_path / "obj.npz")
    assert zipfile.is_zipfile(good)
