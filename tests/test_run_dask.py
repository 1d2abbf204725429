"""``pantosweep run --executor dask``: the same tables as the local executor, bitwise
(wall_s aside), on a real dask.distributed LocalCluster of worker processes; resume;
retried tasks give one result; bad options exit 2.

The cases are tiny (5 spans, 1 m contact-wire elements, 2 ms steps, a 48 m window), so a
run costs about as much as the cluster's start-up.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")

from helpers import PANTOGRAPH_SAMPLE, assert_same_tables, write  # noqa: E402
from helpers import run_tables as tables  # noqa: E402
from sweep.cli.app import run  # noqa: E402
from sweep.io.parquet import read_provenance  # noqa: E402
from sweep.run.executor import DaskExecutor  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RECORD = (REPO / "data" / "synthetic_contact_wire_record.csv").as_posix()


def scenario(backend: str = "numpy", speeds=(260, 300)) -> str:
    return f"""
[catenary]
preset = "paper"
n_spans = 5                      # supports at 0, 50, 105, 153, 205, 250 m
[mesh]
contact_element_m = 1.0
[irregularity]
source = "record"
record = "{RECORD}"
[sweep]
speeds_kmh = {list(speeds)}
methods = ["ideal", "tcud", "rigid"]
[dynamics]
backend = "{backend}"
time_step_s = 0.002
[analysis]
window_m = [105, 153]
lead_m = 20
[output]
timeseries_decimation = 4
"""


@pytest.fixture(scope="module")
def cluster():
    """The address of a LocalCluster of 2 worker processes, one thread each."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as c:
        yield c.scheduler_address


def on_workers(address: str, fn) -> dict:
    """``fn()`` on every worker, through a client of its own (one client at a time in this
    process, as in a run: two clients of one process can trip over Dask's event loops)."""
    with distributed.Client(address) as client:
        return client.run(fn)


@pytest.fixture(scope="module")
def local_numpy(tmp_path_factory):
    """The numpy-backend scenario with the default (local, in-process) executor."""
    d = tmp_path_factory.mktemp("local")
    scn = write(d / "s.toml", scenario("numpy"))
    assert run(["run", str(scn), "--out", str(d / "out")]) == 0
    return scn, d / "out"


def test_dask_local_cluster_gives_the_local_tables(local_numpy, tmp_path):
    """--executor dask --workers 2 starts its own LocalCluster of 2 processes: every table
    (cases without wall_s, psd, comparison, time series) is bitwise the local executor's;
    run.json and the tables' provenance record the executor, the case ids do not change."""
    scn, local_out = local_numpy
    out = tmp_path / "out"
    assert run(["run", str(scn), "--out", str(out), "--executor", "dask", "--workers", "2"]) == 0
    assert_same_tables(out, local_out)
    inv = read_provenance(out / "cases.parquet")["invocations"][-1]
    assert inv["executor"] == "dask" and inv["scheduler"] == "LocalCluster" and inv["dask_workers"] == 2
    prov = read_provenance(out / "cases.parquet")
    assert prov["executor"] == "dask" and prov["workers"] == 2
    assert read_provenance(local_out / "cases.parquet")["executor"] == "local"
    assert not list(out.rglob(".tmp-*"))


def test_dask_scheduler_resume_computes_only_the_missing_cases(local_numpy, cluster, tmp_path, capsys):
    """On a running cluster (--scheduler ADDRESS) the batches run in its worker processes
    (they hold the static states they solved); the tables equal the local run's. Parts of
    two cases are deleted: --resume with the dask executor computes exactly those two,
    leaves the other parts untouched and rebuilds identical tables."""
    address = cluster
    scn, local_out = local_numpy
    out = tmp_path / "out"

    def n_states():
        from sweep.run import worker

        return len(worker._states)

    before = sum(on_workers(address, n_states).values())
    assert run(["run", str(scn), "--out", str(out), "--executor", "dask", "--scheduler", address]) == 0
    assert_same_tables(out, local_out)
    assert sum(on_workers(address, n_states).values()) > before  # the workers solved the geometries, not this process

    cases = pd.read_parquet(out / "cases.parquet")
    gone = list(cases["case_id"].iloc[[1, 4]])
    for cid in gone:
        for p in (out / "parts").glob(f"{cid}.*"):
            p.unlink()
    kept = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "parts").glob("*.case.parquet")}
    assert len(kept) == 4
    capsys.readouterr()
    assert run(["run", str(scn), "--out", str(out), "--resume", "--executor", "dask", "--scheduler", address]) == 0
    assert "2 computed now, 4 from earlier parts" in capsys.readouterr().out
    for name, stat in kept.items():
        p = out / "parts" / name
        assert (p.stat().st_ino, p.stat().st_mtime_ns) == stat, f"{name} was rewritten"
    assert_same_tables(out, local_out)
    assert len(pd.read_parquet(out / "cases.parquet")) == 6


