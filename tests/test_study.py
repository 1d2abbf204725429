"""Parameter studies (`sweep.study`): grid and sampled dimensions of a sweep.

A grid point is the scenario with the value written into the file (same ids, same results
bit for bit); samples are reproducible; static states are shared where the parameters
leave them unchanged; bad input is one line and exit code 2."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pandas as pd
import pytest

from helpers import run_tables, tiny_scenario, write
from sweep.cli.app import run
from sweep.errors import ScenarioError
from sweep.pantograph.presets import pantograph_preset
from sweep.run import worker
from sweep.run.driver import run_sweep
from sweep.study.plan import build_plan
from sweep.scenario import load_scenario
from sweep.study.points import build_study

TENSION = "catenary.contact_wire.tension_N"
HEAD_MASS = "pantograph.mass_kg[0]"


def _study_scenario(tmp_path, name: str, tables: str, speeds=(250,), methods=("ideal", "tcud", "rigid"), **kw):
    return write(tmp_path / f"{name}.toml", tiny_scenario(speeds, methods, extra=tables, **kw))


def _without(df: pd.DataFrame, columns) -> pd.DataFrame:
    return df.drop(columns=[c for c in columns if c in df.columns]).reset_index(drop=True)


def test_grid_point_is_the_scenario_with_the_value_written_in(tmp_path):
    """A one-key grid gives, bit for bit, the rows, ids, PSD, comparison and time series of
    separate runs with each value written in the file."""
    values = [24000, 30000]
    grid = _study_scenario(tmp_path, "grid", f'[sweep.grid]\n"{TENSION}" = {values}', speeds=(250, 300))
    run_sweep(grid, tmp_path / "grid_out")
    g = run_tables(tmp_path / "grid_out")
    study_cols = ["point", "sample", TENSION]
    assert g["cases"][TENSION].dtype == np.int64 and g["timeseries"][TENSION].notna().all()
    for j, v in enumerate(values):
        one = _study_scenario(tmp_path, f"one{j}", f"[catenary.contact_wire]\ntension_N = {v}", speeds=(250, 300))
        run_sweep(one, tmp_path / f"one{j}_out")
        s = run_tables(tmp_path / f"one{j}_out")
        rows = g["cases"][g["cases"]["point"] == j]
        assert (rows[TENSION] == v).all()
        ids = set(rows["case_id"])
        pd.testing.assert_frame_equal(_without(rows, study_cols), _without(s["cases"], study_cols), check_exact=True)
        for name in ("psd", "timeseries"):
            mine = g[name][g[name]["case_id"].isin(ids)]
            pd.testing.assert_frame_equal(_without(mine, study_cols), _without(s[name], study_cols),
                                          check_exact=True, obj=name)
        comp = g["comparison"][g["comparison"]["point"] == j]
        pd.testing.assert_frame_equal(_without(comp, study_cols), _without(s["comparison"], study_cols),
                                      check_exact=True, obj="comparison")


def test_grid_is_a_product_and_shares_cases_a_key_does_not_change(tmp_path, capsys):
    """Two keys make a cartesian product (the last fastest); under an irregularity key the
    ideal cases are the same case at every point: computed once, a row per point, and their
    time series leave the key null (they do not depend on it)."""
    text = (f'[sweep.grid]\n"irregularity.cutoff_per_m" = [0.1, 0.13]\n"{HEAD_MASS}" = [6.0, 7.0]')
    scn = _study_scenario(tmp_path, "g", text, methods=("ideal", "tcud"))
    s = run_sweep(scn, tmp_path / "out")
    cases = pd.read_parquet(tmp_path / "out" / "cases.parquet")
    assert s.n_points == 4 and len(cases) == 8
    assert cases.drop_duplicates("point")[["irregularity.cutoff_per_m", HEAD_MASS]].values.tolist() == [
        [0.1, 6.0], [0.1, 7.0], [0.13, 6.0], [0.13, 7.0]]
    ideal = cases[cases["method"] == "ideal"]
    assert ideal["case_id"].nunique() == 2  # one per head mass: the cut-off does not change them
    assert s.n_cases == 6 and s.n_computed == 6
    ts = pd.read_parquet(tmp_path / "out" / "timeseries").drop_duplicates("case_id").set_index("case_id")
    for i, c in cases.iterrows():
        key = ts.loc[c["case_id"], "irregularity.cutoff_per_m"]
        assert pd.isna(key) if c["method"] == "ideal" else key == c["irregularity.cutoff_per_m"]
        assert ts.loc[c["case_id"], HEAD_MASS] == c[HEAD_MASS]
    comp = pd.read_parquet(tmp_path / "out" / "comparison.parquet")
    assert sorted(comp["point"].unique()) == [0, 1, 2, 3]
    pair = comp[(comp["level"] == "pair") & (comp["quantity"] == "delta_std_pct")]
    by_id = cases.set_index(["point", "method"])["case_id"]
    for r in pair.itertuples():  # each pair lies within its point
        assert r.case_id_a == by_id[(r.point, "tcud")] and r.case_id_b == by_id[(r.point, "ideal")]


def _sample_table(parameters: str, design="random", n=4, seed=7, extra="") -> str:
    return f"[sweep.sample]\ndesign = \"{design}\"\nn = {n}\nseed = {seed}\n{extra}\n{parameters}"


PANTOGRAPH_ONLY = f"""
[sweep.sample.parameters."{HEAD_MASS}"]
distribution = "uniform"
low = 0.9
high = 1.1
relative = true
[sweep.sample.parameters."dynamics.contact_stiffness_N_m"]
distribution = "normal"
mean = 50000
std = 4000
"""

TENSIONS = f"""
[sweep.sample.parameters."{TENSION}"]
distribution = "truncnormal"
mean = 27000
std = 2000
low = 23000
high = 31000
"""


def _count_solves(monkeypatch) -> list:
    calls = []
    real = worker.solve_static_state
    monkeypatch.setattr(worker, "_states", OrderedDict())  # nothing left from other tests

    def spy(*args, **kw):
        calls.append(args)
        return real(*args, **kw)

    monkeypatch.setattr(worker, "solve_static_state", spy)
    return calls


def test_static_states_are_shared_by_pantograph_parameters_not_by_tensions(tmp_path, monkeypatch):
    """A pantograph-only sample (head mass, contact stiffness) solves TCUD once for all its
    samples; a tension sample solves it once per sample (counted in the solver)."""
    calls = _count_solves(monkeypatch)
    scn = _study_scenario(tmp_path, "panto", _sample_table(PANTOGRAPH_ONLY), methods=("tcud",))
    s = run_sweep(scn, tmp_path / "panto_out")
    assert (s.n_cases, len(calls), s.n_static_states) == (4, 1, 1)
    cases = pd.read_parquet(tmp_path / "panto_out" / "cases.parquet")
    assert cases["std_N"].nunique() == 4  # the samples do change the results
    head_kg = pantograph_preset("faiveley_cx").mass_kg[0]
    assert cases[HEAD_MASS].between(0.9 * head_kg, 1.1 * head_kg).all()  # relative to the preset's head mass

    calls.clear()
    scn = _study_scenario(tmp_path, "tension", _sample_table(TENSIONS, n=3), methods=("tcud",))
    s = run_sweep(scn, tmp_path / "tension_out")
    assert (s.n_cases, len(calls), s.n_static_states) == (3, 3, 3)


def test_samples_are_reproducible(tmp_path):
    """The same seed gives the same values; sample k does not depend on n for the
    prefix-stable designs; the design's rows are the points' values in order."""
    def values(design, n, seed):
        scn = load_scenario(_study_scenario(tmp_path, f"{design}{n}{seed}", _sample_table(TENSIONS, design, n, seed)))
        study = build_study(scn)
        return np.array([p.values[TENSION] for p in study.points]), study

    a, study = values("sobol", 4, 1)
    assert [p.sample for p in study.points] == [0, 1, 2, 3]
    np.testing.assert_array_equal(a, values("sobol", 4, 1)[0])
    assert not np.array_equal(a, values("sobol", 4, 2)[0])
    np.testing.assert_array_equal(a, values("sobol", 8, 1)[0][:4])
    r = values("random", 3, 1)[0]
    np.testing.assert_array_equal(r, values("random", 6, 1)[0][:3])


def test_sample_values_do_not_depend_on_the_worker_count(tmp_path):
    scn = _study_scenario(tmp_path, "w", _sample_table(PANTOGRAPH_ONLY), methods=("tcud",), batch_cases=1)
    run_sweep(scn, tmp_path / "w1", workers=1)
    run_sweep(scn, tmp_path / "w2", workers=2)
    one, two = run_tables(tmp_path / "w1"), run_tables(tmp_path / "w2")
    for name in one:
        pd.testing.assert_frame_equal(one[name], two[name], check_exact=True, obj=name)


def test_paired_samples_take_their_realisation(tmp_path):
    """pair_with_realisations: sample k runs on realisation k only, and needs as many."""
    text = tiny_scenario((250,), ("tcud",), extra=_sample_table(PANTOGRAPH_ONLY, n=3,
                                                                extra="pair_with_realisations = true"))
    text = text.replace('source = "record"', 'source = "stochastic"\nn_realisations = 3\nseed = 4')
    study = build_study(load_scenario(write(tmp_path / "pair.toml", text)))
    assert [p.realisations for p in study.points] == [(0,), (1,), (2,)]
    few = write(tmp_path / "few.toml", text.replace("n_realisations = 3", "n_realisations = 2"))
    with pytest.raises(ScenarioError, match="pair_with_realisations.*at least as many realisations"):
        build_study(load_scenario(few))


@pytest.mark.parametrize("design", ["saltelli", "morris"])
def test_saltelli_and_morris_samples_are_not_paired_with_realisations(tmp_path, design):
    """Saltelli and Morris: their estimators compare points that must see one irregularity;
    pairing is refused (exit 2 naming the key and why), crossing is the way."""
    text = tiny_scenario((250,), ("tcud",), extra=_sample_table(PANTOGRAPH_ONLY, design=design, n=2,
                                                                extra="pair_with_realisations = true"))
    text = text.replace('source = "record"', 'source = "stochastic"\nn_realisations = 40\nseed = 4')
    path = write(tmp_path / "pair.toml", text)
    with pytest.raises(ScenarioError, match=f"pair_with_realisations.*false with design '{design}'.*noise"):
        build_study(load_scenario(path))
    assert run(["plan", str(path)]) == 2
    crossed = build_study(load_scenario(write(tmp_path / "crossed.toml", text.replace(
        "pair_with_realisations = true", "pair_with_realisations = false"))))
    assert all(p.realisations is None for p in crossed.points)


BAD = {
    "unknown key": ('[sweep.grid]\n"catenary.contact_wire.tensoin_N" = [1]',
                    'sweep.grid."catenary.contact_wire.tensoin_N"', "did you mean tension_N"),
    "index out of range": ('[sweep.grid]\n"pantograph.mass_kg[5]" = [1.0]', 'sweep.grid."pantograph.mass_kg[5]"',
                           "pantograph.mass_kg has 2 elements"),
    "bad grid value": (f'[sweep.grid]\n"{TENSION}" = [27000, -5]', f'sweep.grid."{TENSION}"[1] = -5',
                       "a number > 0"),
    "unknown distribution": (_sample_table(TENSIONS.replace("truncnormal", "gauss")),
                             f'sweep.sample.parameters."{TENSION}".distribution', "one of 'uniform'"),
    "missing parameter": (_sample_table(f'[sweep.sample.parameters."{TENSION}"]\ndistribution = "uniform"\nlow = 1'),
                          f'sweep.sample.parameters."{TENSION}".high', "high"),
    "draw out of range": (_sample_table(f'[sweep.sample.parameters."{TENSION}"]\ndistribution = "normal"\n'
                                        f"mean = 27000\nstd = 40000", n=8),
                          f'sweep.sample.parameters."{TENSION}" = -', "a number > 0"),
    "gridded and sampled": (f'[sweep.grid]\n"{TENSION}" = [27000]\n' + _sample_table(TENSIONS), TENSION, "not both"),
    "refused key": ('[sweep.grid]\n"dynamics.backend" = ["numpy", "reference"]', 'sweep.grid."dynamics.backend"',
                    "a key a study may vary"),
    "refused table": ('[sweep.grid]\n"output.timeseries" = [true, false]', 'sweep.grid."output.timeseries"',
                      "output options"),
    "saltelli n too small": (_sample_table(PANTOGRAPH_ONLY, "saltelli", n=1), "sweep.sample.n = 1", "saltelli"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_study_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    text, where, expected = BAD[case]
    scn = _study_scenario(tmp_path, "bad", text)
    assert run(["plan", str(scn), "--no-calibrate"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert where in err and expected in err, err
    if case == "draw out of range":
        assert "(sample " in err


def test_a_prefix_stable_study_grows_with_resume(tmp_path):
    """A random design raised from n = 2 to n = 4 and resumed: the first two samples are
    reused (same values, same ids), the two new ones computed; a Saltelli design's n is
    part of the run's identity (another n is another design)."""
    small = _study_scenario(tmp_path, "small", _sample_table(PANTOGRAPH_ONLY, n=2), methods=("tcud",))
    first = run_sweep(small, tmp_path / "out")
    grown = write(small, small.read_text().replace("\nn = 2\n", "\nn = 4\n"))
    s = run_sweep(grown, tmp_path / "out", resume=True)
    assert (first.n_computed, s.n_reused, s.n_computed, s.n_cases) == (2, 2, 2, 4)
    cases = pd.read_parquet(tmp_path / "out" / "cases.parquet")
    assert list(cases["sample"]) == [0, 1, 2, 3]
    salt = _study_scenario(tmp_path, "salt", _sample_table(PANTOGRAPH_ONLY, "saltelli", n=2), methods=("tcud",))
    fp = build_plan(load_scenario(salt)).fingerprint
    assert fp != build_plan(load_scenario(write(salt, salt.read_text().replace("\nn = 2\n", "\nn = 4\n")))).fingerprint


