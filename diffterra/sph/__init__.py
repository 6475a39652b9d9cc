"""Virtual test rig: elasto-plastic SPH for clay (Bui et al. 2008), 2D plane strain or 3D.

Scenes: `geostatic_bin`, `column_collapse`, `plate_test`, `wheel_test` (2D);
`geostatic_bin_3d`, `wheel_test_3d` (3D, half the bin against a symmetry plane); `run`
advances a scene frame by frame (`lax.scan` inside each frame) and raises `SPHError` on
blow-up.
Post-processing: `wheel_result` (steady state, rim contact stresses, contact angles),
`rim_stress_profile` / `contact_angles_from_rim` (from particle stresses). Runs as data,
cached on disk by their parameters: `wheel_run` (→ `WheelRun`: summary, series, snapshots,
images), `wheel_runs` (a sweep, batched by `run_batch`), `plate_run` (→ `PlateRun`: the
pressure–sinkage curve and its Bekker fit). SI units.
CLI: `python -m diffterra.sph wheel|plate|column`.
"""

from ._material import SPH_SOILS as SPH_SOILS
from ._material import SPHSoil as SPHSoil
from ._results import HEAP_GROWTH_LIMIT as HEAP_GROWTH_LIMIT
from ._results import PULL_TREND_LIMIT as PULL_TREND_LIMIT
from ._results import WheelResult as WheelResult
from ._results import contact_forces as contact_forces
from ._results import mean_profile as mean_profile
from ._results import mean_standard_error as mean_standard_error
from ._results import rim_contact_profile as rim_contact_profile
from ._results import rim_profile_from_forces as rim_profile_from_forces
from ._results import rut_and_bow_wave as rut_and_bow_wave
from ._results import rut_cross_section as rut_cross_section
from ._results import savgol as savgol
from ._results import soil_surface as soil_surface
from ._results import steady_state as steady_state
from ._results import steady_window as steady_window
from ._results import wheel_result as wheel_result
from ._results import wheel_series as wheel_series
from ._rim import RimProfile as RimProfile
from ._rim import contact_angles_from_rim as contact_angles_from_rim
from ._rim import rim_stress_profile as rim_stress_profile
from ._rollout import SPHError as SPHError
from ._rollout import run as run
from ._rollout import run_batch as run_batch
from ._runs import SOLVER_VERSION as SOLVER_VERSION
from ._runs import PlateRun as PlateRun
from ._runs import WheelRun as WheelRun
from ._runs import default_cache_dir as default_cache_dir
from ._runs import plate_run as plate_run
from ._runs import wheel_run as wheel_run
from ._runs import wheel_runs as wheel_runs
from ._scenes import WHEEL_BIN_AHEAD_RADII as WHEEL_BIN_AHEAD_RADII
from ._scenes import WHEEL_RUN_DEFAULTS as WHEEL_RUN_DEFAULTS
from ._scenes import WHEEL_TRAVEL_STEP as WHEEL_TRAVEL_STEP
from ._scenes import Scene as Scene
from ._scenes import SideWalls as SideWalls
from ._scenes import WheelRunDefaults as WheelRunDefaults
from ._scenes import capacities as capacities
from ._scenes import column_collapse as column_collapse
from ._scenes import geostatic_bin as geostatic_bin
from ._scenes import geostatic_bin_3d as geostatic_bin_3d
from ._scenes import mass_scaled as mass_scaled
from ._scenes import p_wave_speed as p_wave_speed
from ._scenes import plate_test as plate_test
from ._scenes import time_step as time_step
from ._scenes import wall_capacity as wall_capacity
from ._scenes import wheel_bin_breadth as wheel_bin_breadth
from ._scenes import wheel_bin_length as wheel_bin_length
from ._scenes import wheel_mass_scale as wheel_mass_scale
from ._scenes import wheel_run_settings as wheel_run_settings
from ._scenes import wheel_test as wheel_test
from ._scenes import wheel_test_3d as wheel_test_3d
from ._scenes import wheel_travels as wheel_travels
from ._solver import FLAGS as FLAGS
from ._solver import Body as Body
from ._solver import Config as Config
from ._solver import NoBody as NoBody
from ._solver import RigidWheel as RigidWheel
from ._solver import State as State
from ._solver import StripPlate as StripPlate
from ._solver import advance as advance
from ._solver import build_neighbours as build_neighbours
from ._solver import return_map as return_map
from ._solver import step as step

#: the public API (what `from ... import *` and the API reference take); internals such as
#: the neighbour search stay importable from their modules
__all__ = [
    "SPH_SOILS",
    "SPHSoil",
    "WheelResult",
    "contact_forces",
    "mean_profile",
    "mean_standard_error",
    "rim_contact_profile",
    "rim_profile_from_forces",
    "rut_and_bow_wave",
    "rut_cross_section",
    "savgol",
    "soil_surface",
    "steady_state",
    "PULL_TREND_LIMIT",
    "HEAP_GROWTH_LIMIT",
    "steady_window",
    "wheel_result",
    "wheel_series",
    "RimProfile",
    "contact_angles_from_rim",
    "rim_stress_profile",
    "SPHError",
    "run",
    "run_batch",
    "SOLVER_VERSION",
    "PlateRun",
    "WheelRun",
    "default_cache_dir",
    "plate_run",
    "wheel_run",
    "wheel_runs",
    "Scene",
    "SideWalls",
    "WHEEL_BIN_AHEAD_RADII",
    "WHEEL_RUN_DEFAULTS",
    "WHEEL_TRAVEL_STEP",
    "WheelRunDefaults",
    "column_collapse",
    "geostatic_bin",
    "mass_scaled",
    "p_wave_speed",
    "geostatic_bin_3d",
    "plate_test",
    "time_step",
    "wall_capacity",
    "wheel_bin_breadth",
    "wheel_bin_length",
    "wheel_mass_scale",
    "wheel_run_settings",
    "wheel_test",
    "wheel_test_3d",
    "wheel_travels",
    "Body",
    "Config",
    "NoBody",
    "RigidWheel",
    "State",
    "StripPlate",
    "advance",
    "step",
]

