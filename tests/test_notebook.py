"""examples/quickstart.ipynb runs from top to bottom (nbclient), so the notebook a
new user opens first cannot rot."""

from pathlib import Path

import pytest
from needs import module

#: Heavy: left out of the quick inner loop (`pytest -m "not slow"`).
pytestmark = pytest.mark.slow

NOTEBOOK = Path(__file__).parents[1] / "examples" / "quickstart.ipynb"


def test_the_quickstart_notebook_executes(tmp_path):
    nbformat = module("nbformat")
    nbclient = module("nbclient")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})  # fmt: skip
    stored = printed(nb)  # as a reader sees the notebook before running it
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "lowest mean TRE over the configurations: " in text
    assert any("image/png" in o.get("data", {}) for o in outputs)  # the figure was drawn
    assert (tmp_path / "runs" / "quickstart" / "results.json").is_file()
    # the notebook is stored with its outputs, and they are a run's: the same words now
    assert stored and stored == printed(nb)


def printed(nb) -> str:
    """What a notebook's cells printed (stream outputs), as stored or as just run."""
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.get("outputs", []) if o.get("output_type") == "stream")  # fmt: skip
