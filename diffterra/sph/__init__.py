"""SPH virtual test rig (issue in progress): for now the rim post-processing shared with the
image-based angle path. Physical units SI (m, Pa, N)."""

from ._rim import RimProfile as RimProfile
from ._rim import contact_angles_from_rim as contact_angles_from_rim
from ._rim import rim_stress_profile as rim_stress_profile
