"""A SIGINT to the suite stops it (tests/suite_signals.py): even where a test swallows the
run's interruption, and a child the test started in a session of its own gets the signal,
as from a terminal; the next test never runs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("kind", ["swallowed", "child"])
def test_a_sigint_stops_the_suite(tmp_path, kind):
    env = {**os.environ, "PROBE_MARKS": str(tmp_path), "PROBE_KIND": kind}
    proc = subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o",
                             "python_files=probe_*.py", "tests/sigint_probe/probe_suite.py"],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not (tmp_path / "first").exists():
            assert proc.poll() is None, proc.communicate()[0]
            assert time.monotonic() < deadline, "the probe suite did not start its first test"
            time.sleep(0.05)
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)  # the suite's process alone (a kill, not the terminal's group)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, out
    assert "stopped by SIGINT during" in out
    assert not (tmp_path / "second").exists()
    if kind == "child":  # gone, or a zombie init has not reaped yet
        pid = int((tmp_path / "child").read_text())
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except (FileNotFoundError, ProcessLookupError):
                break
            if state == "Z":
                break
            time.sleep(0.05)
        else:
            pytest.fail(f"the probe's child {pid} is still running")
