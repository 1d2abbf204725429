"""Errors that reach the user as a clear message and exit code 2 (no traceback)."""

from __future__ import annotations

from pathlib import Path
from typing import Any


class InputError(Exception):
    """Bad user input: a scenario, a data file or a command-line value.

    The CLI prints ``str(err)`` and exits with code 2.
    """


class ScenarioError(InputError):
    """A scenario value is missing, unknown, of the wrong type or unphysical.

    Parameters
    ----------
    file : path of the scenario file (or ``"<preset>"``)
    key : dotted key path, e.g. ``catenary.contact_wire.tension_N``
    value : the offending value (``None`` when missing)
    expected : what was expected, in words
    """

    def __init__(self, file: str | Path, key: str, value: Any, expected: str):
        self.file = str(file)
        self.key = key
        self.value = value
        self.expected = expected
        super().__init__(f"{self.file}: {key} = {value!r}: expected {expected}")


class UnknownKeyError(ScenarioError):
    """A key that its table does not have (a typo, most often): the message names the
    closest valid key of that table, e.g. ``FILE: sweep.speed_kmh: unknown key; did you mean
    speeds_kmh?``, else lists the table's keys.

    ``valid`` : the keys of that table; ``suggestion`` : the closest of them, or None
    """

    def __init__(self, file: str | Path, key: str, value: Any, valid: list[str]):
        import difflib

        name = key.rsplit(".", 1)[-1]
        by_lower = {k.lower(): k for k in valid}
        close = difflib.get_close_matches(name.lower(), list(by_lower), n=1, cutoff=0.6)
        self.valid = list(valid)
        self.suggestion = by_lower[close[0]] if close else None
        super().__init__(file, key, value, "a key among: " + ", ".join(valid) if valid else "no such key")
        hint = f"did you mean {self.suggestion}?" if self.suggestion else f"expected {self.expected}"
        self.args = (f"{self.file}: {key}: unknown key; {hint}",)  # the message


class InfeasibleTargetError(Exception):
    """The TCUD targets need a compressed dropper (or another impossible state)."""


class ConvergenceError(Exception):
    """A Newton solve did not converge within its iteration budget."""
