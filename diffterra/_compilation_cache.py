"""JAX's persistent compilation cache for diffterra's command-line programs and examples.

The programs compile nested solves for tens of seconds on a 2-core CPU; with the cache a
second run reuses XLA's compiled executables (tracing still runs). Applications switch it on
(`python -m diffterra.invert`, `python -m diffterra.calibrate`, `python -m diffterra.sph`,
`examples/vehicle.py`); the library itself never changes JAX's global configuration.

Where: `$DIFFTERRA_CACHE_DIR`, else `$XDG_CACHE_HOME/diffterra/jax`, else
`~/.cache/diffterra/jax`. A `JAX_COMPILATION_CACHE_DIR` the user set wins. Off with
`DIFFTERRA_COMPILATION_CACHE=0`.
"""

from __future__ import annotations

import os

#: environment variable that switches the cache off when set to 0, "no", "off" or "false"
SWITCH = "DIFFTERRA_COMPILATION_CACHE"


def cache_directory() -> str:
    """The directory the cache uses (see the module docstring)."""
    if os.environ.get("DIFFTERRA_CACHE_DIR"):
        return os.environ["DIFFTERRA_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "diffterra", "jax")


def enable_compilation_cache() -> str | None:
    """Switch JAX's persistent compilation cache on (programs only); returns its directory,
    or None when switched off or when the directory cannot be created (the program then runs
    uncached)."""
    if os.environ.get(SWITCH, "1").strip().lower() in ("0", "no", "off", "false"):
        return None
    import jax

    path = os.environ.get("JAX_COMPILATION_CACHE_DIR") or cache_directory()
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    # the programs' compilations worth keeping take seconds; tiny ones are not written
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return path
