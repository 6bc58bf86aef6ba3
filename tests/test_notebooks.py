"""Every notebook runs top to bottom on a fresh kernel; its cells assert what they compute; every
cell that draws shows its figure, and the HTML of ``make notebooks`` holds them."""

import re
from pathlib import Path

import nbformat
import pytest
from conftest import REAL_DATA
from nbclient import NotebookClient
from nbconvert import HTMLExporter

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
#: A code cell that draws: pyplot, a ``.plot(`` method, a ``plot_…(`` or ``…_figure(`` function.
DRAWS = re.compile(r"\bplt\.|\.plot\(|\bplot_\w+\(|_figure\(")
#: Cells that use the real recordings (drawing nothing where they are absent).
REAL = re.compile(r"\bhave_real\b|^if runs:", re.M)


def _pngs(cell) -> int:
    return sum("image/png" in output.get("data", {}) for output in cell.get("outputs", ()))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_and_shows_its_figures(path, monkeypatch):
    nb = nbformat.read(path, as_version=4)
    assert all(not cell.get("outputs") for cell in nb.cells if cell.cell_type == "code"), \
        f"{path.name} is stored with outputs; clear them"
    # As `make notebooks` runs them: the kernel's own inline backend, whatever the caller's MPLBACKEND.
    monkeypatch.delenv("MPLBACKEND", raising=False)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    drawing = [i for i, cell in enumerate(nb.cells) if cell.cell_type == "code" and DRAWS.search(cell.source)
               and (REAL_DATA.is_dir() or not REAL.search(cell.source))]
    assert drawing, f"{path.name} draws nothing"
    blank = [i for i in drawing if _pngs(nb.cells[i]) == 0]
    assert not blank, f"{path.name}: cells {blank} draw but show no figure"
    html, _ = HTMLExporter().from_notebook_node(nb)
    figures = [output["data"]["image/png"].replace("\n", "") for cell in nb.cells for output in cell.get("outputs", ())
               if "image/png" in output.get("data", {})]
    assert len(figures) >= len(drawing) and all(f"data:image/png;base64,{png[:200]}" in html for png in figures)
