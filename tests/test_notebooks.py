"""Every notebook in notebooks/ runs top to bottom without error (as in CI)."""

import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((pathlib.Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    nb = nbformat.read(path, as_version=4)
    # Notebooks that read the shipped example data (examples/) find the
    # repository here: the kernel inherits the environment, not the folder.
    monkeypatch.setenv("SCHULER_JAX_ROOT", str(path.parent.parent))
    # Executed in a temporary folder, so that the figures it saves (to
    # ./figures) never overwrite the committed ones: a test run leaves the
    # checkout clean. The executed copy is discarded.
    client = NotebookClient(
        nb,
        timeout=900,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    errors = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.get("output_type") == "error"
    ]
    assert not errors
    assert any((tmp_path / "figures").glob("*.png")), "the notebook saved no figure"
