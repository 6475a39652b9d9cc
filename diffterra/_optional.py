"""Optional dependencies (the `plot` and `vision` extras): one place for the check and its
message."""

from __future__ import annotations

import importlib
import importlib.util

#: the extra that installs each optional top-level module
EXTRAS = {"matplotlib": "plot", "cv2": "vision"}


def available(module: str) -> bool:
    """Whether the optional top-level `module` (a key of `EXTRAS`) can be imported."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):   # a module blocked with sys.modules[name] = None
        return False


def require(module: str, user: str):
    """Import `module` (e.g. "matplotlib.pyplot") for `user` (what needs it, as the error
    names it), or raise an ImportError that says which extra installs it."""
    top = module.split(".")[0]
    try:
        return importlib.import_module(module)
    except ImportError as e:
        extra = EXTRAS.get(top, "all")
        raise ImportError(f"{user} needs {top}, which is not installed: "
                          f"pip install 'diffterra[{extra}]'") from e
