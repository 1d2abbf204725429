"""``pantosweep run``: output tables, resume after SIGKILL, determinism, failed cases, and
bad input (exit code 2).

The cases are tiny (3 spans, 1 m contact-wire elements, 2 ms steps, a 25 m window) and use
the "numpy" backend, so that every dynamics run takes a fraction of a second.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest

from helpers import SPEEDS, assert_same_tables, write
from helpers import tiny_scenario as scenario
from helpers import run_tables as tables
from sweep.cli.app import run
from sweep.io.parquet import read_provenance

REPO = Path(__file__).resolve().parents[1]


# The reference run (`full_run`, conftest.py): helpers.SPEEDS, 3 methods, one case per batch.


CASE_COLUMNS = [
    "case_id", "speed_kmh", "method", "defect_set", "pantograph_positions_m", "pantograph", "pantograph_offset_m",
    "realisation", "seed", "point", "sample", "status", "error", "target_mean_N", "mean_N", "std_N",
    "stat_max_N", "stat_min_N", "max_N", "min_N", "q1_N", "median_N", "q3_N", "whisker_low_N", "whisker_high_N",
    "contact_loss_pct", "max_uplift_mm", "wall_s",
]


def test_tables_schema_and_provenance(full_run):
    """cases.parquet has one row per case with the documented columns and sane values; the
    time series are a hive dataset by method and speed; psd and comparison are filled; the
    schema metadata carries the scenario text, versions, git commit, arch and settings."""
    scn, out = full_run
    cases = pd.read_parquet(out / "cases.parquet")
    assert list(cases.columns[: len(CASE_COLUMNS)]) == CASE_COLUMNS
    assert len(cases) == 12 and cases["case_id"].is_unique
    assert cases["case_id"].str.fullmatch("[0-9a-f]{16}").all()
    assert (cases["status"] == "ok").all() and (cases["error"] == "").all()
    assert list(cases["method"][:3]) == ["ideal", "tcud", "rigid"]
    assert set(cases["speed_kmh"]) == {float(v) for v in SPEEDS}
    assert (cases["realisation"] == 0).all() and (cases["seed"] == -1).all()
    assert (cases["point"] == 0).all() and (cases["sample"] == -1).all()  # no parameter study
    assert (cases["defect_set"] == "none").all()
    assert (cases["pantograph_positions_m"] == "0").all() and (cases["pantograph"] == 0).all()
    np.testing.assert_allclose(cases["target_mean_N"], 0.00097 * cases["speed_kmh"] ** 2 + 70)
    # The tuned static force is the target; the dynamic mean stays near it.
    assert ((cases["mean_N"] - cases["target_mean_N"]).abs() < 0.15 * cases["target_mean_N"]).all()
    assert (cases["max_N"] >= cases["q3_N"]).all() and (cases["q1_N"] >= cases["min_N"]).all()
    # One steady arm (50 m) lies in the window: it is lifted by the passing pantograph.
    assert (cases["max_uplift_mm"] > 1.0).all() and (cases["max_uplift_mm"] < 200.0).all()
    assert (cases["wall_s"] > 0).all()
    # The methods differ (the record's irregularity is seen by tcud and rigid).
    at300 = cases[cases["speed_kmh"] == 300].set_index("method")
    assert at300.loc["tcud", "std_N"] != at300.loc["ideal", "std_N"]
    assert at300.loc["rigid", "std_N"] != at300.loc["ideal", "std_N"]

    ts = pd.read_parquet(out / "timeseries")
    assert {"case_id", "defect_set", "pantograph", "x_m", "t_s", "force_N", "force_filtered_N", "head_z_m", "method",
            "speed_kmh"} == set(ts.columns)
    assert set(ts["case_id"]) == set(cases["case_id"])
    one = ts[ts["case_id"] == cases["case_id"][0]].sort_values("t_s")
    assert one["x_m"].iloc[0] == pytest.approx(30.0)  # window start - lead_m
    assert one["t_s"].diff().iloc[1:].to_numpy() == pytest.approx(0.004)  # dt 2 ms, decimation 2
    assert one["head_z_m"].iloc[0] == 0.0  # head displacement from its static position
    dataset = ds.dataset(out / "timeseries", partitioning="hive")
    assert {"method", "speed_kmh"} <= set(dataset.schema.names)
    for c in cases.itertuples():
        assert (out / "timeseries" / f"method={c.method}" / f"speed_kmh={c.speed_kmh:g}" / f"{c.case_id}.parquet").exists()

    psd = pd.read_parquet(out / "psd.parquet")
    assert list(psd.columns) == ["case_id", "defect_set", "point", "sample", "pantograph", "frequency_per_m", "psd"]
    assert set(psd["case_id"]) == set(cases["case_id"]) and (psd["psd"] >= 0).all()

    comp = pd.read_parquet(out / "comparison.parquet")
    pairs = comp[comp["level"] == "pair"]
    assert len(pairs) == 4 * 2 * 3  # speeds x comparisons x quantities
    assert set(pairs["case_id_a"]) | set(pairs["case_id_b"]) == set(cases["case_id"])
    assert len(comp[comp["level"] == "speed"]) == 4 * 2 * 3

    for name in ("cases.parquet", "psd.parquet", "comparison.parquet"):
        prov = read_provenance(out / name)
        assert prov["scenario_text"] == scn.read_text() and prov["arch"] == "cpu"
        assert prov["versions"]["numpy"] and "git_commit" in prov
        assert prov["settings"]["dynamics"]["time_step_s"] == 0.002
    assert not list(out.rglob(".tmp-*"))
    assert (out / "run.json").stat().st_mode == (out / "cases.parquet").stat().st_mode  # not mkstemp's 0600


def test_table_statistics_match_an_independent_evaluation(tmp_path):
    """The statistics in cases.parquet equal those computed here, independently of
    `sweep.stats`, from the run's own undecimated time series: a 4th-order Butterworth
    designed with scipy at 20 Hz / (sqrt(2) - 1)^(1/8) (the -3 dB convention), applied
    forward and backward, over the window's samples; mean, sigma (ddof 0), max, min,
    mean + 3 sigma, and the unfiltered force's contact loss."""
    from scipy import signal as sps

    scn = write(tmp_path / "s.toml", scenario((300,), methods=("ideal", "tcud"), extra="").replace(
        "timeseries_decimation = 2", "timeseries_decimation = 1"))
    out = tmp_path / "out"
    assert run(["run", str(scn), "--out", str(out)]) == 0
    cases = pd.read_parquet(out / "cases.parquet").set_index("case_id")
    ts = pd.read_parquet(out / "timeseries")
    sos = sps.butter(4, 20.0 / (np.sqrt(2.0) - 1.0) ** (1.0 / 8.0), fs=1.0 / 0.002, output="sos")
    for cid, g in ts.groupby("case_id", observed=True):
        g = g.sort_values("t_s")
        f = sps.sosfiltfilt(sos, g["force_N"].to_numpy())
        win = (g["x_m"] >= 45.0) & (g["x_m"] <= 70.0)
        fw = f[win.to_numpy()]
        row = cases.loc[cid]
        for q, v in (("mean_N", fw.mean()), ("std_N", fw.std()), ("max_N", fw.max()), ("min_N", fw.min()),
                     ("stat_max_N", fw.mean() + 3 * fw.std())):
            assert row[q] == pytest.approx(v, rel=1e-12, abs=1e-9), q
        assert row["contact_loss_pct"] == 100 * np.mean(g["force_N"].to_numpy()[win.to_numpy()] <= 0)
        assert row["n_samples"] == win.sum()
        np.testing.assert_allclose(g["force_filtered_N"], f, rtol=0, atol=1e-9)


