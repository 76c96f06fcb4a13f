#!/usr/bin/env bash
# One device call: CUDA test suite, then the benchmark ladder and fits. Writes to $OUT.
# Run after ../shared/tools/device-warp.sh's install (warp in /tmp/site); lab data in .dev/data.
set -u -o pipefail
export PYTHONPATH=/tmp/site:$PWD WBWARP_DATA=$PWD/.dev/data PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$OUT/gpu.txt"
WBWARP_TEST_DEVICE=cuda timeout "${TEST_S:-220}" python -m pytest -q -p no:cacheprovider \
    tests/test_kernels.py tests/test_properties.py tests/test_cuda.py tests/test_seed_reference.py 2>&1 | tee "$OUT/cuda_tests.txt" | tail -15
timeout "${BENCH_S:-300}" python -m wbwarp.cli.main bench --device cuda --seconds 0.25 --json "$OUT/bench_gpu.json" \
    --data .dev/data "$@" 2>&1 | tee "$OUT/bench_gpu.txt"
