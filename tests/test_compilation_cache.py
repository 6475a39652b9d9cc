"""The programs' persistent compilation cache: where it goes, and its opt-out."""

import os

import jax

from diffterra._compilation_cache import SWITCH, cache_directory, enable_compilation_cache


def test_cache_directory_and_opt_out(monkeypatch, tmp_path):
    before = jax.config.jax_compilation_cache_dir
    try:
        monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
        monkeypatch.setenv("DIFFTERRA_CACHE_DIR", str(tmp_path / "c"))
        monkeypatch.setenv(SWITCH, "0")
        assert enable_compilation_cache() is None
        assert not (tmp_path / "c").exists()
        assert jax.config.jax_compilation_cache_dir == before
        monkeypatch.setenv(SWITCH, "1")
        assert enable_compilation_cache() == str(tmp_path / "c")
        assert (tmp_path / "c").is_dir()
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "c")
        # without DIFFTERRA_CACHE_DIR: the XDG user cache directory
        monkeypatch.delenv("DIFFTERRA_CACHE_DIR")
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
        assert cache_directory() == os.path.join(str(tmp_path / "xdg"), "diffterra", "jax")
        # a directory the user gave JAX wins
        monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "j"))
        assert enable_compilation_cache() == str(tmp_path / "j")
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


def test_traced_program_cache_skips_tracing_and_survives_a_bad_file(monkeypatch, tmp_path):
    import jax.numpy as jnp
    import numpy as np

    from diffterra import _compilation_cache as cc

    traces = []

    def program():   # a new function each time, as in a new process (jit caches per function)
        def fn(x, y):
            traces.append(1)   # runs only while tracing
            return jnp.sin(x) * y, jnp.sum(y)
        return fn

    x, y = jnp.linspace(0.0, 1.0, 5), jnp.arange(5.0)
    want = (np.sin(np.linspace(0.0, 1.0, 5)) * np.arange(5.0), 10.0)
    # the library's default: no directory, a plain jit, no file
    monkeypatch.setattr(cc, "_PROGRAMS", None)
    out = cc.traced_program(program(), (x, y), key="t")(x, y)
    np.testing.assert_allclose(out[0], want[0], rtol=1e-6)
    monkeypatch.setattr(cc, "_PROGRAMS", str(tmp_path / "p"))
    traces.clear()
    out = cc.traced_program(program(), (x, y), key="t")(x, y)
    assert len(traces) == 1 and len(list((tmp_path / "p").iterdir())) == 1
    # a second "run": read back, not traced again, same numbers
    traces.clear()
    again = cc.traced_program(program(), (x, y), key="t")(x, y)
    assert traces == []
    np.testing.assert_array_equal(np.asarray(again[0]), np.asarray(out[0]))
    np.testing.assert_allclose(float(again[1]), want[1])
    # another shape or key is another program
    cc.traced_program(program(), (x[:3], y[:3]), key="t")(x[:3], y[:3])
    cc.traced_program(program(), (x, y), key="u")
    assert len(list((tmp_path / "p").iterdir())) == 3
    # a damaged file is traced again and replaced
    for f in (tmp_path / "p").iterdir():
        f.write_bytes(b"not a program")
    traces.clear()
    fixed = cc.traced_program(program(), (x, y), key="t")(x, y)
    assert len(traces) == 1
    np.testing.assert_array_equal(np.asarray(fixed[0]), np.asarray(out[0]))
