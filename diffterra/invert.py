"""`python -m diffterra.invert`: soil-parameter inversion from the command line.

The joint least-squares inversion is not in this release yet. Until it lands, the command
solves the paper's operating grid (Table 3 clays, Table 4 angle sets, loads 5000/7000 N,
slips 0.1–0.4) with the forward Bekker–Wong model and prints it, so a fresh install shows the
model working end to end. Units: sinkage mm, angles degrees, forces N, torque N·m.
"""

from __future__ import annotations

import argparse
import json
import sys


def _grid():
    import numpy as np

    from . import presets, solve

    rows = []
    for name in ("clay-w15", "clay-w20"):
        for load in presets.PAPER_LOADS:
            angles = presets.paper_angles(name, load)
            slips = np.asarray(presets.PAPER_SLIPS)
            sol = solve(presets.PAPER_WHEEL, presets.soil(name), angles, load, slips)
            for k, s in enumerate(slips):
                rows.append({
                    "soil": name, "load_N": float(load), "slip": float(s),
                    "sinkage_m": float(sol.sinkage[k]),
                    "drawbar_pull_N": float(sol.drawbar_pull[k]),
                    "torque_Nm": float(sol.torque[k]),
                    "theta_f_deg": float(np.degrees(sol.theta_f[k])),
                    "theta_m_deg": float(np.degrees(sol.theta_m[k])),
                    "theta_r_deg": float(np.degrees(sol.theta_r[k])),
                    "converged": bool(sol.converged[k]),
                })
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m diffterra.invert",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true",
                        help="print the grid as JSON on stdout and nothing else")
    args = parser.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)  # the CLI computes in float64
    rows = _grid()
    if args.json:
        json.dump({"forward_grid": rows}, sys.stdout, indent=1)
        print()
        return 0
    print("diffterra: inversion not implemented in this release; forward Bekker–Wong model on "
          "the paper's operating grid (wheel r = 0.4154 m, b = 0.285 m; Table 3 soils, "
          "Table 4 angles)\n")
    head = (f"{'soil':9} {'W [N]':>6} {'slip':>5} {'z [mm]':>7} {'Fx [N]':>8} {'T [N·m]':>8} "
            f"{'θf [°]':>7} {'θm [°]':>7} {'θr [°]':>7}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['soil']:9} {r['load_N']:6.0f} {r['slip']:5.2f} {1e3 * r['sinkage_m']:7.2f} "
              f"{r['drawbar_pull_N']:8.1f} {r['torque_Nm']:8.1f} {r['theta_f_deg']:7.2f} "
              f"{r['theta_m_deg']:7.2f} {r['theta_r_deg']:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
