"""diffterra: differentiable terramechanics in JAX.

The public API is this file. SI units everywhere (m, N, Pa, rad); see the README.
"""

from ._errors import DiffterraError as DiffterraError
from ._kinematics import slip_ratio as slip_ratio
from ._quadrature import DEFAULT_QUADRATURE as DEFAULT_QUADRATURE
from ._quadrature import FAST_QUADRATURE as FAST_QUADRATURE
from ._quadrature import FLOAT32_QUADRATURE as FLOAT32_QUADRATURE
from ._quadrature import Quadrature as Quadrature
from ._sinkage import SinkageError as SinkageError
from ._sinkage import Solution as Solution
from ._sinkage import load_capacity as load_capacity
from ._sinkage import solve as solve
from ._sinkage import static_sinkage as static_sinkage
from ._status import Status as Status
from ._sweep import sweep as sweep
from ._traction import SlipError as SlipError
from ._traction import SlipResult as SlipResult
from ._traction import best_efficiency_slip as best_efficiency_slip
from ._traction import max_drawbar_pull_slip as max_drawbar_pull_slip
from ._traction import slip_for_drawbar_pull as slip_for_drawbar_pull
from ._traction import tractive_efficiency as tractive_efficiency
from ._wheel_soil import ContactAngles as ContactAngles
from ._wheel_soil import Forces as Forces
from ._wheel_soil import Soil as Soil
from ._wheel_soil import Wheel as Wheel
from ._wheel_soil import contact_stresses as contact_stresses
from ._wheel_soil import entry_angle as entry_angle
from ._wheel_soil import forces as forces

#: the public API (what `from ... import *` and the API reference take)
__all__ = [
    "Status",
    "DiffterraError",
    "slip_ratio",
    "DEFAULT_QUADRATURE",
    "FAST_QUADRATURE",
    "FLOAT32_QUADRATURE",
    "Quadrature",
    "SinkageError",
    "SlipError",
    "Solution",
    "load_capacity",
    "solve",
    "static_sinkage",
    "sweep",
    "SlipResult",
    "best_efficiency_slip",
    "max_drawbar_pull_slip",
    "slip_for_drawbar_pull",
    "tractive_efficiency",
    "ContactAngles",
    "Forces",
    "Soil",
    "Wheel",
    "contact_stresses",
    "entry_angle",
    "forces",
]


__version__ = "0.1.0"
