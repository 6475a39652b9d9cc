import os
import sys

import jax
import pytest

# Accuracy tests run in float64 (the library never flips this itself; see README).
jax.config.update("jax_enable_x64", True)

sys.path.insert(0, os.path.dirname(__file__))

# Named tolerances per dtype (relative).
RTOL = {"float64": 1e-9, "float32": 1e-4}


@pytest.fixture(scope="session")
def paper():
    import diffterra.presets as P

    return P.PAPER_WHEEL, P.CLAY_W20, P.paper_angles("clay-w20", 5000.0)