def test_shared_json_hash_is_the_plain_hash():
    """`sha256_hex_sharing` (the catenary's JSON written once for a study's points) gives
    exactly `sha256_hex`: the case ids do not depend on how they are computed."""
    from sweep.io.hashing import sha256_hex, sha256_hex_sharing

    shared = {"b": [1.5, 2], "a": {"z": "x\u00e9", "y": None}}
    for obj in ({"catenary": shared, "speed": 300.0, "zeta": [1]}, {"a": 1, "catenary": shared},
                {"catenary": shared}, {"catenary": 3, "m": "ideal"}):
        assert sha256_hex_sharing(obj, "catenary") == sha256_hex(obj)


def test_the_summary_has_a_row_per_grid_point(tmp_path):
    """The end-of-run summary (and the report's) splits the rows by the grid's keys, and
    each row's Δσ is that point's."""
    from sweep.run.summary import summary_from_dir

    scn = _study_scenario(tmp_path, "g", f'[sweep.grid]\n"{HEAD_MASS}" = [4.0, 6.0]', methods=("ideal", "tcud"))
    run_sweep(scn, tmp_path / "out")
    s = summary_from_dir(tmp_path / "out")
    assert list(s.columns[:6]) == ["method", "speed_kmh", "defect_set", "pantograph_positions_m", "pantograph",
                                   HEAD_MASS]
    assert sorted(zip(s[HEAD_MASS], s["method"])) == [(4.0, "ideal"), (4.0, "tcud"), (6.0, "ideal"), (6.0, "tcud")]
    cases = pd.read_parquet(tmp_path / "out" / "cases.parquet").set_index([HEAD_MASS, "method"])
    for mass in (4.0, 6.0):
        row = s[(s[HEAD_MASS] == mass) & (s["method"] == "tcud")].iloc[0]
        a, b = cases.loc[(mass, "tcud"), "std_N"], cases.loc[(mass, "ideal"), "std_N"]
        assert row["delta_std_pct"] == pytest.approx(100 * (a - b) / b, rel=1e-12)


