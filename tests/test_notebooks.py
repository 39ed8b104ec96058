"""The notebooks run top to bottom (nbclient, quick settings) in a scratch directory, write their figures
there, and are committed without outputs."""

import os
import pathlib
import sys

import jax
import pytest
from PIL import Image

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = pathlib.Path(__file__).parent.parent / "notebooks"
#: Files each notebook must write into its working directory.
WRITES = {
    "quickstart.ipynb": ["quickstart.png"],
    "explore.ipynb": ["deployment.gif", "contact_forces.png", "journal_orbit.png", "eccentricity.png", "sweep.png",
                      "pareto_front_rigid.png", "pareto_scatter.png"],
}


def _kernel_env() -> dict[str, str]:
    """The environment of the kernel: quick settings, this interpreter's folder first on PATH (so the
    ``python3`` kernel spec starts this venv's Python), and the test suite's compilation cache."""
    env = dict(os.environ)
    env["JAXARRAY_NOTEBOOK_QUICK"] = "1"
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    cache = jax.config.jax_compilation_cache_dir  # set by conftest.py
    if cache:
        env["JAX_COMPILATION_CACHE_DIR"] = str(cache)
        env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "1"
    return env


@pytest.mark.parametrize("name", sorted(WRITES))
def test_notebook_is_committed_without_outputs(name):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code
    for cell in code:
        assert cell.outputs == [], f"{name}: a code cell has stored outputs"
        assert cell.execution_count is None, f"{name}: a code cell has an execution count"


@pytest.mark.parametrize("name", ["explore.ipynb",
                                  # the same API in fewer cells (~40 s of the suite's 10 minutes): -m slow
                                  pytest.param("quickstart.ipynb", marks=pytest.mark.slow)])
def test_notebook_runs(name, tmp_path):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name="python3", timeout=300, allow_errors=False,
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute(env=_kernel_env())  # raises CellExecutionError with the cell's traceback on an error
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not [o for o in cell.outputs if o.output_type == "error"]
    for fname in WRITES[name]:
        path = tmp_path / fname
        assert path.is_file() and path.stat().st_size > 0, f"{name} did not write {fname}"
        with Image.open(path) as im:
            im.verify()
    if name == "explore.ipynb":
        with Image.open(tmp_path / "deployment.gif") as im:
            assert im.n_frames == 12  # FRAMES in quick mode
        text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
        assert "Pareto designs" in text
