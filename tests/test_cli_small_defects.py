"""Smaller defects found by a trial run as a new user, each with a test that
failed before its fix: one line and exit 2 for bad input, counts that add up."""

from __future__ import annotations

import re

from helpers import tiny_scenario, write

from sweep.cli.app import run


def test_out_naming_a_file_is_one_line_and_exit_2(tmp_path, capsys):
    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal",)))
    (tmp_path / "afile").write_text("x")
    assert run(["run", str(scn), "--out", str(tmp_path / "afile")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {tmp_path / 'afile'}: --out names a file, expected a directory (new, empty or of a run)"
    assert (tmp_path / "afile").read_text() == "x"


def test_a_misspelt_required_section_gets_did_you_mean(tmp_path, capsys):
    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal",)).replace("[catenary]", "[catenery]"))
    assert run(["plan", str(scn), "--no-calibrate"]) == 2
    assert "catenery: unknown key; did you mean catenary?" in capsys.readouterr().err


def test_an_empty_grid_list_says_what_is_expected(tmp_path, capsys):
    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal",), extra='[sweep.grid]\n"dynamics.time_step_s" = []\n'))
    assert run(["plan", str(scn), "--no-calibrate"]) == 2
    err = capsys.readouterr().err
    assert 'sweep.grid."dynamics.time_step_s" = []: expected a non-empty list of values' in err
    assert "type dict" not in err


def test_the_plans_dimensions_add_up_and_one_case_is_singular(tmp_path, capsys):
    """A Morris design repeats points across its trajectories: the product of the
    dimensions is what the line says, with the distinct cases beside it; batches of one
    case say "case"."""
    sample = """
[sweep.sample]
design = "morris"
n = 4
seed = 1
[sweep.sample.parameters."dynamics.contact_stiffness_N_m"]
distribution = "uniform"
low = 40000
high = 60000
[sweep.sample.parameters."pantograph.mass_kg[0]"]
distribution = "uniform"
low = 0.9
high = 1.1
relative = true
"""
    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal", "tcud"), extra=sample, batch_cases=1))
    assert run(["plan", str(scn), "--no-calibrate"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("dimensions"))
    factors = [int(x) for x in re.search(r"dimensions\s+([\d x]+) =", line).group(1).split(" x ")]
    product = 1
    for f in factors:
        product *= f
    n_cases = int(re.search(r"cases\s+(\d+) \(", out).group(1))
    assert f"= {product} cases" in line
    assert (f", {n_cases} distinct" in line) == (n_cases != product)
    assert "(1 case each)" in out and "(1 cases each)" not in out


def test_overwrite_says_it_discards_a_stopped_batchs_state(tmp_path, capsys):
    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal",)))
    out = tmp_path / "out"
    assert run(["run", str(scn), "--out", str(out)]) == 0
    (out / "parts" / "suspended").mkdir()
    (out / "parts" / "suspended" / "0123456789abcdef.npz").write_bytes(b"")
    capsys.readouterr()
    assert run(["run", str(scn), "--out", str(out), "--overwrite"]) == 0
    assert "--overwrite: removed 1 finished case and the saved state of 1 stopped batch of scenario" in \
        capsys.readouterr().err


def test_the_summary_does_not_truncate_grid_key_headers(tmp_path, capsys):
    key = "catenary.contact_wire.tension_N"
    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal",), extra=f'[sweep.grid]\n"{key}" = [24000, 27000]\n'))
    assert run(["run", str(scn), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert key in out and "…" not in out


def test_the_report_of_a_stopped_run_says_resume_it(tmp_path, capsys):
    """A run directory without tables but with a run.json and finished parts (a run that
    was stopped): report, summary and sensitivity say how to continue it."""
    import shutil

    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal",)))
    out = tmp_path / "out"
    assert run(["run", str(scn), "--out", str(out)]) == 0
    for name in ("cases.parquet", "psd.parquet", "comparison.parquet"):
        (out / name).unlink()
    capsys.readouterr()
    assert run(["report", str(out)]) == 2
    err = capsys.readouterr().err
    assert "has not finished (1 finished case kept; the tables are written when it does): continue it with " \
           f"`pantosweep run {scn.resolve()} --out {out} --resume`" in err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert run(["report", str(empty)]) == 2
    assert "no cases.parquet; expected the output directory" in capsys.readouterr().err
    shutil.rmtree(empty)


def test_the_bar_says_what_it_prepares_and_its_eta_is_the_runs_pace():
    """Before the first chunk the bar says it is preparing (no ETA); the ETA is the steps
    left at the pace since the first chunk, the time between chunks included (a rate
    measured within chunks was about 2x short); a resume with nothing left is a full bar."""
    from sweep.cli.run import _RichProgress

    now = [0.0]
    bar = _RichProgress(clock=lambda: now[0])
    bar.start(total=4, completed=0, steps_total=1000, steps_done=0)
    bar.static_states(2)
    task = bar.bar.tasks[0]
    assert "preparing" in task.fields["states"] and task.fields["eta"] == "-:--:--"
    now[0] = 8.0  # the compile and the first static state
    bar.steps(100)  # the first chunk: the pace starts here
    assert "preparing" not in task.fields["states"] and task.fields["eta"] == "-:--:--"
    now[0] = 18.0
    bar.steps(100)  # 100 steps in 10 s, a TCUD included: 800 left take 80 s
    assert bar.eta_s() == 80.0 and task.fields["eta"] == "0:01:20"
    bar.stop()
    done = _RichProgress()
    done.start(total=9, completed=9, steps_total=0, steps_done=0)
    t = done.bar.tasks[0]
    assert t.completed == t.total and t.fields["eta"] == "0:00:00" and "preparing" not in t.fields["states"]
    done.stop()
