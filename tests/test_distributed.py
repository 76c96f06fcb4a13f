"""``--scheduler``: studies on real Dask clusters give the serial results bit for bit.

One LocalCluster of 2 single-threaded worker processes serves most tests; one test
starts ``dask scheduler`` and two ``dask worker`` processes itself, kills a worker in
the middle of a sweep and still gets the serial table.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli import sweep as cli_sweep
from wbwarp.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["sweep", "--nx", "200", "--ny", "2", "--steps", "30", "--device", "cpu", "--quiet"]
DASK = Path(sys.executable).with_name("dask")


def _env() -> dict[str, str]:
    """This checkout first on the path of every child process (workers import wbwarp)."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """The address of a LocalCluster with 2 worker processes of one thread each."""
    distributed = pytest.importorskip("distributed")
    logging.getLogger("distributed").setLevel(logging.ERROR)  # pyswarms sends the root logger to ./report.log
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = _env()["PYTHONPATH"]
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address="127.0.0.1:0") as local:
            yield local.scheduler_address
    finally:
        if old is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = old


def _serial(argv: list[str], out: Path) -> bytes:
    assert main([*argv, "--out", str(out)]) == 0
    return (out / "sweep.csv").read_bytes()


def _builds(address: str) -> dict[str, dict[str, int]]:
    """Evaluators each worker of the cluster has built, by study."""
    from distributed import Client

    from wbwarp.studies import tasks

    with Client(address, set_as_default=False) as client:
        return client.run(lambda: dict(tasks.BUILT))


@pytest.mark.slow
def test_sweep_on_two_workers_equals_the_serial_sweep(cluster: str, tmp_path: Path) -> None:
    argv = [*SMALL, "--vary", "L0=10:40:6", "--vary", "b=1:5:3", "--vary-initial", "flat,random",
            "--noise-mm", "0.1"]
    serial = _serial(argv, tmp_path / "serial")
    before = _builds(cluster)
    assert main([*argv, "--out", str(tmp_path / "dask"), "--scheduler", cluster]) == 0
    assert (tmp_path / "dask" / "sweep.csv").read_bytes() == serial
    from distributed.client import _get_global_client

    assert _get_global_client() is None  # the run leaves dask's default client (and scheduler) as it was
    assert sorted(p.name for p in (tmp_path / "dask").iterdir()) == sorted(p.name for p in (tmp_path / "serial").iterdir())
    cluster_record = json.loads((tmp_path / "dask" / "sweep.json").read_text())["cluster"]
    assert cluster_record["workers"] == 2 and cluster_record["tasks"] == 8  # 36 members, 4 chunks a worker
    assert json.loads((tmp_path / "serial" / "sweep.json").read_text())["cluster"] is None
    new = [{k: v for k, v in b.items() if k not in before[w]} for w, b in _builds(cluster).items()]
    assert all(len(n) <= 1 and set(n.values()) <= {1} for n in new)  # one runner a worker for all its chunks
    assert 1 <= sum(v for n in new for v in n.values()) < cluster_record["tasks"]


@pytest.mark.slow
def test_costs_on_two_workers_equal_the_serial_costs(cluster: str, lab_dir: Path, tmp_path: Path) -> None:
    d = lab_dir / "2.08ms"
    argv = ["sweep", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--nx", "512",
            "--vary", "L0=100:400:4", "--vary", "b=20:50:2", "--device", "cpu", "--quiet"]
    serial = _serial(argv, tmp_path / "serial")
    assert main([*argv, "--out", str(tmp_path / "dask"), "--scheduler", cluster, "--chunk", "3"]) == 0
    assert (tmp_path / "dask" / "sweep.csv").read_bytes() == serial


class _InterruptAfter:
    """A progress bar that raises Ctrl-C when told of the third finished chunk."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.chunks = 0

    def update(self, n: int) -> None:
        self.chunks += n > 0
        if self.chunks == 3:
            raise KeyboardInterrupt

    def set_description(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


@pytest.mark.slow
def test_interrupted_distributed_sweep_resumes(cluster: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture) -> None:
    argv = [*SMALL, "--vary", "L0=10:40:8", "--vary", "b=1:5:2", "--chunk", "2"]
    serial = _serial(argv, tmp_path / "serial")
    out = tmp_path / "dask"
    with monkeypatch.context() as m:
        m.setattr(cli_sweep, "bar", _InterruptAfter)
        assert main([*argv, "--out", str(out), "--scheduler", cluster]) == 130
    assert "--resume" in capsys.readouterr().err
    kept = (out.with_name("dask.partial") / "sweep.csv").read_text().count("\n") - 1
    assert 0 <= kept < 16 and kept % 2 == 0
    assert main([*argv, "--out", str(out), "--scheduler", cluster, "--resume"]) == 0
    assert (out / "sweep.csv").read_bytes() == serial


@pytest.mark.parametrize("address", ["foo://nowhere", "not an address", "http://127.0.0.1:8786", "file:///tmp/x",
                                     "tcp://127.0.0.1", "tcp://127.0.0.1:99999", "tcp://h:1/path"])
def test_a_bad_scheduler_address_is_one_line_before_anything_is_made(address: str, tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture) -> None:
    argv = [*SMALL, "--vary", "L0=10:40:2", "--out", str(tmp_path / "s"), "--scheduler", address]
    t0 = time.monotonic()
    assert main(argv) == 2
    assert time.monotonic() - t0 < 5
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"wbwarp: error: --scheduler {address}: not a Dask scheduler address") and "\n" not in err
    assert list(tmp_path.iterdir()) == []


