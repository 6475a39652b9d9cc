"""Caches for diffterra's command-line programs and examples: JAX's persistent compilation
cache and a cache of traced programs.

The programs compile nested solves for tens of seconds on a 2-core CPU; with the compilation
cache a second run reuses XLA's compiled executables. Tracing still runs then (about 2 s for
the main job's model and Jacobian); `traced_program` also keeps the traced and lowered program
(`jax.export`, serialised StableHLO) so that a second run skips tracing too. Applications
switch both on (`python -m diffterra.invert`, `python -m diffterra.calibrate`,
`python -m diffterra.sph`, `examples/vehicle.py`); the library itself never changes JAX's
global configuration and writes no file unless a program switched the caches on.

Where: `$DIFFTERRA_CACHE_DIR`, else `$XDG_CACHE_HOME/diffterra/jax`, else
`~/.cache/diffterra/jax`. A `JAX_COMPILATION_CACHE_DIR` the user set wins. Off with
`DIFFTERRA_COMPILATION_CACHE=0`.
"""

from __future__ import annotations

import hashlib
import os
import tempfile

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
    global _PROGRAMS
    _PROGRAMS = os.path.join(path, "diffterra-programs")
    return path


#: where `traced_program` keeps serialised programs; None (the library's default) keeps none
_PROGRAMS: str | None = None


def _source_digest() -> str:
    """SHA-256 of the source of the packages a program may trace (diffterra and inverse), so
    that any change to the code invalidates the stored programs."""
    import diffterra
    import inverse

    h = hashlib.sha256()
    for package in (diffterra, inverse):
        root = os.path.dirname(os.path.abspath(package.__file__))
        for folder, dirs, files in os.walk(root):
            dirs.sort()
            for name in sorted(files):
                if name.endswith(".py"):
                    with open(os.path.join(folder, name), "rb") as f:
                        h.update(name.encode() + b"\0" + f.read())
    return h.hexdigest()


def traced_program(fn, args, key: str):
    """`jax.jit(fn)` for the flat array arguments `args` (their shapes and dtypes), through
    the traced-program cache when a program switched it on.

    `fn` takes and returns flat sequences of arrays; `key` names everything else the trace
    depends on (static configuration, as a deterministic repr). The stored program is keyed
    by `key`, the argument shapes and dtypes, the source of diffterra and inverse, the JAX
    version, the float width and the backend; a program that cannot be read is traced again.
    Returns a callable with `fn`'s signature.
    """
    import jax

    if _PROGRAMS is None:
        return jax.jit(fn)
    specs = [jax.ShapeDtypeStruct(jax.numpy.shape(a), jax.numpy.result_type(a)) for a in args]
    ident = repr((key, [(s.shape, str(s.dtype)) for s in specs], _source_digest(),
                  jax.__version__, bool(jax.config.jax_enable_x64), jax.default_backend()))
    path = os.path.join(_PROGRAMS, hashlib.sha256(ident.encode()).hexdigest() + ".jaxexport")
    try:
        with open(path, "rb") as f:
            exported = jax.export.deserialize(bytearray(f.read()))
    except Exception:  # missing, partial or from another JAX: trace it again
        exported = jax.export.export(jax.jit(fn))(*specs)
        _store(path, exported)
    return jax.jit(exported.call)


def _store(path, exported):
    """Write a serialised program atomically; a failure (no space, no flatbuffers) only
    costs the next run its tracing."""
    try:
        blob = exported.serialize()
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=os.path.dirname(path), delete=False) as f:
            tmp = f.name
            f.write(blob)
        os.replace(tmp, path)
    except Exception:
        if "tmp" in locals() and os.path.exists(tmp):
            os.remove(tmp)
