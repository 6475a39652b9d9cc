"""Notebooks run top to bottom (their own asserts check the numbers they show)."""

import os

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         "notebooks")


EXPECT = {  # text each notebook prints once its own asserts have passed
    "bekker_wong_tour.ipynb": ("θf=", "implicit:"),
    "calibration.ipynb": ("max held-out traction error", "kc and kphi cannot be separated",
                          "SPH joint fit: RMS drawbar-pull residual"),
    "vehicle.ipynb": ("steepest slope", "optimised knots"),
}
# notebooks that take minutes go to the slow suite (the vehicle notebook, since its helpers
# compile in 10–30 s each, runs in about 1.5 min: benchmarks/results/compile.md)
SLOW: set = set()


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
                                  for n in sorted(EXPECT)])
def test_notebook_executes(name):
    nb = nbformat.read(os.path.join(NOTEBOOKS, name), as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": NOTEBOOKS}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert all(marker in text for marker in EXPECT[name]), text[-2000:]
    assert any("image/png" in o.get("data", {}) for o in outputs)
