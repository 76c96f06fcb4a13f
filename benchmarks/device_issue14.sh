#!/usr/bin/env bash
# One device call after staging (device_run.sh's header; Dask/Zarr wheels added): the CLI's
# default fit of one speed on CUDA (end to end), then device_cluster_fields.sh. Outputs in $OUT.
set -u -o pipefail
export PYTHONPATH=/tmp/site:$PWD WBWARP_DATA=$PWD/.dev/data PYTHONUNBUFFERED=1
d=.dev/data/ibagon2023/density1740_mass1200/2.08ms
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$OUT/gpu.txt"
TIMEFORMAT="fit: process wall %R s"
for i in ${FIT_RUNS:-1 2}; do
  { time timeout 120 python3 -m wbwarp.cli.main fit --initial $d/lap05.txt --target $d/lap80.txt@80 --device cuda \
      --quiet --out /tmp/fit208-$i; } 2>&1 | tee -a "$OUT/fit_cli_gpu.txt"
done
cp /tmp/fit208-*/fit.json "$OUT/fit_cli_gpu.json" 2>/dev/null
{ time timeout 120 python3 -m wbwarp.cli.main landscape --initial $d/lap05.txt --target $d/lap80.txt@80 --device cuda \
    --quiet --out "$OUT/landscape_2.08"; } 2>&1 | tee "$OUT/landscape_gpu.txt"
bash benchmarks/device_cluster_fields.sh
