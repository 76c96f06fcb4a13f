#!/usr/bin/env bash
# The whole GPU campaign in one device call: CUDA test suite (kernels, properties,
# CPU/CUDA agreement, slope term, device spectra vs pyFFTW, thesis reproduction, track
# kernel), one `wbwarp bench` run with every figure of issues 12 and 21 (the fit
# workload on both kernels, track block sizes, shared-memory bound), then the wp.tile_fft probe for
# nx = 4450. Writes gpu.txt, cuda_tests.txt, tile_fft_probe.txt, bench_gpu.json and
# bench_gpu.txt to $OUT.
#
# From the project root here (worktree or checkout):
#   cp -r ../shared/data .dev/data              # lab data, git-ignored, never committed
#   bash benchmarks/stage_warp.sh               # warp-lang wheel in three parts, .dev/warp-{a,b,c}
# then three device calls, back to back:
#   1. carry [".dev/warp-a"]:               mkdir -p /tmp/wstage && cp .dev/warp-a/* /tmp/wstage/
#   2. carry [".dev/warp-b"]:               cp .dev/warp-b/* /tmp/wstage/
#   3. carry [".dev/warp-c", ".dev/data"]:  bash .dev/warp-c/install.sh && bash benchmarks/device_run.sh
# Extra arguments go to `wbwarp bench`. TEST_S, PROBE_S and BENCH_S bound each part (s);
# TESTS and BENCH_ARGS replace the test files and the bench options (a shorter campaign). A part that
# runs out of time gets a Ctrl-C (SIGINT): pytest prints what ran, bench keeps the rows it measured.
set -u -o pipefail
export PYTHONPATH=/tmp/site:$PWD WBWARP_DATA=$PWD/.dev/data PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$OUT/gpu.txt"
tests=${TESTS:-"tests/test_kernels.py tests/test_properties.py tests/test_cuda.py tests/test_seed_reference.py
    tests/test_slope.py tests/test_device_spectra.py tests/test_track.py"}
# shellcheck disable=SC2086
WBWARP_TEST_DEVICE=cuda timeout -s INT -k 20 "${TEST_S:-290}" python3 -m pytest -q -p no:cacheprovider $tests 2>&1 \
    | tee "$OUT/cuda_tests.txt" | tail -15
# shellcheck disable=SC2086
timeout -s INT -k 20 "${BENCH_S:-250}" python3 -m wbwarp.cli.main bench --device cuda --seconds 0.2 \
    ${BENCH_ARGS:---breakdown --schemes cellbedform --landings nearest,linear} --json "$OUT/bench_gpu.json" \
    --data .dev/data "$@" 2>&1 | tee "$OUT/bench_gpu.txt"
timeout "${PROBE_S:-40}" python3 benchmarks/tile_fft_probe.py cuda:0 2>&1 | grep '^tile_fft' | tee "$OUT/tile_fft_probe.txt"
