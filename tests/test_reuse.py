"""Growing a study without recomputing it: ``--reuse OTHER_DIR`` takes finished cases of
the same id, schema and code from another run directory; ``--resume`` with a scenario that
only adds to the run plans the rest; a change that alters finished cases is refused. The
tables are those of a fresh run, bit for bit (wall_s aside)."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest
from helpers import assert_same_tables, tiny_scenario, write

from sweep.cli.app import run
from sweep.io.parquet import read_provenance, write_parquet_atomic

GRID = '[sweep.grid]\n"dynamics.contact_stiffness_N_m" = {values}\n'


def scenario(tmp_path, name, speeds=(250,), values=(45000,), dt="0.002"):
    text = tiny_scenario(speeds, ("ideal", "tcud"), extra=GRID.format(values=list(values)))
    return write(tmp_path / f"{name}.toml", text.replace("time_step_s = 0.002", f"time_step_s = {dt}"))


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    """A finished study: one speed, one grid value, ideal and tcud (2 cases)."""
    d = tmp_path_factory.mktemp("first")
    assert run(["run", str(scenario(d, "a")), "--out", str(d / "out")]) == 0
    return d / "out"


def edit_meta(path, **changes):
    table = pq.read_table(path)
    meta = read_provenance(path) | changes
    write_parquet_atomic(table.to_pandas(), path, meta)


def test_reuse_takes_the_finished_cases_of_a_study_that_adds_a_speed_and_a_grid_value(first, tmp_path, capsys):
    """Adding a speed and a grid value: the 2 cases of the first run are taken, the 6 others
    computed; the tables are a fresh run's; run.json records where they came from; the
    first run is untouched."""
    grown = scenario(tmp_path, "b", speeds=(250, 300), values=(45000, 55000))
    before = {p.name: p.stat().st_mtime_ns for p in (first / "parts").iterdir()}
    assert run(["run", str(grown), "--out", str(tmp_path / "b"), "--reuse", str(first)]) == 0
    out = capsys.readouterr().out
    assert f"8 cases of 2 parameter points: 8 ok, 0 failed (6 computed now, 0 from earlier parts, 2 taken from {first}" \
        in out
    inv = json.loads((tmp_path / "b" / "run.json").read_text())["invocations"][-1]
    assert inv["reused"] == {str(first): 2}
    assert {p.name: p.stat().st_mtime_ns for p in (first / "parts").iterdir()} == before
    assert run(["run", str(grown), "--out", str(tmp_path / "fresh")]) == 0
    assert_same_tables(tmp_path / "b", tmp_path / "fresh")


def test_reuse_verifies_the_code_and_the_schema(first, tmp_path, capsys):
    """A part of other code is computed, with a warning naming its digest."""
    src = tmp_path / "src"
    import shutil

    shutil.copytree(first, src)
    part = sorted((src / "parts").glob("*.case.parquet"))[0]
    edit_meta(part, code_digest="0.0.1+0123456789abcdef")
    assert run(["run", str(scenario(tmp_path, "a")), "--out", str(tmp_path / "o"), "--reuse", str(src)]) == 0
    captured = capsys.readouterr()
    assert "1 computed now, 0 from earlier parts, 1 taken from" in captured.out
    assert "1 finished case not taken (code digest 0.0.1+0123456789abcdef, this code is" in captured.err
    assert_same_tables(tmp_path / "o", first)


def test_resume_grows_a_run_that_only_adds_to_it(first, tmp_path, capsys):
    """--resume with a scenario of one more speed: only the new cases are computed, run.json
    records both scenarios; the tables are a fresh run's."""
    import shutil

    d = tmp_path / "grow"
    shutil.copytree(first, d)
    grown = scenario(tmp_path, "a", speeds=(250, 300))  # the first run's file name, one more speed
    assert run(["run", str(grown), "--out", str(d), "--resume"]) == 0
    assert "(2 computed now, 2 from earlier parts" in capsys.readouterr().out
    info = json.loads((d / "run.json").read_text())
    assert len(info["scenarios"]) == 2 and info["scenarios"][1]["scenario_text"] == grown.read_text()
    assert info["scenarios"][0]["fingerprint"] == info["invocations"][-1]["grown_from"] != info["fingerprint"]
    assert "speeds_kmh = [250]" in info["scenarios"][0]["scenario_text"]
    assert run(["run", str(grown), "--out", str(tmp_path / "fresh")]) == 0
    assert_same_tables(d, tmp_path / "fresh")
    # and again: the grown run resumes as itself
    assert run(["run", str(grown), "--out", str(d), "--resume"]) == 0


