"""The example notebooks run from top to bottom in a fresh kernel (nbclient), show
their plots inline and print no warnings; they are committed without outputs."""

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("matplotlib")
pytest.importorskip("xarray")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NOTEBOOKS = sorted(p.name for p in EXAMPLES.glob("*.ipynb"))


def test_there_are_examples():
    assert len(NOTEBOOKS) >= 3, NOTEBOOKS


@pytest.mark.slow  # about 20 s each on 2 cores, mostly Taichi's compilation
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_example_notebook_runs_and_shows_its_plots(name, tmp_path):
    nb = nbformat.read(EXAMPLES / name, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), (
        f"{name} is committed with outputs: clear them"
    )
    # In the test's folder: whatever a notebook writes stays out of the tree.
    client = nbclient.NotebookClient(
        nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": tmp_path}}
    )
    # The kernel imports the package these tests import (a work tree's, on
    # PYTHONPATH, or the installed one), whatever its own folder.
    import taichi_slider

    home = str(Path(taichi_slider.__file__).resolve().parents[1])
    path = os.pathsep.join(p for p in (home, os.environ.get("PYTHONPATH")) if p)
    client.execute(env={**os.environ, "PYTHONPATH": path})
    outputs = [o for c in code for o in c.outputs]
    assert any("image/png" in o.get("data", {}) for o in outputs), "no inline plot"
    streams = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    for noise in ("IProgress", "Warning", "[Taichi]", "shell detected"):
        assert noise not in streams, streams[-2000:]
    if name.startswith("01"):
        text = "".join(o.get("data", {}).get("text/plain", "") for o in code[1].outputs)
        assert text.startswith("<Run 1D fixed N=256") and len(text) < 300, text
    if name.startswith("04"):  # the live view: a widget, shown, advanced headless
        widget = "application/vnd.jupyter.widget-view+json"
        (shown,) = [o for o in code[1].outputs if widget in o.get("data", {})]
        assert shown["data"]["text/plain"].startswith("<LiveView 2D 32×32"), shown
        assert "step 50," in shown["data"]["text/plain"]
        assert "widgets" in nb.metadata  # the widget's state, saved by the runner
