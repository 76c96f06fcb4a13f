"""Scaling of ``--scheduler``: the same sweep (or landscape) without Dask and on clusters of 1, 2, ... workers.

Each cluster is a LocalCluster of single-threaded worker processes (on CUDA one per GPU,
pinned as ``--scheduler local`` pins them). A small study first warms every worker
(imports, Warp context, kernels), and one warms this process before the serial run, so
the timings are of the work, not of starting processes. Every run's result file is
checked to be byte-identical to the serial one. Every run uses the same ``--chunk`` when
it is given. ``CPU s`` adds the CPU time of this process and of the workers during the
run: on a machine shared with other work the wall times carry the other load, the CPU
seconds much less. The time is the sweep's ``wall_s`` (computing the chunks and writing
the rows; for a landscape the whole command), and ``end_to_end_s`` is the whole command.
Prints a table and writes JSON.

CPU (this machine)::

    PYTHONPATH=$PWD python benchmarks/cluster_scaling.py --device cpu --workers 1,2 --grid 8x4 --chunk 4 \\
        --json benchmarks/cluster_cpu.json

One GPU, a landscape of 1e6 members (1000 x 1000 in L0, b) scored against lap 80,
through Dask and without (the overhead); on a multi-GPU host add workers 2,4,8::

    PYTHONPATH=$PWD python benchmarks/cluster_scaling.py --study landscape --device cuda --workers 1 \\
        --lab .dev/data --grid 1000x1000 --json cluster_gpu.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

from wbwarp.cli.main import main as wbwarp


RESULT = {"sweep": "sweep.csv", "landscape": "landscape.npy"}
"""The file each study's runs must agree on, byte for byte."""


def study_argv(args: argparse.Namespace) -> list[str]:
    """The benchmarked study over L0 x b: a sweep (lab targets with ``--lab``), or a landscape."""
    n_l0, n_b = (int(v) for v in args.grid.split("x"))
    lab = []
    if args.lab:
        d = Path(args.lab) / "ibagon2023" / "density1740_mass1200" / "2.08ms"
        lab = ["--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--nx", str(args.nx)]
    if args.study == "landscape":
        if not lab:
            raise SystemExit("--study landscape needs --lab (it scores against the lab's lap 80)")
        argv = ["landscape", *lab, "--x", f"L0={-args.nx / 4:g}:{1.6 * args.nx:g}:{n_l0}", "--y", f"b=0:100:{n_b}"]
    else:
        argv = ["sweep", "--vary", f"L0=0:{args.nx}:{n_l0}", "--vary", f"b=0:80:{n_b}",
                *(lab or ["--nx", str(args.nx), "--ny", str(args.ny), "--steps", str(args.steps)])]
    argv += ["--device", args.device, "--quiet"]
    if args.chunk is not None:
        argv += ["--chunk", str(args.chunk)]
    return argv


def cpu_seconds() -> float:
    """CPU seconds (user + system) this process has used."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def timed(argv: list[str], out: Path, client=None) -> dict:
    """Run the sweep; its wall time, and the CPU seconds of this process and of the workers."""
    workers_before = sum(client.run(cpu_seconds).values()) if client is not None else 0.0
    cpu0, t0 = cpu_seconds(), time.perf_counter()
    if wbwarp([*argv, "--out", str(out)]) != 0:
        raise SystemExit(f"{argv[0]} failed: {' '.join(argv)}")
    total, cpu = time.perf_counter() - t0, cpu_seconds() - cpu0
    workers = sum(client.run(cpu_seconds).values()) - workers_before if client is not None else 0.0
    record = json.loads((out / f"{argv[0]}.json").read_text())
    wall = record["wall_s"] if argv[0] == "sweep" else total  # a landscape records no wall time of its own
    return {"wall_s": wall, "end_to_end_s": total, "cpu_s": cpu + workers, "members": record["members"],
            "chunk": record["chunk"], "device": record["device"]}


def on_cluster(workers: int, argv: list[str], warm: list[str], out: Path, cuda: bool) -> dict:
    import logging

    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)

    from wbwarp.studies.cluster import GpuPerWorker

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        if cuda:
            client.register_plugin(GpuPerWorker(workers))
        address = cluster.scheduler_address
        timed([*warm, "--scheduler", address], out.with_name(out.name + "-warm"))
        return timed([*argv, "--scheduler", address], out, client)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--study", choices=sorted(RESULT), default="sweep")
    p.add_argument("--device", default="cpu")
    p.add_argument("--workers", default="1,2", help="cluster sizes, e.g. 1,2,4")
    p.add_argument("--grid", default="8x8", help="members as L0 count x b count (default 8x8)")
    p.add_argument("--nx", type=int, default=2000)
    p.add_argument("--ny", type=int, default=16)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--chunk", type=int, default=None,
                   help="members per batch (task), the same for every run (default: the sweep's own choice)")
    p.add_argument("--lab", default=None, help="data folder (with ibagon2023/): score against lap 80 instead")
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args()
    os.environ["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])
    argv = study_argv(args)
    warm = [a if not a.startswith("L0=") else "L0=0:100:2" for a in argv]
    warm = [a if not a.startswith("b=") else "b=0:80:2" for a in warm]
    result = RESULT[args.study]
    cuda = args.device.startswith("cuda")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        timed(warm, Path(tmp) / "serial-warm")  # this process's imports, Warp context and kernels
        serial = timed(argv, Path(tmp) / "serial")
        reference = (Path(tmp) / "serial" / result).read_bytes()
        rows.append({"workers": 0, **serial})
        for n in (int(w) for w in args.workers.split(",")):
            out = Path(tmp) / f"dask{n}"
            r = on_cluster(n, argv, warm, out, cuda)
            r["identical"] = (out / result).read_bytes() == reference
            rows.append({"workers": n, **r})
    one = next((r["wall_s"] for r in rows if r["workers"] == 1), None)
    print(f"{'run':>14} {'members':>8} {'chunk':>6} {'wall s':>9} {'members/s':>10} {'vs serial':>9} "
          f"{'efficiency':>10} {'end-to-end s':>12} {'CPU s':>8} {'same bits':>9}")
    for r in rows:
        r["members_per_s"] = r["members"] / r["wall_s"]
        r["speedup_vs_serial"] = serial["wall_s"] / r["wall_s"]
        r["efficiency_vs_1_worker"] = one / (r["wall_s"] * r["workers"]) if r["workers"] and one else None
        name = "no Dask" if r["workers"] == 0 else f"{r['workers']} worker{'s' if r['workers'] > 1 else ''}"
        eff = "" if r["efficiency_vs_1_worker"] is None else f"{100 * r['efficiency_vs_1_worker']:.0f} %"
        print(f"{name:>14} {r['members']:>8} {r['chunk']:>6} {r['wall_s']:>9.2f} {r['members_per_s']:>10.1f} "
              f"{r['speedup_vs_serial']:>8.2f}x {eff:>10} {r['end_to_end_s']:>12.2f} {r['cpu_s']:>8.1f} "
              f"{str(r.get('identical', '')):>9}")
    args.json.write_text(json.dumps({
        "command": " ".join([Path(sys.executable).name, *sys.argv]), "study": argv, "device": args.device,
        "cpu": platform.processor() or platform.machine(), "cores": len(os.sched_getaffinity(0)), "load_average_1_5_15": os.getloadavg(), "runs": rows,
    }, indent=2) + "\n")
    return 0 if all(r.get("identical", True) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
