"""``|rfft(z)|`` of a batch of profiles: numpy's pocketfft against pyFFTW planned three ways.

What the fit's objective computes per evaluation batch (:meth:`wbwarp.metrics.spectra.
SpectrumPlanner.rfft_magnitude`: copy into the plan's aligned input, execute, ``abs``),
for ``--rows`` profiles of ``--nx`` points (float64), timed as the best of 5 repeats of
``--reps`` calls after one warm-up call:

- ``numpy``: ``np.abs(np.fft.rfft(z, axis=-1))``;
- ``fftw ESTIMATE`` (what wbwarp uses: the same plan, so the same bits, in every process),
  ``fftw MEASURE`` and ``fftw PATIENT`` (planned by timing candidates: faster where it finds
  a better algorithm, but a plan, and so the rounding, may differ from process to process
  unless the wisdom is saved and loaded), each with every ``--threads`` count.

The planning time is reported too (MEASURE/PATIENT pay it once per shape and process
unless the wisdom is loaded; PATIENT takes minutes at nx = 4450). Each FFTW figure is
planned from empty wisdom (``pyfftw.forget_wisdom``), so no plan profits from another's.

Here (2 shared cores)::

    PYTHONPATH=$PWD python benchmarks/fft_planners.py --rows 10,1024 --threads 1 --json benchmarks/fft_cpu.json

A GPU host's CPU (16 cores)::

    PYTHONPATH=$PWD python benchmarks/fft_planners.py --rows 10,1024,8192 --threads 1,4,16 --patient \\
        --json benchmarks/fft_h100_host.json
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def best_ms(call, reps: int) -> float:
    call()
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            call()
        times.append((time.perf_counter() - t0) / reps)
    return min(times) * 1e3


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--nx", type=int, default=4450)
    p.add_argument("--rows", default="10,1024")
    p.add_argument("--threads", default="1")
    p.add_argument("--patient", action="store_true", help="also FFTW_PATIENT (minutes of planning)")
    p.add_argument("--json", required=True)
    args = p.parse_args()
    from wbwarp.metrics.spectra import pyfftw

    efforts = ["FFTW_ESTIMATE", "FFTW_MEASURE"] + (["FFTW_PATIENT"] if args.patient else [])
    rows_list = [int(r) for r in args.rows.split(",")]
    threads = [int(t) for t in args.threads.split(",")]
    results = []
    for rows in rows_list:
        z = np.random.default_rng(0).normal(size=(rows, args.nx))
        reps = max(1, 2000 // rows)
        numpy_ms = best_ms(lambda: np.abs(np.fft.rfft(z, axis=-1)), reps)
        results.append({"rows": rows, "method": "numpy", "threads": 1, "ms": numpy_ms, "plan_s": 0.0})
        for effort in efforts:
            for t in threads:
                pyfftw.forget_wisdom()
                src = pyfftw.empty_aligned((rows, args.nx), dtype=np.float64)
                dst = pyfftw.empty_aligned((rows, args.nx // 2 + 1), dtype=np.complex128)
                t0 = time.perf_counter()
                plan = pyfftw.FFTW(src, dst, axes=(-1,), flags=(effort,), threads=t)
                plan_s = time.perf_counter() - t0

                def run() -> np.ndarray:
                    plan.input_array[...] = z
                    plan.execute()
                    return np.abs(plan.output_array)

                np.testing.assert_allclose(run(), np.abs(np.fft.rfft(z, axis=-1)), rtol=1e-9, atol=1e-9)
                results.append({"rows": rows, "method": f"fftw {effort.removeprefix('FFTW_')}", "threads": t,
                                "ms": best_ms(run, reps), "plan_s": plan_s})
    report = {"nx": args.nx, "factors": _factors(args.nx), "cpu_cores": len(os.sched_getaffinity(0)),
              "results": results}
    print(f"|rfft| of float64 profiles, nx = {args.nx} = {' x '.join(map(str, report['factors']))}; "
          f"{report['cpu_cores']} cores")
    print(f"{'rows':>6} {'method':>15} {'threads':>7} {'ms':>9} {'vs numpy':>8} {'plan s':>7}")
    for r in results:
        base = next(x["ms"] for x in results if x["rows"] == r["rows"] and x["method"] == "numpy")
        print(f"{r['rows']:>6} {r['method']:>15} {r['threads']:>7} {r['ms']:>9.3f} {r['ms'] / base:>7.2f}x "
              f"{r['plan_s']:>7.2f}")
    with open(args.json, "w") as f:
        json.dump(report, f, indent=2)
        f.write("\n")
    return 0


def _factors(n: int) -> list[int]:
    out, d = [], 2
    while d * d <= n:
        while n % d == 0:
            out.append(d)
            n //= d
        d += 1
    return out + ([n] if n > 1 else [])


if __name__ == "__main__":
    raise SystemExit(main())
