"""The sweep plan without dynamics: case expansion and ids, shared computations, batches,
speed ranges, scenario checks of the run sections, and the comparison table."""

from __future__ import annotations

import typing
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import write
from scipy import stats

from sweep.dynamics.batch import BACKENDS
from sweep.dynamics.methods import METHODS
from sweep.dynamics.types import DynamicsSettings
from sweep.errors import ScenarioError
from sweep.pantograph.presets import PRESETS as PANTOGRAPHS
from sweep.dynamics.methods import LinearProfile, UniformProfile
from sweep.run.cases import expand_cases, make_batches, run_context
from sweep.run.comparison import comparison_table
from sweep.study.plan import build_plan
from sweep.run.profiles import RealisationProfiles
from sweep.scenario import load_scenario
from sweep.scenario.schema import BackendName, DynamicsSection, MethodName, PantographPresetName

REPO = Path(__file__).resolve().parents[1]

BASE = """
[catenary]
preset = "paper"
n_spans = 3
[mesh]
contact_element_m = 1.0
[sweep]
speeds_kmh = [250, 300]
[dynamics]
backend = "reference"
time_step_s = 0.002
[analysis]
window_m = [45, 70]
lead_m = 15
"""

STOCHASTIC = f"""
[irregularity]
source = "stochastic"
record = "{(REPO / 'data' / 'synthetic_contact_wire_record.csv').as_posix()}"
n_realisations = 3
seed = 5
"""


def plan_of(tmp_path: Path, text: str, name: str = "s.toml"):
    return build_plan(load_scenario(write(tmp_path / name, text)))


def test_schema_literals_and_defaults_follow_the_library():
    """The scenario's preset, method and backend names and the [dynamics] defaults are those
    of the library (they are written out in the schema for the error messages)."""
    assert set(typing.get_args(PantographPresetName)) == set(PANTOGRAPHS)
    assert tuple(typing.get_args(MethodName)) == METHODS
    assert tuple(typing.get_args(BackendName)) == BACKENDS
    d, s = DynamicsSection(), DynamicsSettings()
    assert (d.time_step_s, d.contact_stiffness_N_m, d.rayleigh_alpha_1_s, d.rayleigh_beta_s,
            d.steady_arm_stiffness_N_m, d.max_displacement_m) == (
        s.time_step_s, s.contact_stiffness_N_m, s.rayleigh_alpha_1_s, s.rayleigh_beta_s,
        s.steady_arm_stiffness_N_m, s.max_displacement_m)
    assert (d.newton_tolerance_N, d.newton_max_iterations) == (s.newton.force_tolerance, s.newton.max_iterations)
    lin = s.linearised
    assert (d.max_solves, d.slack_tolerance_N, d.max_slack_iterations, d.geometric_nonlinearity,
            d.geometric_tolerance_m, d.geometric_window_m) == (
        lin.max_solves, lin.slack_tolerance_N, lin.max_slack_iterations, lin.geometric_nonlinearity,
        lin.geometric_tolerance_m, lin.geometric_window_m)


def test_cases_are_the_product_with_stable_ids(tmp_path):
    """speeds x realisations x methods in that order; 16-hex ids that do not depend on the
    file's path, name or output options, and change with any setting of the result."""
    plan = plan_of(tmp_path, BASE + STOCHASTIC)
    cases = expand_cases(plan)
    assert len(cases) == 2 * 3 * 3
    assert [(c.speed_kmh, c.realisation, c.method) for c in cases[:4]] == [
        (250.0, 0, "ideal"), (250.0, 0, "tcud"), (250.0, 0, "rigid"), (250.0, 1, "ideal")]
    assert all(len(c.case_id) == 16 and int(c.case_id, 16) >= 0 for c in cases)
    assert len({c.case_id for c in cases}) == len(cases)
    assert {c.seed for c in cases} == {5}

    (tmp_path / "other").mkdir()
    same = plan_of(tmp_path / "other", 'name = "renamed"\n' + BASE + STOCHASTIC + "[output]\ntimeseries = false\n")
    assert [c.case_id for c in expand_cases(same)] == [c.case_id for c in cases]
    assert same.fingerprint != plan.fingerprint  # output options are part of the scenario

    dt = plan_of(tmp_path, (BASE + STOCHASTIC).replace("time_step_s = 0.002", "time_step_s = 0.001"), "dt.toml")
    assert not {c.case_id for c in expand_cases(dt)} & {c.case_id for c in cases}
    seed = plan_of(tmp_path, (BASE + STOCHASTIC).replace("seed = 5", "seed = 6"), "seed.toml")
    changed = {(c.method, c.speed_kmh, c.realisation) for c in expand_cases(seed)
               if c.case_id not in {x.case_id for x in cases}}
    assert {m for m, _, _ in changed} == {"tcud", "rigid"}  # ideal does not see the irregularity


