"""Cost of ``simulate --fields``: the same run without fields and with a field every N laps.

The time is the median over ``--repeat`` alternated runs of each of ``wall_s`` from ``run.json`` (stepping, the saved profiles, and for
the fields run every frame copied and written: the writer's queue is drained before the
clock stops). Also reported: the store's size on disk against the raw size of its
frames. Prints a table and writes JSON.

CPU (this machine)::

    PYTHONPATH=$PWD python benchmarks/fields_overhead.py --device cpu --nx 1024 --ny 1024 --steps 200 \\
        --every 10 --repeat 3 --json benchmarks/fields_cpu.json

GPU, 16384^2 float32 (1 GiB a frame; 300 laps keep the store within the machine's
disk; put --dir on the fastest local disk)::

    PYTHONPATH=$PWD python benchmarks/fields_overhead.py --device cuda --nx 16384 --ny 16384 --steps 300 \\
        --every 10 --dtype float32 --dir /tmp --json fields_gpu.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from wbwarp.cli.main import main as wbwarp


def run(argv: list[str], out: Path) -> dict:
    if wbwarp([*argv, "--out", str(out)]) != 0:
        raise SystemExit(f"simulate failed: {' '.join(argv)}")
    return json.loads((out / "run.json").read_text())


def size_on_disk(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--nx", type=int, default=2048)
    p.add_argument("--ny", type=int, default=2048)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--every", type=int, default=10)
    p.add_argument("--dtype", default="float64")
    p.add_argument("--repeat", type=int, default=1, help="runs of each, alternated; the median is reported")
    p.add_argument("--dir", type=Path, default=None, help="where the runs write (default: a temporary folder)")
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args()
    argv = ["simulate", "--device", args.device, "--nx", str(args.nx), "--ny", str(args.ny), "--steps",
            str(args.steps), "--dtype", args.dtype, "--save-every", str(args.steps), "--quiet"]
    base = Path(tempfile.mkdtemp(prefix="wbwarp-fields-bench-", dir=args.dir))
    plain_s, fields_s = [], []
    try:
        run([*argv, "--steps", "2"], base / "warm")  # Warp context and kernels
        for k in range(args.repeat):  # alternated, so a change of the machine's load hits both alike
            plain = run(argv, base / f"plain{k}")
            plain_s.append(plain["wall_s"])
            store = base / f"fields{k}.zarr"
            stored = run([*argv, "--fields", str(store), "--fields-every", str(args.every)], base / f"fields{k}")
            fields_s.append(stored["wall_s"])
            disk = size_on_disk(store)
            shutil.rmtree(store)
        frames = stored["fields"]["frames"]
        raw = frames * args.nx * args.ny * (4 if args.dtype == "float32" else 8)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    plain["wall_s"], stored["wall_s"] = float(np.median(plain_s)), float(np.median(fields_s))
    rows = [{"run": "no fields", "wall_s": plain["wall_s"], "wall_s_each": plain_s},
            {"run": f"fields every {args.every}", "wall_s": stored["wall_s"], "wall_s_each": fields_s, "frames": frames,
             "store_bytes": disk, "raw_bytes": raw, "chunks": stored["fields"]["chunks"]}]
    slowdown = stored["wall_s"] / plain["wall_s"]
    print(f"{args.ny} x {args.nx} {args.dtype}, {args.steps} laps on {plain['device']['name']}")
    print(f"{'run':>16} {'wall s':>8} {'laps/s':>8} {'slowdown':>8} {'frames':>6} {'store MB':>9} {'raw MB':>8} "
          f"{'ratio':>6}")
    for r in rows:
        extra = (f"{r['frames']:>6} {r['store_bytes'] / 1e6:>9.1f} {r['raw_bytes'] / 1e6:>8.1f} "
                 f"{r['raw_bytes'] / r['store_bytes']:>6.2f}" if "frames" in r else "")
        print(f"{r['run']:>16} {r['wall_s']:>8.2f} {args.steps / r['wall_s']:>8.2f} "
              f"{r['wall_s'] / plain['wall_s']:>7.2f}x {extra}")
    args.json.write_text(json.dumps({
        "command": " ".join([Path(sys.executable).name, *sys.argv]), "simulate": argv, "device": plain["device"],
        "cores": len(os.sched_getaffinity(0)), "load_average_1_5_15": os.getloadavg(), "slowdown": slowdown, "runs": rows,
    }, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
