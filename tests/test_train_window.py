"""The default analysis window with trains of several pantographs (`sweep.study.plan`, module
docstring "Default window with trains"), what the errors say fits, and the error for an
input file whose relative path no longer points at it (a copied scenario)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from helpers import RECORD, write

from sweep.cli.app import run
from sweep.errors import ScenarioError
from sweep.study.plan import build_plan
from sweep.scenario.loader import load_scenario

REPO = Path(__file__).resolve().parents[1]
# The paper's span pattern (m): supports of 14 spans at 0, 50, 105, 153, 205, 250, 305, 355,
# 397, 450, 500, 550, 605, 653, 705 m.
SUPPORTS_14 = (0.0, 50.0, 105.0, 153.0, 205.0, 250.0, 305.0, 355.0, 397.0, 450.0, 500.0, 550.0, 605.0, 653.0,
               705.0)


def paper(tmp_path: Path, n_spans: int = 14, pantograph: str = "", sweep: str = "", analysis: str = "",
          name: str = "s.toml") -> Path:
    return write(tmp_path / name, f"""
[catenary]
preset = "paper"
n_spans = {n_spans}
[irregularity]
source = "record"
record = "{RECORD}"
[pantograph]
{pantograph}
[sweep]
speeds_kmh = [300]
{sweep}
[dynamics]
backend = "numpy"
[analysis]
lead_m = 50.0
{analysis}
""")


def plan_of(path: Path):
    return build_plan(load_scenario(path))


def test_two_pantographs_200_m_apart_get_a_default_window_that_fits(tmp_path):
    """[0, 200] on 14 spans: support[2] .. support[-3] (105 .. 605 m) would start the
    trailing pantograph at -145 m; the window moves in to the first support with 250 m
    (lead_m + 200 m) before it and the last with 250 m after it."""
    plan = plan_of(paper(tmp_path, pantograph="positions_m = [0, 200]"))
    assert plan.window_m == (305.0, 450.0)
    assert (plan.start_x_m, plan.end_x_m) == (255.0, 500.0)
    assert plan.trains == ((0.0, 200.0),)
    assert 0.0 < plan.start_x_m - 200.0 and plan.end_x_m + 200.0 < SUPPORTS_14[-1]
    # the supports one further out would not do
    assert not 0.0 < SUPPORTS_14[4] - 50.0 - 200.0 and not SUPPORTS_14[10] + 50.0 + 200.0 < SUPPORTS_14[-1]


def test_the_longest_train_of_the_sweep_sets_the_window_for_all(tmp_path):
    trains = "pantograph_positions_m = [[0], [0, 100], [0, 200]]"
    plan = plan_of(paper(tmp_path, sweep=trains))
    assert plan.window_m == (305.0, 450.0) and len(plan.trains) == 3
    plan = plan_of(paper(tmp_path, sweep="pantograph_positions_m = [[0], [0, 40]]"))
    assert plan.window_m == (105.0, 605.0)  # 50 + 40 m fit in two spans: the one-pantograph window


@pytest.mark.parametrize("path", ["scenarios/quick.toml", "scenarios/paper.toml", "scenarios/defects.toml",
                                  "scenarios/paper_record_14_spans.toml"])
def test_one_pantograph_windows_are_unchanged(path):
    """The default window of one pantograph is support[2] .. support[-3], as before (the
    case ids hash it); a given window is kept as given."""
    scn = load_scenario(REPO / path)
    plan = build_plan(scn)
    sx = scn.catenary.support_x_m
    if scn.analysis.window_m is None:
        assert plan.window_m == (float(sx[2]), float(sx[-3]))
    else:
        assert plan.window_m == tuple(float(x) for x in scn.analysis.window_m)
    assert (plan.start_x_m, plan.end_x_m) == (plan.window_m[0] - scn.analysis.lead_m,
                                              plan.window_m[1] + scn.analysis.lead_m)


def test_known_windows_stay_bitwise():
    assert build_plan(load_scenario(REPO / "scenarios/quick.toml")).window_m == (105.0, 250.0)
    assert build_plan(load_scenario(REPO / "scenarios/paper.toml")).window_m == (350.0, 1148.0)


def test_one_pantograph_default_window_on_14_spans(tmp_path):
    for text in ("", "positions_m = [0]"):
        plan = plan_of(paper(tmp_path, pantograph=text))
        assert plan.window_m == (SUPPORTS_14[2], SUPPORTS_14[-3]) == (105.0, 605.0)


def test_a_train_too_long_for_the_section_names_the_spans_it_needs(tmp_path):
    """[0, 400] needs 450 m before and after the window: 21 spans of the paper's pattern
    (window 500 .. 550 m on 0 .. 1050 m); 20 are not enough."""
    with pytest.raises(ScenarioError) as err:
        plan_of(paper(tmp_path, pantograph="positions_m = [0, 400]"))
    e = err.value
    assert e.key == "pantograph.positions_m" and e.value == [0.0, 400.0]
    assert "default window" in e.expected and "21 spans (catenary.n_spans = 21; the catenary has 14)" in e.expected
    assert "\n" not in str(e) and str(e).startswith(f"{(tmp_path / 's.toml').resolve()}: pantograph.positions_m = ")
    assert plan_of(paper(tmp_path, n_spans=21, pantograph="positions_m = [0, 400]")).window_m == (500.0, 550.0)
    with pytest.raises(ScenarioError, match="21 spans"):
        plan_of(paper(tmp_path, n_spans=20, pantograph="positions_m = [0, 400]"))


def test_a_sweep_train_too_long_is_named_by_its_index(tmp_path):
    """[0, 300] on 14 spans: no support-to-support window; 15 spans, or a window strictly
    inside (350, 355) m."""
    with pytest.raises(ScenarioError) as err:
        plan_of(paper(tmp_path, sweep="pantograph_positions_m = [[0], [0, 100], [0, 300]]"))
    e = err.value
    assert e.key == "sweep.pantograph_positions_m[2]" and e.value == [0.0, 300.0]
    assert "15 spans (catenary.n_spans = 15" in e.expected and "strictly inside (350, 355) m" in e.expected
    assert plan_of(paper(tmp_path, sweep="pantograph_positions_m = [[0], [0, 300]]",
                         analysis="window_m = [351, 354]")).window_m == (351.0, 354.0)


def test_a_given_window_that_a_train_does_not_fit_says_what_would(tmp_path):
    """A given window is kept; where a train does not fit it the message gives the largest
    window that does, or the spans the default window needs."""
    with pytest.raises(ScenarioError) as err:
        plan_of(paper(tmp_path, n_spans=26, pantograph="positions_m = [0, 400]", analysis="window_m = [300, 600]"))
    e = err.value
    assert e.key == "pantograph.positions_m"
    assert "would start at -150 m" in e.expected and "strictly inside (450, 855) m" in e.expected
    assert "the default window on the catenary's 26 spans" in e.expected
    plan = plan_of(paper(tmp_path, n_spans=26, pantograph="positions_m = [0, 400]", analysis="window_m = [451, 854]"))
    assert plan.window_m == (451.0, 854.0)
    with pytest.raises(ScenarioError) as err:
        plan_of(paper(tmp_path, pantograph="positions_m = [0, 400]", analysis="window_m = [500, 600]"))
    assert "no analysis.window_m fits this train on these 14 spans" in err.value.expected
    assert "21 spans (catenary.n_spans = 21" in err.value.expected
    # a window outside the lead-in already: the train's largest window too
    with pytest.raises(ScenarioError) as err:
        plan_of(paper(tmp_path, pantograph="positions_m = [0, 200]", analysis="window_m = [20, 600]"))
    assert err.value.key == "analysis.window_m" and "strictly inside (250, 455) m" in err.value.expected


def test_the_cli_exits_2_with_one_line(tmp_path, capsys):
    scn = paper(tmp_path, pantograph="positions_m = [0, 400]")
    assert run(["run", str(scn), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "pantograph.positions_m = [0.0, 400.0]" in err and "catenary.n_spans = 21" in err
    assert not (tmp_path / "out" / "parts").exists()


# --- input files of a copied scenario ------------------------------------------------------

def test_a_copied_scenario_whose_record_path_breaks(tmp_path):
    """scenarios/quick.toml copied elsewhere: its ../data/ record is not there; the error
    names the key, the value, the path it looked at, and says paths are relative to the
    scenario file."""
    copy = tmp_path / "elsewhere"
    copy.mkdir()
    shutil.copy(REPO / "scenarios/quick.toml", copy / "quick.toml")
    with pytest.raises(ScenarioError) as err:
        plan_of(copy / "quick.toml")
    e = err.value
    assert e.key == "irregularity.record" and e.value == "../data/synthetic_contact_wire_record.csv"
    assert str(tmp_path / "data" / "synthetic_contact_wire_record.csv") in e.expected
    assert "not found" in e.expected and "(paths are relative to the scenario file)" in e.expected
    assert "\n" not in str(e)
    # the same file next to the copy: it runs the same plan
    (tmp_path / "data").mkdir()
    shutil.copy(REPO / "data/synthetic_contact_wire_record.csv", tmp_path / "data")
    assert plan_of(copy / "quick.toml").input_files_sha256 == plan_of(REPO / "scenarios/quick.toml").input_files_sha256


def test_psd_model_file_and_absolute_paths(tmp_path):
    """A stochastic model's psd_model_file (its record is not read then), an absolute path
    (no note: it is relative to nothing) and a directory."""
    base = paper(tmp_path).read_text()
    stochastic = base.replace('source = "record"', 'source = "stochastic"').replace(
        f'record = "{RECORD}"', f'record = "gone.csv"\npsd_model_file = "../models/m.json"')
    with pytest.raises(ScenarioError) as err:
        plan_of(write(tmp_path / "scn" / "mc.toml", stochastic))
    e = err.value
    assert e.key == "irregularity.psd_model_file" and e.value == "../models/m.json"
    assert str(tmp_path / "models" / "m.json") in e.expected
    assert "not found" in e.expected and "(paths are relative to the scenario file)" in e.expected
    missing = (tmp_path / "nope.csv").as_posix()
    with pytest.raises(ScenarioError) as err:
        plan_of(write(tmp_path / "abs.toml", base.replace(RECORD, missing)))
    assert err.value.key == "irregularity.record" and f"({missing}: not found)" in err.value.expected
    assert "relative" not in err.value.expected
    (tmp_path / "d.csv").mkdir()
    with pytest.raises(ScenarioError, match=r"d\.csv: a directory\) \(paths are relative"):
        plan_of(write(tmp_path / "dir.toml", base.replace(RECORD, "d.csv")))


def test_source_none_reads_no_file(tmp_path):
    text = paper(tmp_path).read_text().replace('source = "record"', 'source = "none"').replace(RECORD, "gone.csv")
    assert plan_of(write(tmp_path / "none.toml", text)).input_files_sha256 == {}
