"""Shared test cases: presets and the hard cases named in the model's contract."""

import dataclasses

import diffterra as dt
import diffterra.presets as P

W20 = P.paper_angles("clay-w20", 5000.0)


def preset_cases():
    """(id, wheel, soil, angles, load, slip) over the paper grid and published soils."""
    out = []
    for name in ("clay-w15", "clay-w20"):
        for load in P.PAPER_LOADS:
            for s in (0.1, 0.4):
                out.append((f"{name}-{load:g}N-s{s}", P.PAPER_WHEEL, P.soil(name),
                            P.paper_angles(name, load), load, s))
    for name in ("lete-sand", "dry-sand", "clayey-soil-thailand"):
        out.append((f"{name}-3000N-s0.3", P.PAPER_WHEEL, P.soil(name), W20, 3000.0, 0.3))
    return out


def hard_cases():
    """Hard but valid operating points: n < 1 and large n, slip 0 and 1, deep skid,
    θm = θr, θm = θf, tiny loads."""
    w, soil = P.PAPER_WHEEL, P.CLAY_W20
    rep = dataclasses.replace
    return [
        ("n0.2", w, rep(soil, n=0.2), W20, 5000.0, 0.2),
        ("n0.5", w, rep(soil, n=0.5), W20, 5000.0, 0.2),
        ("n1.6", w, rep(soil, n=1.6), W20, 5000.0, 0.2),
        ("slip0", w, soil, W20, 5000.0, 0.0),
        ("slip1", w, soil, W20, 5000.0, 1.0),
        ("skid-0.5", w, soil, W20, 5000.0, -0.5),
        ("skid-0.9", w, soil, W20, 5000.0, -0.9),
        # mild skid: the shear displacement changes sign inside the contact arc
        ("skid-0.057", w, soil, W20, 6458.7, -0.057),
        ("thm=thr", w, soil, dt.ContactAngles(0.0, 0.0, 0.0, 0.0), 5000.0, 0.2),
        ("thm=thf", w, soil, dt.ContactAngles(1.0, 0.0, -0.4, 0.0), 5000.0, 0.2),
        ("tiny-load", w, rep(soil, n=0.5), W20, 1e-3, 0.2),
        ("heavy", w, soil, dt.ContactAngles(0.378, 0.597, -0.46, 0.0), 30000.0, 0.4),
    ]