def test_shared_computations_and_geometries(tmp_path):
    """Ideal cases of every realisation share realisation 0's computation; ideal and rigid
    share the nominal geometry at every speed; tcud has one geometry per realisation."""
    cases = expand_cases(plan_of(tmp_path, BASE + STOCHASTIC))
    for v in (250.0, 300.0):
        ideal = [c for c in cases if c.method == "ideal" and c.speed_kmh == v]
        assert {c.compute_id for c in ideal} == {ideal[0].case_id} and ideal[0].realisation == 0
    assert all(c.computed for c in cases if c.method != "ideal")
    nominal = {c.geometry_id for c in cases if c.method in ("ideal", "rigid")}
    assert len(nominal) == 1
    tcud = {c.realisation: c.geometry_id for c in cases if c.method == "tcud"}
    assert len(set(tcud.values())) == 3 and not set(tcud.values()) & nominal


def _profiles(n: int) -> dict[int, RealisationProfiles]:
    """Realisation k: key points at k m, filtered series at 10 + k m (told apart below)."""
    return {k: RealisationProfiles(LinearProfile(np.array([0.0, 1.0]), np.array([k, k], float)),
                                   UniformProfile(0.0, 0.5, np.full(3, 10.0 + k))) for k in range(n)}


@pytest.mark.parametrize("rigid_profile", ["filtered", "keypoints"])
def test_batches_group_by_geometry(tmp_path, rigid_profile):
    """Batches hold cases of one geometry, at most batch_cases; with several workers every
    worker gets a batch; rigid tasks carry their realisation's z_r (the filtered series, or
    with rigid_profile = "keypoints" the key points), tcud batches their key points."""
    plan = plan_of(tmp_path, BASE + STOCHASTIC + f'rigid_profile = "{rigid_profile}"\n')
    computed = [c for c in expand_cases(plan) if c.computed]
    profiles = _profiles(3)
    batches = make_batches(plan, run_context(plan, "cpu"), computed, profiles)
    assert sum(len(b.tasks) for b in batches) == len(computed) == 2 + 2 * 3 * 2
    by_id = {c.case_id: c for c in computed}
    for b in batches:
        assert len(b.tasks) <= plan.batch_cases
        assert {by_id[t.case_id].geometry_id for t in b.tasks} == {b.geometry_id}
        for t in b.tasks:
            c = by_id[t.case_id]
            assert (t.spec.z_r is not None) == (c.method == "rigid")
            if c.method == "rigid":
                expected = profiles[c.realisation].filtered if rigid_profile == "filtered" \
                    else profiles[c.realisation].keypoints
                assert t.spec.z_r is expected
            assert t.spec.pantograph.static_contact_force_N(t.speed_kmh) == pytest.approx(0.00097 * t.speed_kmh**2 + 70)
        if by_id[b.tasks[0].case_id].method == "tcud":
            assert b.geometry_offsets is profiles[by_id[b.tasks[0].case_id].realisation].keypoints
        else:
            assert b.geometry_offsets is None
    assert len(batches) == 4  # nominal geometry (8 cases) + 3 tcud geometries
    split = make_batches(plan, run_context(plan, "cpu"), computed, profiles, workers=4)
    assert max(len(b.tasks) for b in split) <= 4 and len(split) >= 4


