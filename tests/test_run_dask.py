"""``pantosweep run --executor dask``: the same tables as the local executor, bitwise
(wall_s aside), on a real dask.distributed LocalCluster of worker processes; resume;
retried tasks give one result; bad options exit 2; a worker SIGKILLed in the middle of a
run (its batch rerun by Dask; or, once Dask gives up on the batch, exit 1 and --resume).

The cases are tiny (5 spans, 1 m contact-wire elements, 2 ms steps, a 48 m window), so a
run costs about as much as the cluster's start-up.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")

from helpers import PANTOGRAPH_SAMPLE, SPEEDS, assert_same_tables, tiny_scenario, write  # noqa: E402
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


# --- a worker lost in the middle of a run -----------------------------------------------------

def _killer_plugin(parts: Path, marks: Path):
    """A worker plugin by which one worker process of the cluster SIGKILLs itself, once (the
    first to create the marker file ``marks/killed``), while it runs a batch and ``parts``
    already holds a finished case: the kill lands in the middle of a batch and of the run.
    Before it dies the worker records its pid, the batch's task key and the
    ``(inode, mtime)`` of every part then in ``parts`` (``marks/killed``); every batch start
    is logged to ``marks/starts`` as ``pid key``. Defined in a function, so it is pickled by
    value (the workers need not import this module); the nanny's replacement worker gets it
    too, and finds the marker taken."""
    from distributed import WorkerPlugin

    class KillOnce(WorkerPlugin):
        name = "pantosweep-test-kill-once"

        def __init__(self, parts: str, marks: str):
            self.parts, self.marks = parts, marks
            self.executing = None

        def setup(self, worker) -> None:  # noqa: ANN001
            import threading

            threading.Thread(target=self._watch, name="kill-once", daemon=True).start()

        def transition(self, key, start, finish, **kwargs) -> None:  # noqa: ANN001
            if finish == "executing":
                with open(os.path.join(self.marks, "starts"), "a") as f:
                    f.write(f"{os.getpid()} {key}\n")
                self.executing = key
            elif start == "executing":
                self.executing = None

        def _watch(self) -> None:
            while True:
                time.sleep(0.01)
                key = self.executing
                if key is None or not any(n.endswith(".case.parquet") for n in _names(self.parts)):
                    continue
                try:
                    fd = os.open(os.path.join(self.marks, "killed"), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                except FileExistsError:
                    return  # another worker (or this one's predecessor) was killed
                stats = {}
                for n in _names(self.parts):
                    with contextlib.suppress(FileNotFoundError):
                        st = os.stat(os.path.join(self.parts, n))
                        stats[n] = [st.st_ino, st.st_mtime_ns]
                os.write(fd, json.dumps({"pid": os.getpid(), "key": str(key), "parts": stats}).encode())
                os.close(fd)
                os.kill(os.getpid(), signal.SIGKILL)

    def _names(d: str) -> list[str]:
        try:
            return [n for n in os.listdir(d) if n.endswith(".parquet") and not n.startswith(".")]
        except FileNotFoundError:
            return []

    return KillOnce(str(parts), str(marks))


@contextlib.contextmanager
def cluster_that_loses_a_worker(parts: Path, marks: Path, allowed_failures: int | None = None):
    """A fresh LocalCluster of 2 worker processes (nannies), one of which SIGKILLs itself
    once in the middle of a batch (`_killer_plugin`); ``allowed_failures``: the scheduler's
    ``distributed.scheduler.allowed-failures`` (None: Dask's default, 3)."""
    import dask

    marks.mkdir(parents=True, exist_ok=True)
    config = {} if allowed_failures is None else {"distributed.scheduler.allowed-failures": allowed_failures}
    with dask.config.set(config):
        c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                     silence_logs=logging.CRITICAL)
    with c:
        assert c.scheduler.allowed_failures == (3 if allowed_failures is None else allowed_failures)
        with distributed.Client(c.scheduler_address) as client:
            client.register_plugin(_killer_plugin(parts, marks))
        yield c.scheduler_address


