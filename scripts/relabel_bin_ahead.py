"""Copy a 3D summaries CSV of `--ahead 0.62` runs to the default bin's label (`bin_ahead_m` =
`sph.WHEEL_BIN_AHEAD_RADII[3]` radii), after checking that at each row's settings the two bins
build the same scene (configuration, particle positions, metadata). How wheel3d_grid.csv and
wheel3d_heldout.csv got their relabelled rows:

    python scripts/relabel_bin_ahead.py benchmarks/results/wheel3d_ahead062_grid.csv \
        benchmarks/results/wheel3d_grid.csv
"""
import csv
import sys

import jax.numpy as jnp
import numpy as np

from diffterra import sph
from diffterra.sph import _scenes

src, dst = sys.argv[1:3]
rows = list(csv.DictReader(open(src)))
default = sph.WHEEL_BIN_AHEAD_RADII[3] * _scenes.WHEEL_RADIUS
seen = set()
for r in rows:
    assert abs(float(r["bin_ahead_m"]) - 0.62) < 1e-12, r["bin_ahead_m"]
    soil = r["soil"].split()[0]
    key = (soil, float(r["travel_m"]))
    if key not in seen:
        sp = sph.SPH_SOILS[soil]
        kw = dict(load=float(r["load_N"]), slip=float(r["slip"]), speed=float(r["speed_m_s"]),
                  spacing=float(r["spacing_m"]), travel=float(r["travel_m"]), symmetry=True,
                  mass_scale=float(r["mass_scale"]), cfl=float(r["cfl"]),
                  dtype=jnp.float32 if r["float32"] == "True" else jnp.float64)
        a = sph.wheel_test_3d(sp, ahead=0.62, **kw)
        b = sph.wheel_test_3d(sp, ahead=default, **kw)
        assert a.cfg == b.cfg and a.meta == b.meta, key
        assert np.array_equal(np.asarray(a.state.x), np.asarray(b.state.x)), key
        seen.add(key)
    r["bin_ahead_m"] = repr(default)
with open(dst, "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
print(f"{dst}: {len(rows)} rows, bin_ahead_m 0.62 -> {default!r}; same scene checked for "
      f"{sorted(seen)}")
