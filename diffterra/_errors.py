"""The one base class of diffterra's errors."""

from __future__ import annotations

__all__ = ["DiffterraError"]


class DiffterraError(Exception):
    """Base class of every error diffterra raises on purpose: `except dt.DiffterraError`
    catches them all. The specific ones also derive from the built-in error a Python reader
    expects (`SinkageError`, `sph.SPHError`, `vision.ImageError`, `inverse.DataError`: a
    `ValueError` or `RuntimeError`), so existing handlers keep working."""