def test_resume_after_sigkill_computes_only_missing_cases(full_run, tmp_path, capsys):
    """A run with 2 worker processes is SIGKILLed (the parent only) after its third case:
    its workers exit by themselves, --resume computes exactly the missing cases and leaves
    the finished parts untouched, and every table equals the uninterrupted run's."""
    _, full_out = full_run
    scn = write(tmp_path / "copy.toml", scenario(SPEEDS, batch_cases=1))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-c", "from sweep.cli.app import main; main()", "run", str(scn), "--out", str(out),
         "--workers", "2"],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "parts").glob("*.case.parquet"))) < 3:
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        # The pool's workers notice their parent is gone.
        for _ in range(100):
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            pytest.fail("worker processes survived their parent")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass

    parts = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "parts").glob("*.case.parquet")}
    n_done = len(parts)
    assert 3 <= n_done < 12
    assert not (out / "cases.parquet").exists()
    capsys.readouterr()
    assert run(["run", str(scn), "--out", str(out), "--resume"]) == 0
    printed = capsys.readouterr().out
    assert f"{12 - n_done} computed now, {n_done} from earlier parts" in printed
    for name, stat in parts.items():
        p = out / "parts" / name
        assert (p.stat().st_ino, p.stat().st_mtime_ns) == stat, f"{name} was rewritten"
    assert_same_tables(out, full_out)
    assert not list(out.rglob(".tmp-*"))

    # Resuming a finished run computes nothing; a stray temporary file is cleaned up.
    (out / "parts" / ".tmp-x.case.parquet-abc").write_bytes(b"half")
    assert run(["run", str(scn), "--out", str(out), "--resume"]) == 0
    assert "0 computed now, 12 from earlier parts" in capsys.readouterr().out
    assert not list(out.rglob(".tmp-*"))


