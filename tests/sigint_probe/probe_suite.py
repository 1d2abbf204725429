"""Run only by tests/test_suite_signals.py (not collected by the suite: not test_*.py): a
suite whose first test swallows the run's interruption, or waits on a child in a session of
its own, and whose second test must never run once the suite got a SIGINT."""

import os
import subprocess
import sys
import time
from pathlib import Path

MARKS = Path(os.environ["PROBE_MARKS"])


def test_first():
    if os.environ.get("PROBE_KIND") == "child":
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"], start_new_session=True)
        (MARKS / "child").write_text(str(child.pid))
        (MARKS / "first").write_text("")
        child.wait(timeout=60)
        return
    from sweep.run.interrupt import RunInterrupted, stop_on_signals

    (MARKS / "first").write_text("")
    try:
        with stop_on_signals():
            time.sleep(60)
    except RunInterrupted:
        pass  # a test that takes the signal for its own: the suite must stop anyway


def test_second():
    (MARKS / "second").write_text("")
