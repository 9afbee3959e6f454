"""The tutorial notebook (docs/tutorial.ipynb) runs from top to bottom
without an error (nbclient), so it follows the code."""

import os
import pathlib

import nbformat
from nbclient import NotebookClient

ROOT = pathlib.Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "docs" / "tutorial.ipynb"


def test_tutorial_runs(tmp_path, monkeypatch):
    # The kernel imports this checkout's ballbot_drake.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(notebook, timeout=120, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}
                   ).execute()
    outputs = [output for cell in notebook.cells
               if cell.cell_type == "code" for output in cell.outputs]
    text = "".join(output.get("text", "") for output in outputs)
    assert "settle RMS" in text and "soft" in text, text
    # The sweep's table: the soft gain's row and the default's, reached.
    lines = text.splitlines()
    assert any(line.split()[:1] == ["6000"] for line in lines), text
    assert any(line.split()[:2] == ["8255.56", "yes"] for line in lines)
    # The three figures were drawn (as images).
    assert sum("image/png" in output.get("data", {})
               for output in outputs) >= 3