def test_finished_cases_are_never_deleted_silently(tmp_path, capsys):
    """The same scenario run again into its own directory without --resume is refused (exit
    2, the directory untouched); --overwrite starts it over, says how many cases it removes,
    computes everything again and gives identical tables; --resume with --overwrite is bad
    input."""
    scn = write(tmp_path / "s.toml", scenario((270,), ("ideal", "rigid")))
    first, again = tmp_path / "first", tmp_path / "again"
    assert run(["run", str(scn), "--out", str(first)]) == 0
    assert run(["run", str(scn), "--out", str(again)]) == 0
    def files():  # every file of the run but the lock (taken and released by the refused run)
        return {p: p.stat().st_mtime_ns for p in again.rglob("*") if p.is_file() and p.name != ".pantosweep.lock"}

    before = files()
    capsys.readouterr()
    assert run(["run", str(scn), "--out", str(again)]) == 2
    err = capsys.readouterr().err
    assert f"{again} holds 2 finished cases of this scenario: add --resume to continue them, or --overwrite " \
        "to start over" in err
    assert files() == before
    assert run(["run", str(scn), "--out", str(again), "--overwrite"]) == 0
    out = capsys.readouterr()
    assert "--overwrite: removed 2 finished cases of scenario" in out.err
    assert "2 computed now, 0 from earlier parts" in out.out
    assert_same_tables(again, first)
    assert run(["run", str(scn), "--out", str(again), "--overwrite", "--resume"]) == 2
    assert "--resume and --overwrite: choose one" in capsys.readouterr().err


def test_stochastic_ideal_shared_across_realisations(tmp_path, capsys):
    """Stochastic realisations: ideal does not see the irregularity, so its cases of every
    realisation share one computation (own ids, rows and time series, equal statistics);
    tcud differs per realisation. A shared case whose part is lost is restored by --resume
    from its twin without computing."""
    stochastic = scenario((280,), ("ideal", "tcud")).replace(
        'source = "record"', 'source = "stochastic"\nn_realisations = 2\nseed = 11')
    scn = write(tmp_path / "s.toml", stochastic)
    out = tmp_path / "out"
    assert run(["run", str(scn), "--out", str(out)]) == 0
    assert "4 cases: 4 ok, 0 failed (3 computed now" in capsys.readouterr().out
    cases = pd.read_parquet(out / "cases.parquet")
    assert list(zip(cases["method"], cases["realisation"])) == [("ideal", 0), ("tcud", 0), ("ideal", 1), ("tcud", 1)]
    assert (cases["seed"] == 11).all() and cases["case_id"].is_unique
    ideal, tcud = cases[cases["method"] == "ideal"], cases[cases["method"] == "tcud"]
    assert ideal["std_N"].nunique() == 1 and tcud["std_N"].nunique() == 2
    ts = pd.read_parquet(out / "timeseries")
    assert set(ts["case_id"]) == set(cases["case_id"])
    before = tables(out)
    (out / "parts" / f"{ideal['case_id'].iloc[1]}.case.parquet").unlink()
    assert run(["run", str(scn), "--out", str(out), "--resume"]) == 0
    assert "0 computed now, 3 from earlier parts" in capsys.readouterr().out
    after = tables(out)
    for name in before:
        pd.testing.assert_frame_equal(after[name], before[name], check_exact=True, obj=name)


