"""Soil-parameter inversion for diffterra.

- `fit`: joint least-squares fit of the Wong–Reece angle coefficients (a0, a1, b0, b1) and the
  pressure–sinkage parameters (kc, kφ, n; also c, φ, K on request) to single-wheel observations
  and plate curves, with Gauss–Newton uncertainty and an identifiability check.
- `linear_fit`: the paper's baseline (eqs. 29–30, plus Bekker's plate-curve regression).
- `Observations`, `PlateCurves`, `read_observations`, `read_plates`: the data (SI; CSV angles
  in degrees).

SI units throughout: m, N, N·m, Pa, rad.
"""

from ._data import QUANTITIES as QUANTITIES
from ._data import DataError as DataError
from ._data import Observations as Observations
from ._data import PlateCurves as PlateCurves
from ._data import read_observations as read_observations
from ._data import read_plates as read_plates
from ._data import write_observations as write_observations
from ._data import write_plates as write_plates
from ._fit import DEFAULT_SCALES as DEFAULT_SCALES
from ._fit import LOSSES as LOSSES
from ._fit import SCALE_COLUMNS as SCALE_COLUMNS
from ._fit import FitResult as FitResult
from ._fit import fit as fit
from ._fit import scales_from_columns as scales_from_columns
from ._linear import LinearFit as LinearFit
from ._linear import linear_fit as linear_fit
from ._linear import plate_regression as plate_regression
from ._params import DEFAULT_FREE as DEFAULT_FREE
from ._params import PARAMETERS as PARAMETERS
from ._params import UNITS as UNITS
from ._solvers import SOLVERS as SOLVERS
from ._solvers import SolverSettings as SolverSettings

#: the public API (what `from ... import *` and the API reference take)
__all__ = [
    "QUANTITIES",
    "DataError",
    "Observations",
    "PlateCurves",
    "read_observations",
    "read_plates",
    "write_observations",
    "write_plates",
    "DEFAULT_SCALES",
    "SCALE_COLUMNS",
    "scales_from_columns",
    "LOSSES",
    "FitResult",
    "fit",
    "LinearFit",
    "linear_fit",
    "plate_regression",
    "DEFAULT_FREE",
    "PARAMETERS",
    "UNITS",
    "SOLVERS",
    "SolverSettings",
]

