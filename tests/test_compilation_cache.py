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
