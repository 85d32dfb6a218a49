"""Every notebook runs top to bottom with small parameters."""

from pathlib import Path

import nbformat
import pytest

nbclient = pytest.importorskip("nbclient", reason="notebook tests need the [tests] extra")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
SMALL = {
    "01_quickstart": "TOTAL_TIMESTEPS = 600\nSEED = 0",
    "02_compare_methods": "TOTAL_TIMESTEPS = 600\nEPISODES = 1\nMAP = 'map1'\nSEED = 0\nOUT = 'runs/compare'",
    "03_tune_weights": "N_TRIALS = 2\nTIMESTEPS = 200\nSTORAGE = 'sqlite:///runs/tune_notebook.db'\nSEED = 0",
    "04_training_curves": "RUN = None\nTOTAL_TIMESTEPS = 1_000\nSEED = 0",
}


def test_every_notebook_is_covered():
    assert {p.stem for p in NOTEBOOKS.glob("*.ipynb")} == set(SMALL)


@pytest.mark.slow  # 25-40 s each: every notebook end to end, as the README's snippets
@pytest.mark.parametrize("name", sorted(SMALL))
def test_notebook_runs(tmp_path, name):
    notebook = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    parameters = [c for c in notebook.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(parameters) == 1, "each notebook has one parameters cell"
    parameters[0].source = SMALL[name]
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError if a cell fails
    outputs = [o for c in notebook.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert any(o.get("output_type") == "display_data" and "image/png" in o.get("data", {}) for o in outputs)
