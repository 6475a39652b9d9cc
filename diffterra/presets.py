"""Parameter presets: the paper's wheel and clays, and a few published soils (SI units).

Paper: Wang, Shen, Yang, Cao (2026), Machines 14(2):139.

- Table 3 prints kφ in N/m^(n+2) and kc in N/m^(n+1), but with those units no sinkage below the
  wheel radius carries a 5 kN load; the values agree with the reported contact angles only
  read as kN/m^(n+2) and kN/m^(n+1), so they are multiplied by 1000 here. c is in kPa
  (× 1000 → Pa), φ in degrees (→ rad), K in m.
- Table 4 gives the identified angle coefficients per moisture and load (b1 = 0).

Other soils: Wong, *Theory of Ground Vehicles* (Table of Bekker parameters after Wong 1989).
Their shear deformation modulus K is not in that table; the value used is an assumption stated
in the soil's entry.

One registry, `PRESETS`, names every soil once with the parameter sets diffterra has for it:
Bekker–Wong (`Soil`, for `solve` and the inversion) and the SPH rig's elasto-plastic set
(`sph.SPHSoil`, Drucker–Prager). `SOILS` and `sph.SPH_SOILS` are its two halves.
"""

from __future__ import annotations

import dataclasses
import math

from ._wheel_soil import ContactAngles, Soil, Wheel
from .sph._material import SPH_SOILS, SPHSoil
from .sph._scenes import WHEEL_RADIUS, WHEEL_WIDTH

#: Kenda Klever R/T KR601 LT285/70R17 as a rigid wheel: r = (17·0.0254 + 2·0.285·0.70)/2 m.
PAPER_WHEEL = Wheel(radius=WHEEL_RADIUS, width=WHEEL_WIDTH)

#: Paper Table 3, 15 % moisture (below the plastic limit).
CLAY_W15 = Soil(kc=-737e3, kphi=22693e3, n=1.25, c=10.9e3, phi=math.radians(13.0), K=0.012)
#: Paper Table 3, 20 % moisture (between plastic and liquid limit).
CLAY_W20 = Soil(kc=-51e3, kphi=1886.6e3, n=0.92, c=4.1e3, phi=math.radians(17.5), K=0.011)

#: Paper Table 4: identified contact-angle coefficients by (soil name, load in N).
PAPER_ANGLES = {
    ("clay-w15", 5000.0): ContactAngles(a0=0.425, a1=0.083, b0=-0.46, b1=0.0),
    ("clay-w15", 7000.0): ContactAngles(a0=0.338, a1=0.329, b0=-0.62, b1=0.0),
    ("clay-w20", 5000.0): ContactAngles(a0=0.397, a1=0.397, b0=-0.42, b1=0.0),
    ("clay-w20", 7000.0): ContactAngles(a0=0.378, a1=0.597, b0=-0.46, b1=0.0),
}

#: Wong's LETE sand: n 0.79, kc 102 kN/m^(n+1), kφ 5301 kN/m^(n+2), c 1.3 kPa, φ 31.1°.
#: K = 25 mm is an assumption (a common value for dry sand), not from the table.
LETE_SAND = Soil(kc=102e3, kphi=5301e3, n=0.79, c=1.3e3, phi=math.radians(31.1), K=0.025)
#: Wong's dry sand (Land Locomotion Lab.): n 1.1, kc 0.99, kφ 1528.43, c 1.04 kPa, φ 28°.
#: K = 25 mm assumed.
DRY_SAND = Soil(kc=0.99e3, kphi=1528.43e3, n=1.1, c=1.04e3, phi=math.radians(28.0), K=0.025)
#: Wong's clayey soil (Thailand, 38 % moisture): n 0.5, kc 13.19, kφ 692.15, c 4.14 kPa, φ 13°.
#: K = 10 mm assumed (clays shear-mobilise over shorter displacements than sands).
CLAYEY_SOIL_THAILAND = Soil(kc=13.19e3, kphi=692.15e3, n=0.5, c=4.14e3, phi=math.radians(13.0),
                            K=0.010)

SOILS = {
    "clay-w15": CLAY_W15,
    "clay-w20": CLAY_W20,
    "lete-sand": LETE_SAND,
    "dry-sand": DRY_SAND,
    "clayey-soil-thailand": CLAYEY_SOIL_THAILAND,
}

#: The paper's operating grid: slips, loads [N], moisture contents [%].
PAPER_SLIPS = (0.1, 0.2, 0.3, 0.4)
PAPER_LOADS = (5000.0, 7000.0)


@dataclasses.dataclass(frozen=True)
class SoilPreset:
    """A named soil and the parameter sets diffterra has for it (SI units): `bekker_wong`
    (`Soil`) and `sph` (`sph.SPHSoil`), either None where there is none; `source`: where the
    numbers come from. A name means one soil: where both sets exist they come from the same
    tests (the paper's Tables 2 and 3)."""

    name: str
    bekker_wong: Soil | None
    sph: SPHSoil | None
    source: str


_SOURCES = {
    "clay-w15": "paper Tables 2–3, 15 % moisture; SPH: the paper's Abaqus cone (eqs. 21–23) as "
                "plane-strain c, φ",
    "clay-w20": "paper Tables 2–3, 20 % moisture; SPH: the paper's Abaqus cone (eqs. 21–23) as "
                "plane-strain c, φ",
    "clay-w15-lab": "paper Tables 2–3, 15 % moisture, Table 3's c, φ unconverted (SPH only)",
    "clay-w20-lab": "paper Tables 2–3, 20 % moisture, Table 3's c, φ unconverted (SPH only)",
    "clay-w15-cap": "clay-w15 with an assumed compaction cap (SPH only; not the paper's soil)",
    "clay-w20-cap": "clay-w20 with an assumed compaction cap (SPH only; not the paper's soil)",
    "lete-sand": "Wong, Theory of Ground Vehicles: LETE sand (K assumed)",
    "dry-sand": "Wong, Theory of Ground Vehicles: dry sand, Land Locomotion Lab. (K assumed)",
    "clayey-soil-thailand": "Wong, Theory of Ground Vehicles: clayey soil, Thailand (K assumed)",
    "collapse-sand": "dry granular column of the SPH collapse validation (Bui et al. 2008; "
                     "SPH only)",
}

#: Every named soil, once (see `SoilPreset`).
PRESETS = {name: SoilPreset(name, SOILS.get(name), SPH_SOILS.get(name), _SOURCES[name])
           for name in dict.fromkeys([*SOILS, *SPH_SOILS])}


def preset(name: str) -> SoilPreset:
    """The soil named `name` with its parameter sets (see `PRESETS`)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown soil {name!r}; known: {', '.join(PRESETS)}") from None


def soil(name: str) -> Soil:
    """A soil preset by name (see `SOILS`)."""
    try:
        return SOILS[name]
    except KeyError:
        raise ValueError(f"unknown soil preset {name!r}; known: {', '.join(SOILS)}") from None


def paper_angles(name: str, load: float) -> ContactAngles:
    """Table 4 angle coefficients for a paper clay ('clay-w15' or 'clay-w20') at 5000/7000 N."""
    key = (name, float(load))
    if key not in PAPER_ANGLES:
        known = ", ".join(f"{n} @ {w:g} N" for n, w in PAPER_ANGLES)
        raise ValueError(f"no Table 4 angle set for {name!r} at {load!r} N; known: {known}")
    return PAPER_ANGLES[key]