def test_a_failed_connect_is_one_line_within_seconds_and_leaves_nothing(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture) -> None:
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.monotonic()
    assert main([*SMALL, "--vary", "L0=10:40:2", "--out", str(tmp_path / "s"), "--scheduler", address]) == 2
    assert time.monotonic() - t0 < 15
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"wbwarp: error: --scheduler {address}: cannot reach a Dask scheduler there") and "\n" not in err
    assert list(tmp_path.iterdir()) == []  # no s/, no s.partial/


def test_scheduler_file_and_config_errors_are_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture) -> None:
    import dask.config

    argv = [*SMALL, "--vary", "L0=10:40:2", "--out", str(tmp_path / "s")]
    (tmp_path / "bad.json").write_text('{"address": 3}')
    cases = {("--scheduler-file", str(tmp_path / "none.json")): "no such file",
             ("--scheduler-file", str(tmp_path / "bad.json")): "names no scheduler address"}
    for (option, value), said in cases.items():
        assert main([*argv, option, value]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"{option} {value}: {said}" in err
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    with dask.config.set({"scheduler-address": None, "scheduler-file": None}):
        assert main([*argv, "--scheduler", "config"]) == 2
        assert "--scheduler config: Dask's configuration names no scheduler" in capsys.readouterr().err
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "ftp://x:1")
    dask.config.refresh()
    try:
        assert main([*argv, "--scheduler", "config"]) == 2
        assert "--scheduler config: scheduler-address ftp://x:1: not a Dask scheduler address" in capsys.readouterr().err
    finally:
        monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
        dask.config.refresh()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


@pytest.mark.slow
def test_scheduler_file_and_dask_config_reach_the_cluster(cluster: str, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    import dask.config

    argv = [*SMALL, "--vary", "L0=10:40:4", "--vary", "b=1:5:2"]
    serial = _serial(argv, tmp_path / "serial")
    (tmp_path / "scheduler.json").write_text(json.dumps({"type": "Scheduler", "address": cluster}))
    assert main([*argv, "--out", str(tmp_path / "file"), "--scheduler-file", str(tmp_path / "scheduler.json")]) == 0
    assert (tmp_path / "file" / "sweep.csv").read_bytes() == serial
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", cluster)
    dask.config.refresh()
    try:
        assert main([*argv, "--out", str(tmp_path / "env"), "--scheduler", "config"]) == 0
    finally:
        monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
        dask.config.refresh()
    assert (tmp_path / "env" / "sweep.csv").read_bytes() == serial
    record = json.loads((tmp_path / "env" / "sweep.json").read_text())
    assert record["cluster"]["scheduler"] == cluster and record["cluster"]["workers_lost"] == 0
    assert {"dask", "distributed"} <= set(record["versions"])
    assert "dask" not in json.loads((tmp_path / "serial" / "sweep.json").read_text())["versions"]


def test_without_scheduler_dask_is_not_imported(tmp_path: Path) -> None:
    code = ("import sys; from wbwarp.cli.main import main; "
            f"assert main({[*SMALL, '--vary', 'L0=10:40:2', '--out', str(tmp_path / 's')]!r}) == 0; "
            "loaded = sorted(m for m in ('dask', 'distributed', 'zarr', 'xarray') if m in sys.modules); "
            "print('loaded:', loaded)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=120)
    assert done.returncode == 0, done.stderr
    assert "loaded: []" in done.stdout


# --- a cluster started from the command line ------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args: list[str], log: Path) -> subprocess.Popen:
    """A process in its own session (so it and its children can be killed together)."""
    return subprocess.Popen(args, stdout=log.open("w"), stderr=subprocess.STDOUT, env=_env(), start_new_session=True)


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def _wait_for_workers(address: str, count: int, timeout_s: float) -> None:
    from distributed import Client

    with Client(address, timeout=timeout_s, set_as_default=False) as client:
        client.wait_for_workers(count, timeout=timeout_s)


def _cli_cluster(tmp_path: Path, names: tuple[str, ...]) -> tuple[str, list[subprocess.Popen]]:
    """``dask scheduler`` and one ``dask worker`` (with its nanny) per name, all joined."""
    if not DASK.is_file():
        pytest.skip(f"no dask command beside {sys.executable}")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                    tmp_path / "scheduler.log")]
    procs += [_add_worker(address, name, tmp_path) for name in names]
    _wait_for_workers(address, len(names), timeout_s=60)
    return address, procs