def test_failed_geometry_is_recorded_while_the_others_finish(tmp_path, capsys):
    """An irregularity no dropper can hold (0.2 m zig-zag every 10 m): TCUD of the irregular
    geometry fails, so the tcud case is recorded as failed with the error; ideal and rigid
    (the nominal geometry) finish; the exit code is 1 and the comparison skips the pair."""
    x = np.arange(-60.0, 220.01, 0.1)
    rec = tmp_path / "zigzag.csv"
    pd.DataFrame({"chainage_m": np.round(x, 1), "irregularity_m": 0.2 * np.sin(2 * np.pi * x / 20.0)}).to_csv(
        rec, index=False)
    scn = write(tmp_path / "s.toml", scenario((250,), record=rec.as_posix()))
    out = tmp_path / "out"
    assert run(["run", str(scn), "--out", str(out)]) == 1
    cases = pd.read_parquet(out / "cases.parquet").set_index("method")
    assert cases.loc["tcud", "status"] == "failed"
    assert "InfeasibleTargetError" in cases.loc["tcud", "error"] and "dropper" in cases.loc["tcud", "error"]
    assert np.isnan(cases.loc["tcud", "std_N"])
    assert (cases.loc[["ideal", "rigid"], "status"] == "ok").all()
    assert (cases.loc[["ideal", "rigid"], "std_N"] > 0).all()
    comp = pd.read_parquet(out / "comparison.parquet")
    assert comp.empty  # both pairs involve tcud
    assert "1 failed" in capsys.readouterr().out


def test_backend_error_fails_its_batch_only(tmp_path, monkeypatch, capsys):
    """A backend that raises for one batch (monkeypatched) fails that batch's cases with the
    error; the other batches finish and --resume does not recompute the failed cases."""
    import sweep.dynamics.batch as dyn_batch

    real = dyn_batch.run_cases

    def flaky(specs, **kw):
        if any(s.speed_kmh == 250 for s in specs):
            raise RuntimeError("backend exploded")
        return real(specs, **kw)

    monkeypatch.setattr(dyn_batch, "run_cases", flaky)
    scn = write(tmp_path / "s.toml", scenario((250, 300), ("ideal",), batch_cases=1))
    out = tmp_path / "out"
    assert run(["run", str(scn), "--out", str(out)]) == 1
    cases = pd.read_parquet(out / "cases.parquet").set_index("speed_kmh")
    assert cases.loc[250.0, "status"] == "failed" and "RuntimeError: backend exploded" in cases.loc[250.0, "error"]
    assert cases.loc[300.0, "status"] == "ok"
    assert not (out / "timeseries" / "method=ideal" / "speed_kmh=250").exists()
    monkeypatch.setattr(dyn_batch, "run_cases", real)
    capsys.readouterr()
    assert run(["run", str(scn), "--out", str(out), "--resume"]) == 1
    assert "0 computed now, 2 from earlier parts" in capsys.readouterr().out
    assert pd.read_parquet(out / "cases.parquet").set_index("speed_kmh").loc[250.0, "status"] == "failed"


