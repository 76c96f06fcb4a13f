#!/usr/bin/env bash
# One device call: the Dask overhead on one GPU (a 1e6-member landscape of L0 x b scored against
# lap 80, through `--scheduler` and without), multi-GPU scaling when the kind has several GPUs,
# and the cost of `simulate --fields` on a 16384^2 float32 run. Writes tables and JSON to $OUT.
#
# Staging as for device_run.sh (../shared/tools/device-warp.sh), with the Dask and Zarr wheels
# added, e.g. DEVICE_WHEELS="pyswarms pyfftw dask distributed zarr xarray numcodecs donfig crc32c
# cloudpickle toolz partd locket fsspec tornado msgpack psutil sortedcontainers tblib zict click pyyaml
# pandas" (whatever the image lacks: `python -c "import dask, distributed, zarr, xarray"` tells).
# Lab data in .dev/data. Sizes can be lowered with GRID (default 1000x1000), STEPS_FIELDS (300).
set -u -o pipefail
export PYTHONPATH=/tmp/site:$PWD WBWARP_DATA=$PWD/.dev/data PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$OUT/gpu.txt"
gpus=$(nvidia-smi -L | wc -l)
workers=1
[ "$gpus" -ge 2 ] && workers=1,2
[ "$gpus" -ge 4 ] && workers=1,2,4
[ "$gpus" -ge 8 ] && workers=1,2,4,8
timeout "${CLUSTER_S:-420}" python benchmarks/cluster_scaling.py --study landscape --device cuda --workers "$workers" --lab .dev/data \
    --grid "${GRID:-1000x1000}" --chunk "${CHUNK:-8192}" --json "$OUT/cluster_gpu.json" 2>&1 | grep -v ' - distributed\.' | tee "$OUT/cluster_gpu.txt"
timeout "${FIELDS_S:-420}" python benchmarks/fields_overhead.py --device cuda --nx 16384 --ny 16384 \
    --steps "${STEPS_FIELDS:-300}" --every 10 --dtype float32 --repeat "${REPEAT:-1}" --dir /tmp --json "$OUT/fields_gpu.json" 2>&1 \
    | tee "$OUT/fields_gpu.txt"
