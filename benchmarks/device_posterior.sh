#!/usr/bin/env bash
# On the GPU machine: the posterior of L0 and b at one lab speed, then at all eight, with the
# per-speed table and figure. Outputs in $OUT. Installs the staged posterior wheels
# (benchmarks/stage_posterior.sh) into /tmp/site, each only if its module is not importable.
#
# One device call, after the Warp stage of stage_warp.sh, carry [".dev/posterior-wheels", ".dev/data"]:
#   bash benchmarks/device_posterior.sh
# SPEEDS (default all eight), ONE (default 2.08), POSTERIOR_ARGS (extra options of wbwarp posterior,
# e.g. "--max-steps 1000 --replicas 32"), FITS (a folder holding <speed>ms/fit.json from earlier
# fits; without it each speed is first fitted by the default `wbwarp fit`), ONE_S / ALL_S (time limits per
# speed, s: at the limit SIGINT ends a run, which keeps its chain so far; a device command may run
# 10 minutes, so split SPEEDS over calls and run
# `python -m wbwarp.report.posterior_speeds OUT DIR...` on the fetched folders when they do not fit one).
set -u -o pipefail
export PYTHONPATH=/tmp/site:$PWD WBWARP_DATA=$PWD/.dev/data PYTHONUNBUFFERED=1
mkdir -p /tmp/site
for w in .dev/posterior-wheels/*.whl; do
  mod=$(basename "$w" | cut -d- -f1 | tr "A-Z" "a-z")  # every wheel here imports under its own name
  python3 -c "import $mod" 2>/dev/null || python3 -m pip install -q --no-index --no-deps --target /tmp/site "$w"
done
python3 -c "import emcee, arviz, corner; print('emcee', emcee.__version__, 'arviz', arviz.__version__)" 2>&1 | tail -1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$OUT/gpu.txt"
data=.dev/data/ibagon2023/density1740_mass1200
posterior() {  # speed, time limit
  local s=$1 d=$data/$1ms start
  if [ -n "${FITS:-}" ] && [ -f "$FITS/${s}ms/fit.json" ]; then start=(--from-fit "$FITS/${s}ms")
  else
    timeout -s INT "$2" python3 -m wbwarp.cli.main fit --initial $d/lap05.txt --target $d/lap80.txt@80 --device cuda --quiet \
        --out /tmp/fit-$s > "$OUT/fit-$s.txt" 2>&1
    start=(--from-fit /tmp/fit-$s)
  fi
  # shellcheck disable=SC2086
  { time timeout -s INT "$2" python3 -m wbwarp.cli.main posterior --initial $d/lap05.txt --target $d/lap80.txt@80 \
      "${start[@]}" --device cuda --quiet --out "$OUT/posterior-$s" ${POSTERIOR_ARGS:-}; } 2>&1 \
      | tee "$OUT/log-posterior-$s.txt" | tail -3
}
TIMEFORMAT="process wall %R s"
posterior "${ONE:-2.08}" "${ONE_S:-150}"
for s in ${SPEEDS:-0.52 0.78 1.03 1.29 1.55 2.08 2.61 3.15}; do
  [ "$s" = "${ONE:-2.08}" ] || posterior "$s" "${ALL_S:-60}"
done
python3 -m wbwarp.report.posterior_speeds "$OUT/speeds" "$OUT"/posterior-*/ | tee "$OUT/posterior_speeds.txt"
