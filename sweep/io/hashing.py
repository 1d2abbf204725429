"""Content hashes: of JSON-able values (case and geometry ids, scenario fingerprints) and of
input files (provenance). No project imports, so pool workers can unpickle what uses them
without loading the scenario machinery."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any


def canonical_json(obj: Any) -> str:
    """Sorted keys, no spaces, floats as their shortest round-trip repr: stable across runs."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str, allow_nan=True)


def sha256_hex(obj: Any) -> str:
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()


# (path, size, mtime) -> hash: a parameter study's points read the same record thousands of times.
_FILE_HASHES: dict[tuple[str, int, int], str] = {}


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes, read in 1 MiB chunks; kept while the file's size and
    modification time stay the same."""
    st = os.stat(path)
    key = (os.path.abspath(path), st.st_size, st.st_mtime_ns)
    if key not in _FILE_HASHES:
        _FILE_HASHES[key] = _read_sha256(path)
    return _FILE_HASHES[key]


def _read_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


_MARK = "\x00shared\x00"  # never a value of ours; json.dumps writes it as "\u0000shared\u0000"
_MARK_JSON = json.dumps(_MARK)
_SHARED_JSON: dict[int, tuple[Any, str]] = {}


def sha256_hex_sharing(obj: dict[str, Any], key: str) -> str:
    """``sha256_hex(obj)``, with the canonical JSON of ``obj[key]`` (a large value that many
    objects share, such as a study's catenary) written once per object and reused: the
    same text, so the same hash (tests/test_study.py checks it)."""
    value = obj.get(key)
    if not isinstance(value, dict):
        return sha256_hex(obj)
    held = _SHARED_JSON.get(id(value))
    if held is None or held[0] is not value:
        if len(_SHARED_JSON) > 64:
            _SHARED_JSON.clear()
        held = _SHARED_JSON[id(value)] = (value, canonical_json(value))
    text = canonical_json({**obj, key: _MARK})
    assert text.count(_MARK_JSON) == 1  # the mark is ours alone
    return hashlib.sha256(text.replace(_MARK_JSON, held[1]).encode()).hexdigest()