def test_rigid_profile_is_part_of_the_rigid_ids_only(tmp_path):
    """irregularity.rigid_profile changes the ids of the rigid cases and no other (tcud's
    result and geometry do not depend on it); the default is "filtered"."""
    a = {(c.method, c.speed_kmh, c.realisation): c for c in expand_cases(plan_of(tmp_path, BASE + STOCHASTIC))}
    b = {(c.method, c.speed_kmh, c.realisation): c
         for c in expand_cases(plan_of(tmp_path, BASE + STOCHASTIC + 'rigid_profile = "keypoints"\n', "k.toml"))}
    f = {(c.method, c.speed_kmh, c.realisation): c
         for c in expand_cases(plan_of(tmp_path, BASE + STOCHASTIC + 'rigid_profile = "filtered"\n', "f.toml"))}
    assert {k: c.case_id for k, c in a.items()} == {k: c.case_id for k, c in f.items()}
    for key, c in a.items():
        assert (c.case_id != b[key].case_id) == (key[0] == "rigid")
        assert c.geometry_id == b[key].geometry_id


def test_speed_range_and_defaults(tmp_path):
    """A range includes its stop when on the step and keeps round decimals; the default
    window excludes two spans at each end; the simulated stretch adds lead_m each side."""
    text = BASE.replace("speeds_kmh = [250, 300]", "[sweep.speed_range]\nstart_kmh = 300\nstop_kmh = 380\n"
                                                    "step_kmh = 20")
    assert plan_of(tmp_path, text).speeds_kmh == (300.0, 320.0, 340.0, 360.0, 380.0)
    odd = text.replace("stop_kmh = 380", "stop_kmh = 301").replace("step_kmh = 20", "step_kmh = 0.1")
    assert plan_of(tmp_path, odd).speeds_kmh[-2:] == (300.9, 301.0)
    plan = plan_of(tmp_path, BASE.replace("n_spans = 3", "n_spans = 6").replace("window_m = [45, 70]\n", ""))
    assert plan.window_m == (105.0, 205.0)  # supports 0, 50, 105, 153, 205, 250, 305 m
    assert (plan.start_x_m, plan.end_x_m) == (90.0, 220.0)
    assert plan.n_realisations == 1 and plan.seed == -1


@pytest.mark.parametrize("change, key, expected", [
    (("window_m = [45, 70]", "window_m = [10, 70]"), "analysis.window_m", "inside the anchors"),
    (("window_m = [45, 70]\n", ""), "analysis.window_m", "at least 5 spans"),
    (("lead_m = 15", "lead_m = 15\ncutoff_hz = 300"), "analysis.cutoff_hz", "Nyquist"),
    (("[sweep]", '[pantograph]\nmass_kg = [5, 10, 3]\n[sweep]'), "pantograph.stiffness_N_m", "3 values"),
    (("[sweep]", "[pantograph]\ndamping_Ns_m = [1]\n[sweep]"), "pantograph.damping_Ns_m", "2 values"),
    (("[sweep]", "[pantograph]\nmean_force_target = 50\n[sweep]"), "pantograph.mean_force_target",
     "aerodynamic force"),
    (("speeds_kmh = [250, 300]", ""), "sweep.speeds_kmh", "speeds in km/h"),
    # 240 Hz is below the 250 Hz Nyquist of 2 ms steps, its zero-phase design (268 Hz) is not
    (("lead_m = 15", "lead_m = 15\ncutoff_hz = 240"), "analysis.cutoff_hz", "design frequency"),
    (("lead_m = 15", 'lead_m = 15\nfilter_mode = "both"'), "analysis.filter_mode", "zero_phase"),
    (("lead_m = 15", "lead_m = 15\nfilter_order = 0"), "analysis.filter_order", "1"),
    (("[sweep]", '[irregularity]\nfilter_mode = "acausal"\n[sweep]'), "irregularity.filter_mode", "causal"),
    (("[sweep]", '[irregularity]\nrigid_profile = "dense"\n[sweep]'), "irregularity.rigid_profile", "keypoints"),
])
def test_run_sections_checked_against_the_catenary(tmp_path, change, key, expected):
    """Checks that need the catenary or another section name the file and the key."""
    with pytest.raises(ScenarioError) as err:
        plan_of(tmp_path, BASE.replace(*change))
    assert err.value.key == key and expected in err.value.expected
    assert err.value.file.endswith("s.toml")


