"""Contact angles in degrees for results that store them in radians (SI, as
`diffterra.Solution` does): the `*_deg` forms their CSV/JSON files and printouts use."""

from __future__ import annotations

import math


class DegreeAngles:
    """Mixin for a result with `theta_f`, `theta_m`, `theta_r` [rad]: the same angles as
    `theta_f_deg`, `theta_m_deg`, `theta_r_deg` [°], the unit in the name."""

    @property
    def theta_f_deg(self) -> float:
        """Entry angle θf [°]."""
        return math.degrees(self.theta_f)

    @property
    def theta_m_deg(self) -> float:
        """Angle of maximum stress θm [°]."""
        return math.degrees(self.theta_m)

    @property
    def theta_r_deg(self) -> float:
        """Exit angle θr [°]."""
        return math.degrees(self.theta_r)
