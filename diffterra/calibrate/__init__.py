"""Virtual calibration, end to end: lab parameters → SPH tests → angles and traction →
inversion → held-out prediction.

    python -m diffterra.calibrate --soil clay-w20 [--quick] [--wheel-spacing M] [--out DIR]
                                  [--cache DIR]

1. Lab parameters (c, φ, E, ν, density; `diffterra.sph.SPH_SOILS`) → Drucker–Prager
   (`diffterra.soil`: the solver's plane-strain match and the paper's Table 2 form).
2. Virtual bevameter: SPH strip-plate tests at two widths → kc, kφ, n (Bekker's regression).
3. Virtual single-wheel tests on the paper's grid (slip 0.1–0.4 × load 5000/7000 N): steady
   sinkage, drawbar pull, torque; θf, θm, θr read directly from the rim contact forces and
   through the paper's image path (`diffterra.vision`) on the snapshots of the steady window.
4. Inversion: the paper's linear fit (eqs. 29–30 + plates) and the joint least-squares fit
   (`inverse.fit`), each with the direct and with the image angles.
5. Prediction at held-out conditions (fresh SPH runs not used in any fit): Bekker–Wong with
   each parameter set against SPH; relative drawbar-pull, torque and sinkage errors.
6. Report: `report.md` with plots, `results.json`, the observations as CSV (the format of
   `python -m diffterra.invert --data`).

SPH runs are cached on disk by their parameters (`--cache`, default
`diffterra.sph.default_cache_dir()`), so an interrupted or repeated calibration skips the runs
already done. SI units throughout (m, N, N·m, Pa); angles in degrees in files and tables.
"""

from ._cli import main as main
from ._pipeline import Calibration as Calibration
from ._pipeline import calibrate as calibrate
from ._pipeline import image_angles as image_angles
from ._pipeline import measured_scales as measured_scales
from ._pipeline import noise_floor as noise_floor
from ._plan import Plan as Plan
from ._plan import plan_for as plan_for
from ._report import write_outputs as write_outputs

__all__ = ["Calibration", "Plan", "calibrate", "image_angles", "main",
           "measured_scales", "noise_floor", "plan_for", "write_outputs"]