def test_resume_refuses_a_change_that_alters_finished_cases(first, tmp_path, capsys):
    import shutil

    d = tmp_path / "alter"
    shutil.copytree(first, d)
    before = sorted(p.name for p in (d / "parts").iterdir())
    changed = scenario(tmp_path, "c", dt="0.001")
    assert run(["run", str(changed), "--out", str(d), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "continues a run only when it adds to it" in err and "2 of the 2 finished (or stopped) cases" in err
    assert "e.g. case " in err and "--reuse" in err and "\n" not in err.strip()
    assert sorted(p.name for p in (d / "parts").iterdir()) == before


def test_bad_reuse_exits_2(first, tmp_path, capsys):
    scn = scenario(tmp_path, "a")
    (tmp_path / "empty").mkdir()
    assert run(["run", str(scn), "--out", str(tmp_path / "x"), "--reuse", str(tmp_path / "empty")]) == 2
    assert "not the output directory of a pantosweep run" in capsys.readouterr().err
    assert run(["run", str(scn), "--out", str(first), "--resume", "--reuse", str(first)]) == 2
    assert "the output directory itself" in capsys.readouterr().err
    import shutil

    old = tmp_path / "old"
    shutil.copytree(first, old)
    for part in (old / "parts").glob("*.case.parquet"):
        edit_meta(part, schema_version=2)
    assert run(["run", str(scn), "--out", str(tmp_path / "y"), "--reuse", str(old)]) == 2
    from sweep.run.store import SCHEMA_VERSION

    assert f"a run of schema version 2; this pantosweep writes {SCHEMA_VERSION}" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_plan_says_how_many_cases_would_be_taken(first, tmp_path, capsys):
    grown = scenario(tmp_path, "b", speeds=(250, 300))
    assert run(["plan", str(grown), "--no-calibrate", "--reuse", str(first)]) == 0
    out = capsys.readouterr().out
    assert f"  reused        2 finished cases taken from {first} (same id, schema and code), not computed" in out
    assert "  cases         4 (4 rows of cases.parquet), 2 computed, 2 taken from other runs\n" in out


def test_growing_keeps_the_output_options_and_relabels_a_new_grid_key(first, tmp_path, capsys):
    """A growing --resume with other output options (what the time series are) is refused;
    --reuse of a run of other output options takes nothing; growing the plain run into a
    grid that holds its own value keeps every finished case (their time series relabelled
    with the new key, not taken for damaged)."""
    import shutil

    d = tmp_path / "grow"
    shutil.copytree(first, d)
    text = scenario(tmp_path, "a", speeds=(250, 300)).read_text()
    other = write(tmp_path / "a.toml", text.replace("timeseries_decimation = 2", "timeseries_decimation = 4"))
    assert run(["run", str(other), "--out", str(d), "--resume"]) == 2
    assert "output options" in capsys.readouterr().err
    assert run(["run", str(other), "--out", str(tmp_path / "o"), "--reuse", str(first)]) == 0
    captured = capsys.readouterr()
    assert "4 computed now, 0 from earlier parts, 0 taken from" in captured.out
    assert "no finished case taken (its output options" in captured.err
    plain = write(tmp_path / "p.toml", tiny_scenario((250,), ("ideal", "tcud")))
    assert run(["run", str(plain), "--out", str(tmp_path / "plain")]) == 0
    grid = write(tmp_path / "p.toml", tiny_scenario((250,), ("ideal", "tcud"),
                                                   extra=GRID.format(values=[50000, 55000])))  # 50000: its own
    capsys.readouterr()
    assert run(["run", str(grid), "--out", str(tmp_path / "plain"), "--resume"]) == 0
    captured = capsys.readouterr()
    assert "(2 computed now, 2 from earlier parts" in captured.out and "damaged" not in captured.err
    assert run(["run", str(grid), "--out", str(tmp_path / "fresh")]) == 0
    assert_same_tables(tmp_path / "plain", tmp_path / "fresh")