def run_cli(scn: Path, out: Path, *extra: str, timeout_s: float = 180.0) -> tuple[int, str, str]:
    """``pantosweep run SCN --out OUT ...`` in a child process (its own session), which
    fails the test after ``timeout_s`` instead of hanging: (exit code, stdout, stderr)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", "from sweep.cli.app import main; main()", "run", str(scn), "--out", str(out), *extra],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        pytest.fail(f"`pantosweep run {' '.join(extra)}` did not end within {timeout_s:g} s (a hang?):\n"
                    f"{stdout[-2000:]}\n{stderr[-4000:]}")
    return proc.returncode, stdout, stderr


def _kill_record(marks: Path) -> dict:
    assert (marks / "killed").exists(), "no worker was killed: the run ended before a batch started after a part"
    return json.loads((marks / "killed").read_text())


def _assert_parts_untouched(out: Path, parts: dict) -> None:
    """The parts that existed when the worker died are still there, never rewritten."""
    for name, (ino, mtime_ns) in parts.items():
        st = (out / "parts" / name).stat()
        assert (st.st_ino, st.st_mtime_ns) == (ino, mtime_ns), f"{name} was rewritten"


def _case_parts(out: Path) -> int:
    return len(list((out / "parts").glob("*.case.parquet")))


def test_a_lost_worker_is_replaced_and_its_batch_rerun(full_run, tmp_path):
    """One of the 2 worker processes is SIGKILLed in the middle of a batch, with some cases
    done and others pending (12 cases, one per batch): the scheduler hands that batch (and any
    finished result the worker still held) to a live worker, the nanny starts a new worker
    process, and the run ends as if nothing happened: exit 0, every case computed and written
    once (the parts written before the kill untouched), the tables bitwise those of an
    uninterrupted local run."""
    _, full_out = full_run
    scn = write(tmp_path / "s.toml", tiny_scenario(SPEEDS, batch_cases=1))
    out, marks = tmp_path / "out", tmp_path / "marks"
    with cluster_that_loses_a_worker(out / "parts", marks) as address:
        rc, stdout, stderr = run_cli(scn, out, "--executor", "dask", "--scheduler", address)
        with distributed.Client(address) as client:
            client.wait_for_workers(2, timeout=60)  # the nanny replaced the killed process
            pids = set(client.run(os.getpid).values())
    assert rc == 0, stderr
    assert "12 cases: 12 ok, 0 failed (12 computed now, 0 from earlier parts" in stdout
    assert "Traceback" not in stderr
    killed = _kill_record(marks)
    assert 1 <= sum(n.endswith(".case.parquet") for n in killed["parts"]) < 12  # in the middle of the run
    starts = [line.split() for line in (marks / "starts").read_text().splitlines()]
    reruns = {int(pid) for pid, key in starts if key == killed["key"]} - {killed["pid"]}
    assert (killed["pid"], killed["key"]) in {(int(p), k) for p, k in starts} and reruns, \
        "the killed worker's batch was not run again elsewhere"
    assert killed["pid"] not in pids
    _assert_parts_untouched(out, killed["parts"])
    assert _case_parts(out) == 12 and not list(out.rglob(".tmp-*")) and not (out / "parts" / "damaged").exists()
    assert_same_tables(out, full_out)


def test_a_batch_dask_gives_up_on_stops_the_run_and_resume_completes_it(full_run, tmp_path):
    """When Dask gives up on a batch (its workers died more than
    ``distributed.scheduler.allowed-failures`` times: set to 0 here, so the one kill is
    enough; 3 by default): the run stops with exit 1 and one line saying a worker died and to
    rerun with --resume, no traceback; every part written before is kept untouched, no
    temporary file is left; --resume on the cluster computes the missing cases and gives the
    tables of an uninterrupted local run."""
    _, full_out = full_run
    scn = write(tmp_path / "s.toml", tiny_scenario(SPEEDS, batch_cases=1))
    out, marks = tmp_path / "out", tmp_path / "marks"
    with cluster_that_loses_a_worker(out / "parts", marks, allowed_failures=0) as address:
        rc, stdout, stderr = run_cli(scn, out, "--executor", "dask", "--scheduler", address)
        assert rc == 1, (stdout, stderr)
        assert "error: a worker process died (a Dask worker died while running a batch" in stderr
        assert "rerun with --resume" in stderr and "Traceback" not in stderr
        killed = _kill_record(marks)
        _assert_parts_untouched(out, killed["parts"])
        kept = _case_parts(out)
        assert 1 <= kept < 12 and not list(out.rglob(".tmp-*"))
        rc, stdout, stderr = run_cli(scn, out, "--resume", "--executor", "dask", "--scheduler", address)
    assert rc == 0, stderr
    assert f"({12 - kept} computed now, {kept} from earlier parts" in stdout
    _assert_parts_untouched(out, killed["parts"])
    assert _case_parts(out) == 12 and not list(out.rglob(".tmp-*"))
    assert_same_tables(out, full_out)


def test_a_cluster_left_without_workers_is_a_lost_worker():
    """A cluster whose workers are all gone (none replaced) holds the batches until a worker
    joins; a scheduler with ``distributed.scheduler.no-workers-timeout`` set fails them after
    that time (Dask's NoWorkerError), which `map_batches` raises as `WorkerLostError` (the CLI:
    exit 1, the finished cases kept) instead of a traceback."""
    import dask

    from sweep.run.executor import WorkerLostError

    with dask.config.set({"distributed.scheduler.no-workers-timeout": "1s"}):
        c = distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=None,
                                     silence_logs=logging.CRITICAL)
    with c, DaskExecutor(c.scheduler_address) as ex:
        t0 = time.perf_counter()
        with pytest.raises(WorkerLostError, match="no Dask worker was left to run a batch"):
            list(ex.map_batches(lambda b: b, range(3)))
        assert time.perf_counter() - t0 < 30
