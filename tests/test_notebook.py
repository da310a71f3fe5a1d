"""examples/quickstart.ipynb runs from top to bottom in a fresh kernel, offline, and shows its views inline."""

from __future__ import annotations

from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "quickstart.ipynb"


def test_quickstart_notebook_runs_and_shows_its_views_inline(tmp_path):
    """Every cell of the quickstart notebook runs without error; the log, the replay and the sweep render as HTML, the plots as PNG."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    # generous per-cell limit: it only ends a hung kernel, a slow machine waits instead of failing
    nbclient.NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert any("SimLog: LinkSideController" in h and "verdict" in h for h in html), "the log shows no summary"
    assert any('<iframe srcdoc="' in h and "vsaPinCommands" in h for h in html), "the replay does not show inline"
    assert any("<b>sweep</b>" in h and "kp [N m/rad]" in h for h in html), "the sweep shows no summary"
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 2  # the run's plot and the sweep map
    assert (tmp_path / "quickstart_replay.html").is_file()
