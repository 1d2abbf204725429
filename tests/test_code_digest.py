"""The code digest (`sweep.io.code_digest`) and what it guards: a run's parts and a batch's
snapshots are never mixed with, or continued by, other code.

- the digest is stable, changes with a code line, not with a comment or docstring, nor
  with the CLI or the report;
- `kernels.suspend.restore` refuses a snapshot of other code;
- ``--resume`` of a run whose run.json or a part records another digest exits 2 naming
  both, touching nothing; ``--resume --accept-code-change`` keeps the old parts and
  records it; a stopped batch of other code is then moved aside, not restored.

The runs are the numpy backend's tiny scenario (2 cases).
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from helpers import tiny_scenario, write

from kernels.suspend import MUTABLE, restore, snapshot
from sweep.cli.app import run
from sweep.io.code_digest import ROOT, code_digest, source_files, tree_digest
from sweep.io.parquet import PROVENANCE_KEY, read_provenance

OLD = "0.0.9+0123456789abcdef"


# --- the digest --------------------------------------------------------------------------------
def test_the_digest_is_the_version_and_16_hex_digits_and_stable():
    d = code_digest()
    assert re.fullmatch(r"[0-9][^+]*\+[0-9a-f]{16}", d)
    assert code_digest() == d == tree_digest(ROOT)
    names = {p.relative_to(ROOT).as_posix() for p in source_files(ROOT)}
    assert "kernels/newmark_batch.py" in names and "sweep/run/store.py" in names
    assert not [n for n in names if n.startswith(("sweep/cli/", "sweep/report/"))]


@pytest.fixture
def tree(tmp_path):
    """A copy of the ``sweep`` and ``kernels`` sources."""
    for pkg in ("sweep", "kernels"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, old
    path.write_text(text.replace(old, new))


def test_a_code_line_changes_the_digest_a_comment_or_docstring_does_not(tree):
    base = tree_digest(tree)
    assert base == tree_digest(ROOT)  # the copy is the same code
    suspend = tree / "kernels" / "suspend.py"
    _edit(suspend, "def snapshot(", "# a comment\n\n\ndef snapshot(")
    _edit(suspend, '"""Stopping a batch', '"""Edited: stopping a batch')
    _edit(suspend, "    Raises ValueError when", "    Edited. Raises ValueError when")  # a function's docstring
    _edit(tree / "sweep" / "cli" / "run.py", 'help="Output directory."', 'help="The output directory."')
    _edit(tree / "sweep" / "report" / "__init__.py", "\nfrom sweep.report.build", "\nX = 1\nfrom sweep.report.build")
    assert tree_digest(tree) == base
    _edit(suspend, 'return int(saved["k_next"])', 'return int(saved["k_next"]) + 0')
    changed = tree_digest(tree)
    assert changed != base and changed.split("+")[0] == base.split("+")[0]
    write(tree / "sweep" / "run" / "new.py", "X = 1\n")  # a new module counts
    assert tree_digest(tree) not in (base, changed)


# --- snapshots -----------------------------------------------------------------------------------
class _Arrays:
    """Packed arrays enough for `snapshot` and `restore`: the state pack and one input."""

    lanes, heads, lane = 1, 1, (0,)

    def __init__(self, fill: float):
        self.d = {n: np.full(3, fill) for n in MUTABLE} | {"inputs": np.arange(3.0)}

    def field_names(self):
        return list(self.d)

    def __getitem__(self, name):
        return self.d[name]


def test_restore_refuses_a_snapshot_of_other_code():
    saved = snapshot(_Arrays(7.0), 42, "0.1.0+aaaaaaaaaaaaaaaa")
    assert saved["code_digest"] == "0.1.0+aaaaaaaaaaaaaaaa"
    fresh = _Arrays(0.0)
    with pytest.raises(ValueError, match=r"other code \(code digest 0\.1\.0\+a{16}, this code 0\.1\.0\+b{16}\)"):
        restore(fresh, saved, "0.1.0+bbbbbbbbbbbbbbbb")
    assert all((fresh[n] == 0).all() for n in MUTABLE)  # nothing written
    old = {k: v for k, v in saved.items() if k != "code_digest"}  # made before digests were recorded
    with pytest.raises(ValueError, match="code digest unknown"):
        restore(fresh, old, "0.1.0+aaaaaaaaaaaaaaaa")
    assert restore(fresh, saved, "0.1.0+aaaaaaaaaaaaaaaa") == 42
    assert all((fresh[n] == 7).all() for n in MUTABLE)


# --- runs --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    d = tmp_path_factory.mktemp("digest")
    scn = write(d / "s.toml", tiny_scenario((270,), ("ideal", "rigid")))
    assert run(["run", str(scn), "--out", str(d / "out")]) == 0
    return scn, d / "out"


def _copy(finished, tmp_path) -> tuple[Path, Path]:
    scn, out = finished
    shutil.copytree(out, tmp_path / "out")
    return scn, tmp_path / "out"


def _files(out: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != ".pantosweep.lock"}


def _set_part_code(path: Path, code: str | None) -> None:
    t = pq.read_table(path)
    meta = json.loads(t.schema.metadata[PROVENANCE_KEY])
    if code is None:
        meta.pop("code_digest")
    else:
        meta["code_digest"] = code
    pq.write_table(t.replace_schema_metadata({**t.schema.metadata, PROVENANCE_KEY: json.dumps(meta).encode()}), path)


def test_run_json_parts_and_tables_record_the_code(finished):
    _, out = finished
    info = json.loads((out / "run.json").read_text())
    assert info["code_digest"] == info["invocations"][-1]["code_digest"] == code_digest()
    assert "accepted_code_digests" not in info and "accepted_code_change" not in info["invocations"][-1]
    for p in (out / "parts").glob("*.case.parquet"):
        assert read_provenance(p)["code_digest"] == code_digest()
    assert read_provenance(out / "cases.parquet")["code_digest"] == code_digest()


def test_resume_of_a_run_of_other_code_exits_2_naming_both_digests(finished, tmp_path, capsys):
    """run.json's digest edited: --resume exits 2 naming it and this code's, touching
    nothing; so does a part's digest edited; --accept-code-change without --resume is
    exit 2 too."""
    scn, out = _copy(finished, tmp_path)
    info = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps({**info, "code_digest": OLD}))
    before = _files(out)
    capsys.readouterr()
    assert run(["run", str(scn), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert f"run.json's code digest {OLD}; this code: {code_digest()}" in err and "--accept-code-change" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert _files(out) == before  # the tables too

    (out / "run.json").write_text(json.dumps(info))
    part = sorted((out / "parts").glob("*.case.parquet"))[0]
    _set_part_code(part, OLD)
    before = _files(out)
    assert run(["run", str(scn), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert f"1 finished case of code digest {OLD}; this code: {code_digest()}" in err
    assert _files(out) == before

    assert run(["run", str(scn), "--out", str(out), "--accept-code-change"]) == 2
    assert "--accept-code-change goes with --resume only" in capsys.readouterr().err
    assert _files(out) == before


def test_accept_code_change_keeps_the_old_parts_and_records_it(finished, tmp_path, capsys):
    """A run written before digests were recorded (none in run.json or its parts) counts as
    other code; --resume --accept-code-change keeps its parts (none recomputed), records the
    acceptance, and a plain --resume of the same code then works; --overwrite is not
    concerned."""
    scn, out = _copy(finished, tmp_path)
    info = json.loads((out / "run.json").read_text())
    info.pop("code_digest")
    for inv in info["invocations"]:
        inv.pop("code_digest")
    (out / "run.json").write_text(json.dumps(info))
    parts = sorted((out / "parts").glob("*.case.parquet"))
    for p in parts:
        _set_part_code(p, None)
    capsys.readouterr()
    assert run(["run", str(scn), "--out", str(out), "--resume"]) == 2
    assert "run.json's code digest unknown, 2 finished cases of code digest unknown" in capsys.readouterr().err
    stat = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts}
    assert run(["run", str(scn), "--out", str(out), "--resume", "--accept-code-change"]) == 0
    assert "0 computed now, 2 from earlier parts" in capsys.readouterr().out
    assert {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts} == stat
    info = json.loads((out / "run.json").read_text())
    assert info["code_digest"] == code_digest() and info["accepted_code_digests"] == ["unknown"]
    assert info["invocations"][-1]["accepted_code_change"] == {"from": ["unknown"], "to": code_digest()}
    prov = read_provenance(out / "cases.parquet")
    assert prov["accepted_code_digests"] == ["unknown"]
    pd_old, pd_new = (pq.read_table(o / "cases.parquet").to_pandas().drop(columns="wall_s") for o in (finished[1], out))
    assert pd_old.equals(pd_new)

    assert run(["run", str(scn), "--out", str(out), "--resume"]) == 0  # accepted once, for this code
    assert "0 computed now, 2 from earlier parts" in capsys.readouterr().out
    assert "accepted_code_change" not in json.loads((out / "run.json").read_text())["invocations"][-1]
    assert run(["run", str(scn), "--out", str(out), "--overwrite"]) == 0
    assert "2 computed now" in capsys.readouterr().out
    assert "accepted_code_digests" not in json.loads((out / "run.json").read_text())


def test_a_stopped_batch_of_other_code_is_refused_then_moved_aside(tmp_path):
    """The store alone (no dynamics): a saved batch of code A, resumed by code B, is refused;
    with the acceptance it is moved to parts/damaged/ with a warning, not handed back."""
    from sweep.errors import InputError
    from sweep.run.monitor import BatchSuspension
    from sweep.run.store import RunStore

    def store(code, resume=False, accept=False):
        s = RunStore(tmp_path / "out")
        s.open("fp", "s.toml", "s", resume, {}, accept_code_change=accept, code=code)
        return s

    s = store("A")
    snap = {"k_next": 5, "inputs_sha256": "x", "code_digest": "A", "arrays": {"state": np.zeros(2)}}
    s.write_suspension(BatchSuspension("key", ("c1",), {0: snap}, 1.0, 5))
    assert set(s.suspensions()) == {"key"}
    s.close()
    with pytest.raises(InputError, match=r"1 stopped batch of code digest A; this code: B"):
        store("B", resume=True)
    s = store("B", resume=True, accept=True)
    assert s.info["invocations"][-1]["accepted_code_change"] == {"from": ["A"], "to": "B"}
    assert s.suspensions() == {}
    assert "saved by other code (code digest A, this code B)" in s.warnings[-1]
    assert (tmp_path / "out" / "parts" / "damaged" / "key.npz").exists()
    s.close()
