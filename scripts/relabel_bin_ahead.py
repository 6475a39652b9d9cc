"""Copy a 3D summaries CSV of `--ahead 0.62` runs to the default bin's label (`bin_ahead_m` =
`sph.WHEEL_BIN_AHEAD_RADII[3]` radii), after checking that at each row's settings the two bins
build the same scene (configuration, particle positions, metadata). How wheel3d_grid.csv and
wheel3d_heldout.csv got their relabelled rows:

    python scripts/relabel_bin_ahead.py benchmarks/results/wheel3d_ahead062_grid.csv \
        benchmarks/results/wheel3d_grid.csv

With `--cache DIR`, the runs of those rows cached in DIR (the whole series and snapshots,
which the rim studies read) are copied under the default bin's cache key too, their
parameters relabelled the same way (the scene checked equal first, as for the CSV).
"""
import argparse
import csv
import json
import os

import jax.numpy as jnp
import numpy as np

from diffterra import sph
from diffterra.sph import _runs, _scenes

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("src", help="summaries CSV of --ahead 0.62 runs")
ap.add_argument("dst", help="CSV to write, the rows relabelled")
ap.add_argument("--cache", default=None,
                help="run cache directory: copy those rows' cached runs under the default "
                     "bin's key")
args = ap.parse_args()

rows = list(csv.DictReader(open(args.src)))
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
with open(args.dst, "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
print(f"{args.dst}: {len(rows)} rows, bin_ahead_m 0.62 -> {default!r}; same scene checked "
      f"for {sorted(seen)}")

if args.cache is not None:
    wanted = {(r["soil"].split()[0], float(r["load_N"]), float(r["slip"]), float(r["travel_m"]))
              for r in rows}
    copied = []
    for name in sorted(os.listdir(args.cache)):
        if not (name.startswith("wheel-") and name.endswith(".npz")):
            continue
        with np.load(os.path.join(args.cache, name)) as z:
            meta = json.loads(str(z["meta"]))
            p = meta["params"]
            if p.get("dim") != 3 or p.get("ahead") != 0.62 or (
                    p["soil"], p["load"], p["slip"], p["travel"]) not in wanted:
                continue
            arrays = {k: z[k] for k in z.files if k != "meta"}
        assert _runs._cache_path(args.cache, "wheel", p) == os.path.join(args.cache, name)
        meta["params"] = dict(p, ahead=float(default))
        dst = _runs._cache_path(args.cache, "wheel", meta["params"])
        if not os.path.exists(dst):
            _runs._write_npz(dst, meta, arrays)
            copied.append((p["soil"], p["load"], p["slip"], p["travel"]))
    print(f"{args.cache}: copied {len(copied)} cached runs under the default bin's key: "
          f"{copied}")
