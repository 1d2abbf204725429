"""Ctrl-C in the middle of a batch and during start-up.

A taichi batch stops between two chunks of its time loop: its state goes to
``parts/suspended/`` and ``--resume`` continues it bitwise, running only the steps that
were left (in this process and in a process pool). The progress sink hears of every chunk,
so the bar moves within a batch. A SIGINT while the CLI is still starting (imports,
planning) exits 130 with one line and no traceback.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from helpers import assert_same_tables, write
from sweep.run.driver import run_sweep
from sweep.run.interrupt import RunInterrupted

REPO = Path(__file__).resolve().parents[1]


RECORD = (REPO / "data" / "synthetic_contact_wire_record.csv").as_posix()


def taichi_scenario(speeds=(250, 300)) -> str:
    """7 spans of the paper's catenary, 0.5 m elements, 1 ms steps: about 3200 steps a case
    (about a second), so that a pool's batches are still running when the parent hears of
    their first chunk (with 5 spans a case took a few tenths of a second once a step made one
    full solve, and a batch could end before the stop reached it)."""
    return f"""
[catenary]
preset = "paper"
n_spans = 7
[mesh]
contact_element_m = 0.5
[irregularity]
source = "record"
record = "{RECORD}"
[sweep]
speeds_kmh = {list(speeds)}
methods = ["ideal", "rigid"]
[dynamics]
backend = "taichi"
time_step_s = 0.001
[analysis]
lead_m = 50
[output]
timeseries_decimation = 4
"""


class Sink:
    """A progress sink that records what it hears and can send this process a SIGINT at
    the n-th chunk report."""

    def __init__(self, interrupt_at: int | None = None):
        self.interrupt_at = interrupt_at
        self.events: list[tuple] = []

    def start(self, total, completed, steps_total, steps_done):
        self.events.append(("start", total, completed, steps_total, steps_done))

    def steps(self, n):
        self.events.append(("steps", n))
        if self.interrupt_at is not None and sum(e[0] == "steps" for e in self.events) == self.interrupt_at:
            os.kill(os.getpid(), signal.SIGINT)

    def advance(self, n, n_failed):
        self.events.append(("advance", n, n_failed))

    def warn(self, message):
        self.events.append(("warn", message))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    d = tmp_path_factory.mktemp("whole")
    scn = write(d / "s.toml", taichi_scenario())
    sink = Sink()
    s = run_sweep(scn, d / "out", progress=sink)
    assert s.n_ok == s.n_cases == 4
    return scn, d / "out", sink


def test_the_bar_moves_within_a_batch(uninterrupted):
    """One batch of four cases: several step reports come before its cases are done, and
    they add up to the steps the sink was told of at the start."""
    _, _, sink = uninterrupted
    kinds = [e[0] for e in sink.events]
    assert kinds[0] == "start" and "advance" in kinds
    first_done = kinds.index("advance")
    assert kinds[:first_done].count("steps") >= 2
    steps_total = sink.events[0][3]
    assert sum(e[1] for e in sink.events if e[0] == "steps") == steps_total > 0


@pytest.mark.parametrize("workers", [1, 2])
def test_interrupt_in_the_middle_of_a_batch_resumes_bitwise(tmp_path, uninterrupted, workers):
    """A SIGINT after the first chunk: no case is done, the running batches' states are
    written, and --resume finishes with tables bitwise equal to an uninterrupted run,
    starting from the saved steps (not from zero)."""
    scn, whole, _ = uninterrupted
    out = tmp_path / "out"
    # two batches (one case each with two workers) so that a pool has two running
    sink = Sink(interrupt_at=1)
    with pytest.raises(RunInterrupted) as stop:
        run_sweep(scn, out, progress=sink, workers=workers)
    assert stop.value.kept_cases < stop.value.total_cases == 4
    assert stop.value.saved_batches >= 1
    saved = sorted((out / "parts" / "suspended").glob("*.npz"))
    assert len(saved) == stop.value.saved_batches

    again = Sink()
    s = run_sweep(scn, out, progress=again, resume=True, workers=workers)
    assert s.n_ok == 4 and s.n_continued == stop.value.saved_batches
    start = again.events[0]
    assert start[0] == "start" and 0 < start[4] < start[3]  # resumed from the saved steps
    assert not [e for e in again.events if e[0] == "warn"]  # every saved state was used
    assert not list((out / "parts" / "suspended").glob("*.npz"))  # spent once the cases are done
    assert_same_tables(out, whole)


def test_stopped_batches_are_not_deleted_silently(tmp_path, uninterrupted):
    """A run stopped before any case finished still holds its batch's state: running it
    again without --resume is refused, naming it."""
    scn, _, _ = uninterrupted
    out = tmp_path / "out"
    with pytest.raises(RunInterrupted):
        run_sweep(scn, out, progress=Sink(interrupt_at=1))
    from sweep.errors import InputError

    with pytest.raises(InputError, match=r"holds \d+ finished cases? and 1 stopped batch of this scenario"):
        run_sweep(scn, out)


def test_a_saved_state_of_other_inputs_is_not_restored(tmp_path, uninterrupted, monkeypatch):
    """A snapshot whose inputs differ (here: tampered with) is refused with a warning and the
    batch runs from its start, with the same results."""
    scn, whole, _ = uninterrupted
    out = tmp_path / "out"
    with pytest.raises(RunInterrupted):
        run_sweep(scn, out, progress=Sink(interrupt_at=1))
    import kernels.suspend as suspend

    real = suspend._input_digest
    monkeypatch.setattr(suspend, "_input_digest", lambda arrays: "x" + real(arrays))
    sink = Sink()
    run_sweep(scn, out, progress=sink, resume=True)
    assert any(e[0] == "warn" and "saved state was not used" in e[1] for e in sink.events)
    assert_same_tables(out, whole)


OTHER_CODE = "0.1.0+ffffffffffffffff"


def test_a_snapshot_of_other_code_is_not_restored(tmp_path, uninterrupted, monkeypatch):
    """A snapshot that the run directory takes for this code's but whose batch now runs other
    code (the batch monitor's digest, `sweep.io.code_digest`) is refused by the kernels with a
    warning, and the batch runs from its start, with the same results."""
    scn, whole, _ = uninterrupted
    out = tmp_path / "out"
    with pytest.raises(RunInterrupted):
        run_sweep(scn, out, progress=Sink(interrupt_at=1))
    import sweep.io.code_digest as code

    monkeypatch.setattr(code, "code_digest", lambda: OTHER_CODE)
    sink = Sink()
    run_sweep(scn, out, progress=sink, resume=True)
    warned = [e[1] for e in sink.events if e[0] == "warn"]
    assert any("saved state was not used" in w and f"this code {OTHER_CODE}" in w for w in warned), warned
    assert_same_tables(out, whole)


def test_a_stopped_batch_of_other_code_needs_the_acceptance_and_runs_from_its_start(tmp_path, uninterrupted,
                                                                                     monkeypatch):
    """A run stopped in the middle of its batch, then resumed by other code: --resume is
    refused naming both digests; with --accept-code-change the saved state is moved aside
    with a warning (a batch is never continued by other code) and the batch runs from its
    start, with the same results."""
    from sweep.errors import InputError
    import sweep.io.code_digest as code
    import sweep.run.store as store

    scn, whole, _ = uninterrupted
    out = tmp_path / "out"
    with pytest.raises(RunInterrupted):
        run_sweep(scn, out, progress=Sink(interrupt_at=1))
    this = code.code_digest()
    monkeypatch.setattr(store, "code_digest", lambda: OTHER_CODE)
    monkeypatch.setattr(code, "code_digest", lambda: OTHER_CODE)
    with pytest.raises(InputError, match=rf"1 stopped batch of code digest {re.escape(this)}; this code: "
                                         rf"{re.escape(OTHER_CODE)}"):
        run_sweep(scn, out, resume=True)
    sink = Sink()
    s = run_sweep(scn, out, progress=sink, resume=True, accept_code_change=True)
    start = next(e for e in sink.events if e[0] == "start")
    assert s.n_ok == 4 and s.n_continued == 0 and start[4] == 0  # no step counted as done
    warned = [e[1] for e in sink.events if e[0] == "warn"]
    assert len(warned) == 1 and f"saved by other code (code digest {this}, this code {OTHER_CODE})" in warned[0]
    assert len(list((out / "parts" / "damaged").glob("*.npz"))) == 1
    assert_same_tables(out, whole)


@pytest.mark.parametrize("inherited, delay_s", [(signal.SIG_DFL, 0.15), (signal.SIG_DFL, 0.5), (signal.SIG_DFL, 1.2),
                                                (signal.SIG_IGN, 0.5), (signal.SIG_IGN, 1.2)],
                         ids=["terminal-0.15", "terminal-0.5", "terminal-1.2", "background-0.5", "background-1.2"])
def test_sigint_during_start_up_exits_130_without_traceback(tmp_path, inherited, delay_s):
    """The CLI as a subprocess interrupted while it imports and plans: exit 130, one line on
    stderr, no traceback. SIGINT's disposition as in a terminal (default), or as a background
    job of a shell script inherits it (ignored): there the start-up used to leave it ignored,
    so that a SIGINT in the first seconds was lost and the run finished with exit 0 (the
    "SIGINT ignored" of a resumed run on a loaded machine, whose start-up is longer).
    (Before 0.1 s the interpreter may still be starting, ahead of any of our code.)"""
    scn = write(tmp_path / "s.toml", taichi_scenario())
    cmd = [str(REPO / ".venv" / "bin" / "pantosweep"), "run", str(scn), "--out", str(tmp_path / "out")]
    if not Path(cmd[0]).exists():
        pytest.skip("the console script is installed by make install")
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, inherited))
    time.sleep(delay_s)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "Aborted" not in err
    lines = [ln for ln in err.splitlines() if ln.strip() and "━" not in ln]
    assert lines and lines[0].startswith("interrupted (SIGINT)")


def test_the_bar_moves_within_a_batch_of_the_numpy_backend(tmp_path):
    """The numpy twin runs a batch case by case: each case's steps are reported as it ends,
    before the batch's cases are written."""
    from helpers import tiny_scenario

    scn = write(tmp_path / "s.toml", tiny_scenario((250, 300), ("ideal", "rigid")))
    sink = Sink()
    run_sweep(scn, tmp_path / "out", progress=sink)
    kinds = [e[0] for e in sink.events]
    assert kinds[:kinds.index("advance")].count("steps") == 4  # one batch of four cases
    assert sum(e[1] for e in sink.events if e[0] == "steps") == sink.events[0][3]


@pytest.mark.parametrize("backend", ["numpy", "taichi"])
def test_a_signal_after_the_last_chunk_keeps_the_batch(tmp_path, monkeypatch, backend):
    """A Ctrl-C after a batch's kernels had finished (while its statistics were
    computed) lost the whole batch. Now the signal waits until the batch's outcomes are
    written: every case of it is kept, then the run stops; --resume computes nothing."""
    from helpers import tiny_scenario

    from sweep.run import worker

    real = worker.evaluate
    sent = []

    def evaluate_then_interrupt(ctx, task, result):
        if not sent:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs here, in the middle of the batch's statistics
        return real(ctx, task, result)

    monkeypatch.setattr(worker, "evaluate", evaluate_then_interrupt)
    text = tiny_scenario((250, 300), ("ideal", "tcud")).replace('backend = "numpy"', f'backend = "{backend}"')
    scn = write(tmp_path / "s.toml", text.replace("batch_cases = 16", "batch_cases = 2"))
    with pytest.raises(RunInterrupted) as stop:
        run_sweep(scn, tmp_path / "out")
    assert stop.value.kept_cases == 2 and stop.value.total_cases == 4  # the first batch, whole
    monkeypatch.setattr(worker, "evaluate", real)
    s = run_sweep(scn, tmp_path / "out", resume=True)
    assert (s.n_computed, s.n_reused) == (2, 2)