def test_causal_force_filter_is_designed_at_its_cutoff(tmp_path):
    """240 Hz at 2 ms steps: refused zero-phase (above), accepted causal (designed at 240 Hz);
    the settings record the mode, order and design frequency."""
    plan = plan_of(tmp_path, BASE.replace("lead_m = 15", 'lead_m = 15\ncutoff_hz = 240\nfilter_mode = "causal"'))
    f = plan.settings_dict()["analysis"]["filter"]
    assert (f["mode"], f["order"], f["cutoff"], f["design_frequency"]) == ("causal", 4, 240.0, 240.0)
    default = plan_of(tmp_path, BASE, "d.toml").settings_dict()["analysis"]["filter"]
    assert default["mode"] == "zero_phase" and default["design_frequency"] == pytest.approx(22.33, abs=0.005)


def _row(method, v, k, std, mx, status="ok"):
    return {"case_id": f"{method}{v}{k}", "speed_kmh": float(v), "method": method, "realisation": k,
            "status": status, "std_N": std, "max_N": mx}


def test_comparison_pairs_and_intervals():
    """Paired differences per (speed, realisation); per speed their mean, Student-t 95 %
    interval and 2.5/97.5 % quantiles; a pair with a failed case is left out."""
    rows = []
    tcud_std = [22.0, 24.0, 21.0]
    for k, s in enumerate(tcud_std):
        rows += [_row("ideal", 300, k, 20.0, 200.0), _row("tcud", 300, k, s, 210.0 + k),
                 _row("rigid", 300, k, s * 1.1, 205.0)]
    rows.append(_row("ideal", 340, 0, 30.0, 250.0))
    rows.append(_row("tcud", 340, 0, float("nan"), float("nan"), status="failed"))
    df = comparison_table(pd.DataFrame(rows))
    pair = df[(df.level == "pair") & (df.comparison == "tcud_vs_ideal") & (df.quantity == "delta_std_pct")]
    np.testing.assert_allclose(pair["value"], [10.0, 20.0, 5.0])
    assert list(pair["case_id_a"]) == ["tcud3000", "tcud3001", "tcud3002"]
    sp = df[(df.level == "speed") & (df.comparison == "tcud_vs_ideal") & (df.quantity == "delta_std_pct")].iloc[0]
    x = np.array([10.0, 20.0, 5.0])
    half = stats.t.ppf(0.975, 2) * x.std(ddof=1) / np.sqrt(3)
    assert sp["n"] == 3 and sp["realisation"] == -1
    assert sp["value"] == pytest.approx(x.mean())
    assert (sp["ci95_low"], sp["ci95_high"]) == pytest.approx((x.mean() - half, x.mean() + half))
    assert (sp["q2_5"], sp["q97_5"]) == pytest.approx(tuple(np.percentile(x, [2.5, 97.5])))
    dmax = df[(df.level == "pair") & (df.comparison == "rigid_vs_tcud") & (df.quantity == "delta_max_N")]
    np.testing.assert_allclose(dmax["value"], [-5.0, -6.0, -7.0])
    rigid = df[(df.level == "pair") & (df.comparison == "rigid_vs_tcud") & (df.quantity == "delta_std_pct")]
    np.testing.assert_allclose(rigid["value"], [10.0, 10.0, 10.0])
    assert not (df["speed_kmh"] == 340.0).any()  # its only pair has a failed case