def _add_worker(address: str, name: str, tmp_path: Path) -> subprocess.Popen:
    return _start([str(DASK), "worker", address, "--name", name, "--nthreads", "1", "--host", "127.0.0.1",
                   "--no-dashboard"], tmp_path / f"worker-{name}.log")


def _sweep_process(argv: list[str], out: Path, address: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "wbwarp.cli.main", *argv, "--out", str(out), "--scheduler", address],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
                            start_new_session=True)


def _wait_for_a_row(rows: Path, sweep: subprocess.Popen) -> None:
    deadline = time.monotonic() + 90
    while not (rows.is_file() and rows.read_text().count("\n") > 1):  # the first chunk is in
        assert sweep.poll() is None and time.monotonic() < deadline, "the sweep ended or stalled before a row"
        time.sleep(0.05)


KILL_ARGV = ["sweep", "--nx", "1000", "--ny", "8", "--steps", "1500", "--device", "cpu", "--quiet",
             "--vary", "L0=10:40:20", "--vary", "b=2:6:4", "--chunk", "2"]
"""80 members in 40 chunks of about 1.2 s each: enough that the workers are still busy when the
first row is in, even when the client is slowed by a loaded machine, or the first chunk's worker
starts late (rows are kept in member order: with 600 laps, once in a full run, every chunk was
done by the time the first row was seen and the workers killed, and the sweep ended with 0)."""


@pytest.mark.slow
def test_killed_worker_loses_nothing(tmp_path: Path) -> None:
    """``dask scheduler`` + 2 ``dask worker``: one is killed mid-sweep (nanny too), the table is the
    serial one and the record counts the lost worker."""
    pytest.importorskip("distributed")
    address, procs = _cli_cluster(tmp_path, ("a", "b"))
    try:
        sweep = _sweep_process(KILL_ARGV, tmp_path / "dask", address)
        procs.append(sweep)
        rows = tmp_path / "dask.partial" / "sweep.csv"
        _wait_for_a_row(rows, sweep)
        assert procs[1].poll() is None
        _kill(procs[1])
        out, err = sweep.communicate(timeout=180)
        assert sweep.returncode == 0, f"exit {sweep.returncode}: {err[-3000:]}"
        assert rows.parent.exists() is False
        serial = _serial(KILL_ARGV, tmp_path / "serial")
        assert (tmp_path / "dask" / "sweep.csv").read_bytes() == serial
        cluster_record = json.loads((tmp_path / "dask" / "sweep.json").read_text())["cluster"]
        assert (cluster_record["workers"], cluster_record["workers_seen"], cluster_record["workers_lost"]) == (2, 2, 1)
    finally:
        for proc in reversed(procs):
            _kill(proc)


@pytest.mark.slow
def test_every_worker_killed_is_one_line_and_exit_2_then_resume_gives_the_serial_table(tmp_path: Path) -> None:
    """Both workers and their nannies SIGKILLed mid-sweep: one line naming --resume, exit 2, the
    finished rows kept; --resume on the same scheduler with a new worker ends with the serial bytes."""
    pytest.importorskip("distributed")
    address, procs = _cli_cluster(tmp_path, ("a", "b"))
    try:
        sweep = _sweep_process(KILL_ARGV, tmp_path / "dask", address)
        procs.append(sweep)
        rows = tmp_path / "dask.partial" / "sweep.csv"
        _wait_for_a_row(rows, sweep)
        _kill(procs[1])
        _kill(procs[2])
        out, err = sweep.communicate(timeout=300)  # the loss is noticed within seconds; a loaded machine is slow
        said = [line for line in err.splitlines() if line.strip() and not line.startswith("Warp ")]
        assert sweep.returncode == 2, err[-3000:]
        assert len(said) == 1 and said[0].startswith(f"wbwarp: error: --scheduler {address}: every Dask worker was "
                                                     "lost"), err[-3000:]
        assert "--resume" in said[0] and "Traceback" not in err
        kept = rows.read_text().count("\n") - 1
        assert 1 <= kept < 80
        procs.append(_add_worker(address, "c", tmp_path))
        _wait_for_workers(address, 1, timeout_s=60)
        assert main([*KILL_ARGV, "--out", str(tmp_path / "dask"), "--scheduler", address, "--resume"]) == 0
        serial = _serial(KILL_ARGV, tmp_path / "serial")
        assert (tmp_path / "dask" / "sweep.csv").read_bytes() == serial
        record = json.loads((tmp_path / "dask" / "sweep.json").read_text())
        assert record["sessions"] == 2 and record["cluster"]["workers_lost"] == 0
    finally:
        for proc in reversed(procs):
            _kill(proc)


