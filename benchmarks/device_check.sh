#!/bin/bash
# Issue 22's GPU targets in one call of the device tool (not run yet: no session has been lent
# a GPU). From the repository root on the device machine, whose image has JAX with CUDA:
#
#   run(command="bash benchmarks/device_check.sh", timeout_s=540)
#
# 1. the 3D step on the grid's wheel scene (dx 30 mm, float32; target ≥ 1e8 particle-steps/s),
# 2. one steady 3D wheel run, 20 % clay 7000 N / slip 0.4 at the grid's settings (CFL 0.3,
#    mass scaling × 8, 1.5 radii of soil ahead; target ≤ 30 s; the CPU's: 2.57e8 particle-steps,
#    609 s as run, benchmarks/results/wheel3d_w20_rerun.md),
# reports and the log under $OUT (copy them into benchmarks/results/ with the card's name).
set -o pipefail
export PYTHONPATH="$PWD" PYTHONUNBUFFERED=1 DIFFTERRA_COMPILATION_CACHE=0
OUT="${OUT:-/tmp/device_out}"
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$OUT/gpu.txt"
python3 -c "import jax; print(jax.__version__, jax.devices())" | tee -a "$OUT/gpu.txt"
timeout 240 python3 benchmarks/bench_sph3d.py --spacing 0.03 --steps 200 \
    --scenes "wheel 3D grid" --out "$OUT/sph3d_gpu.md" 2>&1 | tee "$OUT/log.txt"
timeout 240 python3 benchmarks/bench_wheel3d.py --conditions clay-w20:7000:0.4 --float32 \
    --max-travel 1.5 --cache /tmp/device_cache --out "$OUT/wheel3d_gpu.md" 2>&1 \
    | tr '\r' '\n' | grep -v '^wheel \[' | tee -a "$OUT/log.txt"
