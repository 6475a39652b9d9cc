import atexit
import os
import shutil
import sys
import tempfile

# One XLA compilation cache for the whole session, shared with the tests that start a CLI
# subprocess or a notebook kernel (they inherit the environment): a program that several
# processes or re-traced closures build compiles once. Every test still traces and runs in
# full; only XLA's compile step is reused. A cache directory the user set is kept as is.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _jax_cache = tempfile.mkdtemp(prefix="diffterra-jax-cache-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _jax_cache
    atexit.register(shutil.rmtree, _jax_cache, ignore_errors=True)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.1")

import jax  # noqa: E402
import pytest  # noqa: E402

# Accuracy tests run in float64 (the library never flips this itself; see README).
jax.config.update("jax_enable_x64", True)

sys.path.insert(0, os.path.dirname(__file__))

# Named tolerances per dtype (relative).
RTOL = {"float64": 1e-9, "float32": 1e-4}


@pytest.fixture(scope="session")
def paper():
    import diffterra.presets as P

    return P.PAPER_WHEEL, P.CLAY_W20, P.paper_angles("clay-w20", 5000.0)