@pytest.mark.slow
def test_speeds_on_a_local_cluster_equal_the_serial_study(lab_dir: Path, tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """``--scheduler local``: a cluster of one worker per core (2 here) started and closed by the command."""
    import tempfile

    monkeypatch.setenv("PYTHONPATH", _env()["PYTHONPATH"])
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    argv = ["speeds", "--replicas", "1", str(lab_dir), "--speeds", "1.03,1.29,2.08", "--method", "pso", "--particles", "3", "--iters", "3",
            "--nx", "600", "--device", "cpu", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "serial")]) == 0
    assert main([*argv, "--out", str(tmp_path / "dask"), "--scheduler", "local"]) == 0
    assert (tmp_path / "dask" / "speeds.csv").read_bytes() == (tmp_path / "serial" / "speeds.csv").read_bytes()
    record = json.loads((tmp_path / "dask" / "speeds.json").read_text())
    assert record["method"] == "pso" and record["cluster"]["scheduler"] == "local"
    assert record["cluster"]["workers"] >= 1 and record["cluster"]["workers_lost"] == 0
    assert list(scratch.iterdir()) == []  # no dask-scratch-space left in $TMPDIR


def test_worker_device_pins_gpu_studies_only(monkeypatch: pytest.MonkeyPatch) -> None:
    from wbwarp.studies import tasks

    monkeypatch.setattr(tasks, "WORKER_GPU", None)
    assert [tasks.worker_device(d) for d in ("cpu", "auto", "cuda", "cuda:3")] == ["cpu", "auto", "cuda:0", "cuda:0"]
    monkeypatch.setattr(tasks, "WORKER_GPU", 2)
    assert [tasks.worker_device(d) for d in ("cpu", "auto", "cuda", "cuda:0")] == ["cpu", "cuda:2", "cuda:2", "cuda:2"]


@pytest.mark.slow
def test_landscape_on_two_workers_equals_the_serial_landscape(cluster: str, lab_dir: Path, tmp_path: Path) -> None:
    d = lab_dir / "2.08ms"
    argv = ["landscape", "--replicas", "1", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--nx", "512",
            "--x", "L0=-100:700:9", "--y", "b=0:60:4", "--chunk", "5", "--device", "cpu", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "serial")]) == 0
    assert main([*argv, "--out", str(tmp_path / "dask"), "--scheduler", cluster]) == 0
    serial = np.load(tmp_path / "serial" / "landscape.npy")
    assert serial.shape == (9, 4) and np.isfinite(serial).all()
    assert (tmp_path / "dask" / "landscape.npy").read_bytes() == (tmp_path / "serial" / "landscape.npy").read_bytes()
    assert (tmp_path / "dask" / "basins.csv").read_bytes() == (tmp_path / "serial" / "basins.csv").read_bytes()


def test_speeds_global_method_refuses_a_scheduler(lab_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    argv = ["speeds", "--replicas", "1", str(lab_dir), "--speeds", "1.03", "--nx", "600", "--device", "cpu", "--quiet",
            "--scheduler", "local", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--scheduler: runs the lockstep swarms of --method pso" in err and err.count("\n") == 1


def test_a_cluster_failure_names_the_scheduler_and_what_became_of_the_work(cluster: str) -> None:
    from wbwarp.cli.landscape import LOST
    from wbwarp.cli.scheduler import cluster as reach
    from wbwarp.errors import ClusterError

    with pytest.raises(ClusterError) as err:
        with reach(cluster, LOST) as client:
            assert client is not None and client.scheduler_info()["address"]
            raise ClusterError("every Dask worker was lost")
    assert str(err.value) == f"--scheduler {cluster}: every Dask worker was lost; {LOST}"
    with pytest.raises(ClusterError, match="^every Dask worker was lost$"):  # without lost: as raised (sweep's own)
        with reach(cluster):
            raise ClusterError("every Dask worker was lost")
