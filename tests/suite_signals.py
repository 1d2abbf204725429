"""A Ctrl-C (SIGINT) or SIGTERM sent to the suite stops it, as a terminal would.

Many tests run ``pantosweep run`` in this process, whose own handlers turn a signal into
`RunInterrupted` (a test failure, after which pytest went on), and others start the CLI in
a session of its own (``start_new_session``), which a terminal's Ctrl-C does not reach. So,
for the whole session:

- every handler installed for SIGINT or SIGTERM (pytest's, the run's, a test's) is wrapped
  so that a signal *received* is counted, and passed on to the process groups of the
  children started in new sessions (as the terminal would have sent it to them);
- signals a test sends to this process itself (``os.kill(os.getpid(), ...)``,
  ``os.killpg`` of its own group) are counted too, and are the test's business;
- after each test, a signal received that the process did not send itself ends the session
  (`pytest.exit`, exit code 128 + the signal), whatever the test made of it.

Loaded by tests/conftest.py (`install` at configure time).
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import weakref

import pytest

SIGNALS = (signal.SIGINT, signal.SIGTERM)
received: list[int] = []  # every SIGINT/SIGTERM a Python handler of this process got
sent_to_self: list[int] = []  # those this process sent itself
children: weakref.WeakSet = weakref.WeakSet()  # children started in a session of their own (Popen)
_real_signal, _real_getsignal, _real_kill, _real_killpg = signal.signal, signal.getsignal, os.kill, os.killpg
_lock = threading.Lock()


_taps: dict[int, tuple] = {}  # id(handler) -> (handler, its tap): one tap per handler


def _tap(handler):
    if not callable(handler) or getattr(handler, "_suite_tap", False):
        return handler
    held = _taps.get(id(handler))
    if held is not None and held[0] is handler:
        return held[1]

    def tapped(signum, frame):  # noqa: ANN001 - signal handler signature
        received.append(signum)
        if len(received) > len(sent_to_self):  # from outside: the children get it too
            _signal_children(signum)
        return handler(signum, frame)

    tapped._suite_tap = True  # type: ignore[attr-defined]
    tapped.__wrapped__ = handler  # type: ignore[attr-defined]
    _taps[id(handler)] = (handler, tapped)
    return tapped


def _getsignal(signum):  # noqa: ANN001 - what the code installed, not the tap around it
    h = _real_getsignal(signum)
    return getattr(h, "__wrapped__", h)


def _signal_children(signum: int) -> None:
    for proc in list(children):
        if proc.poll() is None:  # running: its group is its own (the pid is not reused yet)
            try:
                _real_killpg(proc.pid, signum)
            except (ProcessLookupError, PermissionError):
                pass


def _signal(signum, handler):  # noqa: ANN001
    if signum in SIGNALS and threading.current_thread() is threading.main_thread():
        old = _real_signal(signum, _tap(handler))
        return getattr(old, "__wrapped__", old)
    return _real_signal(signum, handler)


def _kill(pid: int, signum: int) -> None:
    if signum in SIGNALS and pid in (os.getpid(), 0):
        sent_to_self.append(signum)
    _real_kill(pid, signum)


def _killpg(pgid: int, signum: int) -> None:
    if signum in SIGNALS and pgid in (0, os.getpgid(0)):
        sent_to_self.append(signum)
    _real_killpg(pgid, signum)


_real_popen_init = subprocess.Popen.__init__


def _popen_init(self, *args, **kwargs):  # noqa: ANN001
    _real_popen_init(self, *args, **kwargs)
    if kwargs.get("start_new_session") or kwargs.get("process_group") == 0:
        children.add(self)


def install() -> None:
    signal.signal, signal.getsignal, os.kill, os.killpg = _signal, _getsignal, _kill, _killpg
    subprocess.Popen.__init__ = _popen_init
    for s in SIGNALS:  # pytest's own (its KeyboardInterrupt) and the default
        current = _real_getsignal(s)
        # An ignored SIGINT (the suite started as a background job of a script, `make test &`)
        # is handled as from a terminal too: its children would inherit the ignored signal,
        # and the tests that stop them with one would wait for nothing.
        _real_signal(s, _tap(current if callable(current) else signal.default_int_handler
                             if s == signal.SIGINT else _terminate))


def _terminate(signum, frame):  # noqa: ANN001 - SIGTERM's default made a handler, so that it is counted
    raise SystemExit(128 + signum)  # (it then ends the session after the C call it arrives in)


def outside_signal() -> int | None:
    """A signal received that this process did not send itself (None: none)."""
    with _lock:
        extra = len(received) - len(sent_to_self)
    return received[-1] if extra > 0 else None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):  # noqa: ANN001
    # Counted per test: a test's own signals that the kernel merged, or that arrived while
    # ignored, must not hide a later Ctrl-C.
    with _lock:
        received.clear()
        sent_to_self.clear()
    yield
    signum = outside_signal()
    if signum is not None:
        _signal_children(signal.SIGKILL)  # any still running (the signal was passed on already)
        pytest.exit(f"stopped by {signal.Signals(signum).name} during {item.nodeid}", returncode=128 + signum)
