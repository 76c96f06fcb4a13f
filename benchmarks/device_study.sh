#!/usr/bin/env bash
# Second device call (after device_run.sh, on the same warm machine): the seed study of the
# global fit on CUDA (issue 11: the fine landscape, then refinements), then the Dask overhead
# and the 16384^2 fields cost (device_cluster_fields.sh). Writes JSON and tables to $OUT.
#   FIT_S, SPEEDS, REFINE bound and choose the fit part; the rest as device_cluster_fields.sh.
set -u -o pipefail
export PYTHONPATH=/tmp/site:$PWD WBWARP_DATA=$PWD/.dev/data PYTHONUNBUFFERED=1
timeout "${FIT_S:-240}" python3 benchmarks/fit_seeds.py --lab .dev/data/ibagon2023/density1740_mass1200 \
    --device cuda --seeds 0,1,2 ${SPEEDS:+--speeds "$SPEEDS"} --refine "${REFINE:-4x12x40,8x32x60}" \
    --json "$OUT/fit_seeds_gpu.json" 2>&1 | tee "$OUT/fit_seeds_gpu.txt"
bash benchmarks/device_cluster_fields.sh