BAD = [
    ("[dynamics]\nbackend = \"numpy\"", "[dynamics]\nbackend = \"gpu\"", "dynamics.backend = 'gpu'",
     "one of 'taichi', 'numpy', 'reference'"),
    # an unknown key ("dynamics.time_step: unknown key; did you mean time_step_s?"): tests/test_cli_keys.py
    ("methods = ['ideal', 'tcud', 'rigid']", "methods = ['ideal', 'linear']", "sweep.methods[1] = 'linear'",
     "one of 'ideal', 'tcud', 'rigid'"),
    ("window_m = [45, 70]", "window_m = [45, 150]", "analysis.window_m = [45.0, 150.0]", "inside the anchors"),
    ("window_m = [45, 70]", "window_m = [70, 45]", "analysis.window_m = [70, 45]", "end > start"),
    ("speeds_kmh = [250]", "speeds_kmh = [-250]", "sweep.speeds_kmh[0] = -250", "a number > 0"),
    ("speeds_kmh = [250]", "speeds_kmh = [250]\n[pantograph]\nmean_force_target = 'en50318'",
     "pantograph.mean_force_target = 'en50318'", "'en50367_ac', 'tsi_ac' or a number > 0"),
    ("timeseries_decimation = 2", "timeseries_decimation = 0", "output.timeseries_decimation = 0", "an integer > 0"),
]


@pytest.mark.parametrize("old, new, key_value, expected", BAD, ids=[b[2].split(" ")[0] for b in BAD])
def test_bad_scenario_exits_2_naming_the_key(tmp_path, capsys, old, new, key_value, expected):
    """One line naming the file, the key, the value and what was expected; exit code 2;
    nothing computed."""
    text = scenario((250,))
    assert old in text
    scn = write(tmp_path / "bad.toml", text.replace(old, new))
    assert run(["run", str(scn), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{scn}: {key_value}: expected" in err and expected in err
    assert not (tmp_path / "out" / "parts").exists()


def test_directory_of_another_scenario_or_bad_options_exit_2(full_run, tmp_path, capsys):
    """A non-empty --out holding another scenario's run (with or without --resume), or
    holding no run at all, is refused with exit 2 and left untouched; so are a bad --arch
    and --workers."""
    _, full_out = full_run
    other = write(tmp_path / "other.toml", scenario((250,)))
    before = sorted(p.name for p in (full_out / "parts").iterdir())
    for extra, says in (([], "holds a run of another scenario"),
                        (["--resume"], "continues a run only when it adds to it")):  # its cases differ
        assert run(["run", str(other), "--out", str(full_out), *extra]) == 2
        assert says in capsys.readouterr().err
    assert sorted(p.name for p in (full_out / "parts").iterdir()) == before
    assert (full_out / "cases.parquet").exists()
    stranger = tmp_path / "stranger"
    write(stranger / "notes.txt", "mine")
    assert run(["run", str(other), "--out", str(stranger)]) == 2
    assert "holds no pantosweep run" in capsys.readouterr().err
    assert [p.name for p in stranger.iterdir()] == ["notes.txt"]
    assert run(["run", str(other), "--out", str(tmp_path / "o"), "--arch", "gpu"]) == 2
    assert "--arch = 'gpu'" in capsys.readouterr().err
    assert run(["run", str(other), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2


def test_cuda_without_a_gpu_exits_2_before_any_case(tmp_path, capsys):
    """--arch cuda with the taichi backend where CUDA cannot be used: exit 2 naming --arch,
    nothing written (skipped where a CUDA device is present)."""
    from sweep.run.backend_setup import probe_cuda
    from sweep.errors import InputError

    try:
        probe_cuda()
        pytest.skip("a CUDA device is present")
    except InputError:
        pass
    scn = write(tmp_path / "s.toml", scenario((250,)).replace('backend = "numpy"', 'backend = "taichi"'))
    out = tmp_path / "o"
    assert run(["run", str(scn), "--out", str(out), "--arch", "cuda"]) == 2
    assert "--arch = 'cuda'" in capsys.readouterr().err
    assert not out.exists()