def test_strings_and_booleans_are_grid_values_too(tmp_path):
    """A preset name and a boolean as grid values: each point's plan has them, the
    columns are typed (string, bool)."""
    from sweep.study.tables import point_frame

    text = ('[sweep.grid]\n"pantograph.preset" = ["faiveley_cx", "dsa380_like"]\n'
            '"dynamics.geometric_nonlinearity" = [true, false]')
    study = build_study(load_scenario(_study_scenario(tmp_path, "s", text)))
    assert [p.plan.pantograph.name for p in study.points] == ["faiveley_cx"] * 2 + ["dsa380_like"] * 2
    assert [p.plan.settings.linearised.geometric_nonlinearity for p in study.points] == [True, False] * 2
    frame = point_frame(study)
    assert pd.api.types.is_string_dtype(frame["pantograph.preset"]) and frame["dynamics.geometric_nonlinearity"].dtype == bool


def test_a_relative_sample_scales_each_grid_points_own_value(tmp_path):
    """A relative marginal crossed with a grid over the preset multiplies
    each grid point's own value (the en50318 preset's contact tension for its points, not the
    paper preset's), and a list key keeps each point's own other entries; the grid point
    whose own value is the scenario's gets the draws of a scenario without the grid."""
    from sweep.catenary.presets import PRESETS

    relative = f"""
[sweep.sample.parameters."{TENSION}"]
distribution = "uniform"
low = 0.95
high = 1.05
relative = true
"""
    text = tiny_scenario((250,), ("ideal",), extra=_sample_table(relative, n=3)
                         + '\n[sweep.grid]\n"catenary.preset" = ["paper", "en50318"]\n')
    study = build_study(load_scenario(write(tmp_path / "s.toml", text)))
    alone = build_study(load_scenario(write(tmp_path / "alone.toml", tiny_scenario(
        (250,), ("ideal",), extra=_sample_table(relative, n=3)))))
    for preset in ("paper", "en50318"):
        own = PRESETS[preset]().contact.tension_N
        pts = [p for p in study.points if p.values["catenary.preset"] == preset]
        factors = [p.values[TENSION] / own for p in pts]
        assert all(0.95 <= f <= 1.05 for f in factors), (preset, factors)
        assert [p.plan.design.contact.tension_N for p in pts] == [p.values[TENSION] for p in pts]
    assert PRESETS["en50318"]().contact.tension_N != PRESETS["paper"]().contact.tension_N
    paper = [p.values[TENSION] for p in study.points if p.values["catenary.preset"] == "paper"]
    assert paper == [p.values[TENSION] for p in alone.points]  # bitwise: the scenario's own value