def test_dask_taichi_backend_matches_local(cluster, tmp_path):
    """The taichi backend (CPU): the worker plugin initialised Taichi once in every worker
    process (on the thread that then runs its batches), and the tables are bitwise those
    of an in-process local run (other batch sizes: 2 workers split the cases)."""
    address = cluster
    scn = write(tmp_path / "t.toml", scenario("taichi"))
    local, dask_out = tmp_path / "local", tmp_path / "dask"
    assert run(["run", str(scn), "--out", str(local)]) == 0
    assert run(["run", str(scn), "--out", str(dask_out), "--executor", "dask", "--scheduler", address]) == 0
    assert_same_tables(dask_out, local)
    assert set(pd.read_parquet(dask_out / "cases.parquet")["backend"]) == {"taichi-cpu"}

    def runtime_state():
        from kernels import runtime
        from sweep.run import executor

        return runtime.current(), executor._setup_done, executor._setup_thread is not None

    assert set(on_workers(address, runtime_state).values()) == {("cpu", "pantosweep-taichi-cpu", True)}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_bad_dask_options_exit_2(tmp_path, capsys, monkeypatch):
    """An unreachable scheduler is an error naming --scheduler after --scheduler-timeout
    (nothing written); so are a malformed address, --scheduler without --executor dask,
    --workers with --scheduler, an unknown executor, a bad timeout, and --executor dask
    without dask.distributed installed."""
    scn = write(tmp_path / "s.toml", scenario("numpy", speeds=(260,)))
    out = tmp_path / "out"
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    assert run(["run", str(scn), "--out", str(out), "--executor", "dask", "--scheduler", addr,
                "--scheduler-timeout", "1"]) == 2
    assert time.perf_counter() - t0 < 10
    err = capsys.readouterr().err
    assert f"--scheduler = '{addr}': no Dask scheduler answered within 1 s" in err
    assert not out.exists()
    for extra, msg in [
        (["--executor", "dask", "--scheduler", "notanaddress"], "--scheduler = 'notanaddress': missing port"),
        (["--scheduler", "tcp://127.0.0.1:8786"], "a scheduler address needs --executor dask"),
        (["--executor", "dask", "--scheduler", "tcp://127.0.0.1:8786", "--workers", "2"],
         "--workers = 2: with --scheduler"),
        (["--executor", "spark"], "--executor = 'spark': expected 'local' or 'dask'"),
        (["--executor", "dask", "--scheduler-timeout", "0"], "--scheduler-timeout = 0: expected"),
    ]:
        assert run(["run", str(scn), "--out", str(out), *extra]) == 2, extra
        assert msg in capsys.readouterr().err, extra
        assert not out.exists()
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    assert run(["run", str(scn), "--out", str(out), "--executor", "dask"]) == 2
    assert "--executor dask needs dask.distributed" in capsys.readouterr().err
    assert not out.exists()


def test_a_retried_task_yields_one_result(cluster, tmp_path):
    """A worker process dies in the middle of a batch (the first attempt of batch 2):
    Dask reruns the task on a live worker and `map_batches` still yields every batch's
    result exactly once (the driver writes what it yields, so no case is written twice)."""
    address = cluster
    marker = tmp_path / "died-once"

    def fn(b):  # pickled by value (defined here), so the workers need not import this module
        if b == 2 and not os.path.exists(marker):
            with open(marker, "w") as f:
                f.write(str(os.getpid()))
            os._exit(1)
        return [b, os.getpid()]

    with DaskExecutor(address) as ex:
        assert ex.workers == 2
        results = list(ex.map_batches(fn, range(6)))
    assert marker.exists()
    assert sorted(r[0] for r in results) == list(range(6))
    pid_of_2 = next(r[1] for r in results if r[0] == 2)
    assert pid_of_2 not in (os.getpid(), int(marker.read_text()))  # rerun on another worker process


def test_a_parameter_study_on_dask_gives_the_local_tables(cluster, tmp_path):
    """A study (a grid of contact tensions crossed with a sample of the head's mass and the
    contact stiffness, which travel with each case) on a running cluster: bitwise the local
    executor's tables, the study's columns included."""
    study = """
[sweep.grid]
"catenary.contact_wire.tension_N" = [24000, 30000]
""" + PANTOGRAPH_SAMPLE.format(design="random", n=2, seed=3)
    scn = write(tmp_path / "s.toml", scenario("numpy", speeds=(260,)).replace('methods = ["ideal", "tcud", "rigid"]',
                                                                             'methods = ["tcud"]') + study)
    assert run(["run", str(scn), "--out", str(tmp_path / "local")]) == 0
    assert run(["run", str(scn), "--out", str(tmp_path / "dask"), "--executor", "dask", "--scheduler", cluster]) == 0
    assert_same_tables(tmp_path / "dask", tmp_path / "local")
    cases = pd.read_parquet(tmp_path / "dask" / "cases.parquet")
    assert len(cases) == 4 and cases["dynamics.contact_stiffness_N_m"].nunique() == 2
