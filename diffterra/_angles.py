"""Contact angles in radians for results that store them in degrees (their CSV/JSON form)."""

from __future__ import annotations

import math


class RadianAngles:
    """Mixin for a result with `theta_f_deg`, `theta_m_deg`, `theta_r_deg` [°]: the same
    angles as `theta_f`, `theta_m`, `theta_r` [rad], as `diffterra.Solution` gives them."""

    @property
    def theta_f(self) -> float:
        """Entry angle θf [rad]."""
        return math.radians(self.theta_f_deg)

    @property
    def theta_m(self) -> float:
        """Angle of maximum stress θm [rad]."""
        return math.radians(self.theta_m_deg)

    @property
    def theta_r(self) -> float:
        """Exit angle θr [rad]."""
        return math.radians(self.theta_r_deg)
