"""Soil-parameter inversion for diffterra (joint least-squares fit of a0, a1, b0, kc, kφ, n).

The inversion itself is tracked separately and is not part of this release; this package
exists so that its import path is stable.
"""
