"""Several pantographs on one train: the reference solver, the numpy twin and the
Taichi kernels with k heads, each with its own penalty contact, solved together."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from helpers import small_design, tiny_scenario

from sweep.catenary.mesh import build_mesh
from sweep.cli.app import run
from sweep.dynamics import DynamicsSettings, LinearisedSettings
from sweep.dynamics.batch import CaseSpec, run_cases
from sweep.dynamics.methods import UniformProfile
from sweep.dynamics.reference import simulate
from sweep.errors import ScenarioError
from sweep.pantograph import faiveley_cx, tune_uplift
from sweep.report.build import build_report
from sweep.study.plan import build_plan
from sweep.scenario.loader import load_scenario
from sweep.statics.tcud import solve_tcud
from sweep.stats.contact import lowpass_force

S = DynamicsSettings(time_step_s=2e-3)


@pytest.fixture(scope="module")
def state():
    return solve_tcud(build_mesh(small_design(spans=(50.0,) * 4), 0.5))


def test_one_offset_is_the_single_pantograph_bitwise(state):
    """The reference has one code path for any number of heads (`CoupledSystem` stacks k
    pantograph blocks, `simulate` records k histories), so there is no separate one-head
    path to compare with: what is checked is that with k = 1 it reduces to the
    one-pantograph output: no trailing heads, ``head(0)`` the run's own histories, the
    chainage not run on by an offset, and the sweep's entry point (`run_cases`, offsets
    spelled out) bit-identical to `simulate`. (Comparing with a far-behind second head
    cannot be bitwise: its static force and the longitudinal waves reach the leading head.)"""
    p = tune_uplift(faiveley_cx(), 300.0)
    a = simulate(state, p, 300.0, 60.0, 70.0, S)
    assert len(a.heads) == a.n_pantographs == 1 and a.heads[0].offset_m == 0.0
    with pytest.raises(IndexError):
        a.head(1)
    fields = ("x_m", "contact_force_N", "head_displacement_m", "contact_wire_uplift_m", "steady_arm_max_uplift_m")
    for f in fields:
        np.testing.assert_array_equal(getattr(a.head(0), f), getattr(a, f))
    assert a.x_m[0] == 60.0 and a.x_m[-1] == pytest.approx(70.0, abs=300.0 / 3.6 * S.time_step_s)
    assert a.contact_force_N[0] == pytest.approx(a.static_contact_force_N, abs=1e-9)
    b = run_cases([CaseSpec("b", state, p, 300.0, 60.0, 70.0, None, S, pantograph_offsets_m=(0.0,))],
                  backend="reference")[0].output
    for f in fields:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_two_heads_each_start_at_the_static_force(state):
    """Both heads press with the tuned static force at t = 0 (each its own z_p0); the
    trailing head's chainage is the leading one's less the offset, and it runs the whole
    stretch: the leading one runs on by the offset."""
    p = tune_uplift(faiveley_cx(), 300.0)
    o = simulate(state, p, 300.0, 80.0, 90.0, S, pantograph_offsets_m=(0.0, 40.0))
    assert o.n_pantographs == 2
    t = o.head(1)
    assert o.contact_force_N[0] == pytest.approx(o.static_contact_force_N, abs=1e-9)
    assert t.contact_force_N[0] == pytest.approx(o.static_contact_force_N, abs=1e-9)
    np.testing.assert_allclose(t.x_m, o.x_m - 40.0)
    assert t.x_m[0] == 40.0 and t.x_m[-1] == pytest.approx(90.0, abs=0.2)
    assert np.all(np.isfinite(t.contact_force_N)) and not np.array_equal(t.contact_force_N, o.contact_force_N)


@pytest.mark.parametrize("offsets, words", [
    ((10.0,), "the first 0"), ((0.0, 40.0, 20.0), "increasing"), ((0.0,) + tuple(range(1, 5)), "1 to 4"),
    ((0.0, 75.0), "outside the anchor"),
])
def test_bad_offsets_are_refused(state, offsets, words):
    p = tune_uplift(faiveley_cx(), 300.0)
    with pytest.raises(ValueError, match=words):
        simulate(state, p, 300.0, 60.0, 70.0, S, pantograph_offsets_m=offsets)


def test_one_head_contact_is_the_scalar_penalty_law_bitwise(state):
    """The twin has one path for any number of heads (as the kernel has). With one head its
    contact solve (`contact_heads`: active sets, elimination) is the scalar exact penalty
    law f = K_s g / (1 + K_s c) for g > 0, else 0, bit for bit, at every step of a passage
    (contact and losses both occur: g <= 0 at some steps is checked); the run's output has
    that one head."""
    from sweep.dynamics.twin import Head, TwinState, columns, compliance, contact_heads, pantograph_rhs, prepare_all
    from sweep.dynamics.twin import step

    p = tune_uplift(faiveley_cx(), 300.0)
    spec = CaseSpec("a", state, p, 300.0, 60.0, 80.0, None, S, pantograph_offsets_m=(0.0,))
    pc = prepare_all([spec])[0]
    assert len(pc.tracks) == 1 and pc.tracks[0].offset_m == 0.0
    st, Ks, tr = TwinState.start(pc), S.contact_stiffness_N_m, pc.tracks[0]
    signs = set()
    for k in range(1, pc.n_steps + 1):
        hd = Head.at(pc, k)
        cols = [columns(pc, st, hd, (hd.di, hd.dj))]
        C = compliance(pc, [hd], cols)
        wb = pantograph_rhs(pc, *st.pantographs[0])
        for ub in (st.u, st.u + 0.05):  # in contact, and lifted 5 cm: no contact
            g = float(tr.z_p0_m + wb[0] - tr.zref_m[k] - hd.dot(ub))
            f = contact_heads(pc, k, [hd], [wb], C, ub)
            assert f.shape == (1,) and f[0] == (Ks * g / (1.0 + Ks * C[0, 0]) if g > 0.0 else 0.0), k
            signs.add(g > 0.0)
        step(pc, st, k)
    assert signs == {True, False}
    a = run_cases([spec], backend="numpy")[0].output
    assert a.n_pantographs == 1 and a.heads[0].offset_m == 0.0


# Twin against the reference with two heads 40 m apart, per head, as the one-head bound
# (tests/test_kernels.py: filtered RMS <= 1 % of sigma).
def test_twin_matches_the_reference_for_each_head():
    st = solve_tcud(build_mesh(small_design(spans=(50.0,) * 5), 0.25))
    p = tune_uplift(faiveley_cx(), 300.0)
    spec = CaseSpec("two", st, p, 300.0, 60.0, 130.0, None, DynamicsSettings(), pantograph_offsets_m=(0.0, 40.0))
    tw, ref = (run_cases([spec], backend=b)[0] for b in ("numpy", "reference"))
    assert tw.ok and ref.ok, (tw.error, ref.error)
    for h in range(2):
        a, b = tw.output.head(h), ref.output.head(h)
        np.testing.assert_array_equal(a.x_m, b.x_m)
        m = (a.x_m >= 75.0) & (a.x_m <= 120.0)
        fa, fb = lowpass_force(a.contact_force_N, 1e-3), lowpass_force(b.contact_force_N, 1e-3)
        rms = np.sqrt(np.mean((fa - fb)[m] ** 2))
        print(h, rms, np.std(fb[m]))
        assert rms <= 0.01 * np.std(fb[m])


# --- the kernels ------------------------------------------------------------------------

KERNEL_RUN_M = (50.0, 100.0)  # on the three 50 m spans; the trailing heads start at 20 m


@pytest.fixture(scope="module")
def three_spans(states):
    """tests/test_kernels.py's three spans: ideal, tcud and rigid's z_r."""
    return states[1:]


def head_spec(state, name, offsets, speed_kmh=300.0, z_r=None, settings=None, run_m=KERNEL_RUN_M):
    p = tune_uplift(faiveley_cx(), speed_kmh)
    return CaseSpec(name, state, p, speed_kmh, *run_m, z_r, settings or DynamicsSettings(),
                    pantograph_offsets_m=offsets)


def heads_batch(three_spans):
    ideal, tcud, z_r = three_spans
    return [head_spec(ideal, "ideal-2", (0.0, 30.0)), head_spec(tcud, "tcud-2", (0.0, 25.0), 280.0),
            head_spec(ideal, "rigid-2", (0.0, 30.0), 320.0, z_r=z_r),
            head_spec(ideal, "ideal-3", (0.0, 20.0, 40.0), 300.0, run_m=(60.0, 100.0)), head_spec(ideal, "one", (0.0,))]


def histories(out):
    return [getattr(out.head(h), f) for h in range(out.n_pantographs) for f in FIELDS]


FIELDS = ("contact_force_N", "head_displacement_m", "contact_wire_uplift_m")

# Kernel vs twin with several heads: observed here (2026-12-15) forces within 2.7e-6 N (the
# trailing head of rigid-2; 1.5e-7 N and less in the other cases, every one of which loses
# contact on these short spans) and displacements within 1.3e-10 m, solve counts identical.
# The bounds are today's for the kernel against the twin off the mixed batch
# (tests/test_kernels.py, BRANCH_*): round-off decides where a slack iteration stops, and
# contact loss amplifies it.
HEADS_FORCE_BOUND_N = 5e-5
HEADS_DISPLACEMENT_BOUND_M = 2e-9


def test_kernels_match_the_twin_for_every_head(three_spans):
    """Two and three heads on ideal, tcud and rigid cases (and a one-head case) in one call:
    the kernels (one launch per number of heads) against the twin, head by head."""
    specs = heads_batch(three_spans)
    tk, tw = run_cases(specs, backend="taichi"), run_cases(specs, backend="numpy")
    worst_f = worst_u = 0.0
    for a, b in zip(tk, tw):
        assert a.ok and b.ok, (a.case_id, a.error, b.error)
        assert a.output.n_pantographs == b.output.n_pantographs == len(a.output.heads)
        for h in range(a.output.n_pantographs):
            x, y = a.output.head(h), b.output.head(h)
            np.testing.assert_array_equal(x.x_m, y.x_m)
            worst_f = max(worst_f, np.max(np.abs(x.contact_force_N - y.contact_force_N)))
            worst_u = max(worst_u, *(np.max(np.abs(getattr(x, f) - getattr(y, f))) for f in FIELDS[1:]))
        np.testing.assert_array_equal(a.output.solves, b.output.solves)
    assert worst_f < HEADS_FORCE_BOUND_N and worst_u < HEADS_DISPLACEMENT_BOUND_M


def test_several_heads_are_independent_of_their_batch_and_lanes(three_spans):
    """A two-head case alone, in a batch with other cases (one of them failing), and in a
    group of two lanes next to another two-head case: bit-identical histories; the failing
    case fails alone, with its step."""
    from sweep.dynamics.linearised import prepare_all, run_prepared_taichi

    specs = heads_batch(three_spans)
    bad = replace(specs[1], case_id="bad", settings=DynamicsSettings(max_displacement_m=1e-3))
    alone = run_prepared_taichi(prepare_all(specs[:1]), lanes=1)[0]
    mixed = run_prepared_taichi(prepare_all([bad] + specs), lanes=1)
    paired = run_prepared_taichi(prepare_all([specs[2], specs[0]]), lanes=2)[1]
    assert mixed[0][0] != 0 and mixed[0][2] is None
    assert all(code == 0 for code, _, _ in mixed[1:])
    for other in (mixed[1], paired):
        for x, y in zip(histories(alone[2]), histories(other[2])):
            np.testing.assert_array_equal(x, y)


def test_the_trailing_head_meets_the_rigid_irregularity_at_its_own_chainage(three_spans):
    """rigid applies z_r at each head: with a 2 mm bump in z_r between 25 and 35 m, which
    only the trailing head passes (it runs 20..100 m, the leading one 50..130 m), the
    histories equal the run without z_r bit for bit until the trailing head reaches it."""
    ideal, _, _ = three_spans
    x = np.arange(0.0, 150.05, 0.1)
    bump = UniformProfile(0.0, 0.1, np.where((x > 25.0) & (x < 35.0), 0.002, 0.0))
    a, b = (run_cases([head_spec(ideal, "s", (0.0, 30.0), z_r=z)], backend="taichi")[0].output
            for z in (None, bump))
    k = int(np.argmax(a.head(1).x_m > 25.0))  # the first step on the bump
    assert a.x_m[0] > 35.0 and k > 10
    for h in range(2):
        np.testing.assert_array_equal(a.head(h).contact_force_N[:k], b.head(h).contact_force_N[:k])
    assert not np.array_equal(a.head(1).contact_force_N[k:], b.head(1).contact_force_N[k:])


# --- causality ----------------------------------------------------------------------------
#
# A disturbance at the trailing head reaches the leading one s metres ahead no sooner than
# a wave that runs forward at c = sqrt(T/rho) relative to the wire while the train runs at
# v: after s / (c - v). That holds for transverse waves alone. The full model has two faster
# paths (docs/multiple_pantographs.md, numbers from benchmarks/causality.py): longitudinal waves (the wires' x DOFs are free, the
# anchors fixed, sqrt(EA/rho) ~ 3.4 km/s; a 5 mm bump under the trailing head moves the
# leading force by 1.2 N before the transverse arrival, 17 N after) and the geometric
# iteration's convergence test, which is one test over the whole catenary (with x held,
# 7.7 N before the arrival at the default tolerance, 0.0025 N at 1e-10 m). So the test runs
# the transverse model: x DOFs held (a test-only mask) and linear cables.

CAUSAL_RUN_M = (130.0, 330.0)  # on 9 spans of 50 m: the trailing head (100 m behind) starts at 30 m
SPACING_M = 100.0
# Observed here (2026-12-15, benchmarks/causality.py's "x held, linear cables"): 0.0018 N
# before the arrival, 5.5 N after.
BEFORE_ARRIVAL_BOUND_N = 0.05
AFTER_ARRIVAL_MIN_N = 1.0


@pytest.fixture
def transverse(monkeypatch):
    """The linearised model with every x DOF held: transverse waves only."""
    from sweep.dynamics import linear_model

    mask = linear_model.dynamic_free_mask

    def held_x(state):
        free = mask(state)
        free[:, 0] = False
        return free

    monkeypatch.setattr(linear_model, "dynamic_free_mask", held_x)
    design = small_design(spans=(50.0,) * 9)
    return design, solve_tcud(build_mesh(design, 0.5))


def test_the_leading_head_feels_the_trailing_one_no_sooner_than_the_waves_allow(transverse):
    """Two heads 100 m apart on the same static state; in one run a 5 mm bump in z_r
    (rigid), 20 m after the trailing head's start, which only the trailing head meets (at
    t_b). The leading head's force equals the run without the bump up to
    t_b + s / (c - v) and departs from it after."""
    design, state = transverse
    v_kmh = 300.0
    p = tune_uplift(faiveley_cx(), v_kmh)
    S = DynamicsSettings(time_step_s=2e-3, linearised=LinearisedSettings(geometric_nonlinearity=False))
    x = np.arange(0.0, 450.05, 0.1)
    x_bump = CAUSAL_RUN_M[0] - SPACING_M + 20.0
    bump = UniformProfile(0.0, 0.1, np.where((x > x_bump) & (x < x_bump + 2.0), 0.005, 0.0))
    a, b = (run_cases([CaseSpec(n, state, p, v_kmh, *CAUSAL_RUN_M, z, S, pantograph_offsets_m=(0.0, SPACING_M))],
                      backend="taichi")[0] for n, z in (("plain", None), ("bump", bump)))
    assert a.ok and b.ok, (a.error, b.error)
    v = v_kmh / 3.6
    t_bump = 20.0 / v
    t_arrival = t_bump + SPACING_M / (design.contact.wave_speed_m_s - v)
    t = a.output.t_s
    d = np.abs(a.output.contact_force_N - b.output.contact_force_N)
    trailing = np.abs(a.output.head(1).contact_force_N - b.output.head(1).contact_force_N)
    assert trailing[t < t_bump].max() == 0.0 and trailing.max() > 10.0  # the bump is the trailing head's
    assert d[t < t_arrival].max() <= BEFORE_ARRIVAL_BOUND_N, d[t < t_arrival].max()
    assert d[t >= t_arrival].max() >= AFTER_ARRIVAL_MIN_N, d[t >= t_arrival].max()


def test_before_the_waves_arrive_two_heads_differ_from_one_by_the_static_influence():
    """Two heads against one before the waves arrive, in the full model (x DOFs free, the
    cables' second-order force on): the leading head of two, 100 m apart, against a single head. Up to
    s / (c - v) the leading force differs from the single one by no more than K_s times the
    trailing head's static influence on the wire along the leading head's path (which the
    test measures: the two start-ups' difference under the leading head); after that it
    differs by more. Observed (2026-12-15): influence 0.199 mm, so 9.9 N; 4.8 N before, 11.0 N after."""
    from sweep.dynamics.linearised import Head, prepare_all

    design = small_design(spans=(50.0,) * 9)
    state = solve_tcud(build_mesh(design, 0.5))
    v_kmh = 300.0
    p = tune_uplift(faiveley_cx(), v_kmh)
    S = DynamicsSettings(time_step_s=2e-3)
    two, one = (CaseSpec(n, state, p, v_kmh, *CAUSAL_RUN_M, None, S, pantograph_offsets_m=o)
                for n, o in (("two", (0.0, SPACING_M)), ("one", (0.0,))))
    p_two, p_one = prepare_all([two, one])
    n = p_one.n_steps + 1
    du = p_two.u0 - p_one.u0
    influence_m = np.array([abs(Head.at(p_one, k).dot(du)) for k in range(n)])
    a, b = (r.output for r in run_cases([two, one], backend="taichi"))
    np.testing.assert_array_equal(a.x_m[:n], b.x_m)
    t_arrival = SPACING_M / (design.contact.wave_speed_m_s - v_kmh / 3.6)
    before = b.t_s < t_arrival
    d = np.abs(a.contact_force_N[:n] - b.contact_force_N)
    bound_N = S.contact_stiffness_N_m * influence_m[before].max()
    assert d[before].max() <= bound_N, (d[before].max(), bound_N)
    assert d[~before].max() > d[before].max()


# --- the sweep ------------------------------------------------------------------------------

TRAINS = "pantograph_positions_m = [[0], [0, 20]]"  # tiny_scenario: lead-in 15 m, first anchor 30 m before


def test_a_sweep_of_trains_writes_a_row_per_pantograph(tmp_path):
    """``sweep.pantograph_positions_m``: the one-pantograph train gives the rows, ids, PSDs
    and time series of a run without the key bit for bit (plus pantograph 0 and offset 0);
    the two-pantograph train gives a row per pantograph, PSD and time series keyed by
    pantograph, and trailing_vs_leading pairs; the tables carry the schema version; the
    report shows the pantographs."""
    from sweep.io.parquet import read_provenance
    from sweep.run.store import SCHEMA_VERSION

    swept, plain = tmp_path / "t.toml", tmp_path / "p.toml"
    swept.write_text(tiny_scenario(speeds=(300,), methods=("ideal", "tcud"), sweep=TRAINS))
    plain.write_text(tiny_scenario(speeds=(300,), methods=("ideal", "tcud")))
    for f, out in ((swept, "out"), (plain, "plain")):
        assert run(["run", str(f), "--out", str(tmp_path / out)]) == 0
    cases = pd.read_parquet(tmp_path / "out" / "cases.parquet")
    base = pd.read_parquet(tmp_path / "plain" / "cases.parquet")
    single = cases[cases["pantograph_positions_m"] == "0"].reset_index(drop=True)
    assert (single["pantograph"] == 0).all() and (single["pantograph_offset_m"] == 0.0).all()
    stats = [c for c in base.columns if c not in ("wall_s", "backend")]
    pd.testing.assert_frame_equal(single[stats], base[stats])
    pair = cases[cases["pantograph_positions_m"] == "0,20"]
    assert len(pair) == 4 and list(pair["pantograph"]) == [0, 1, 0, 1]
    assert list(pair["pantograph_offset_m"]) == [0.0, 20.0, 0.0, 20.0]
    assert pair["case_id"].nunique() == 2 and not set(pair["case_id"]) & set(single["case_id"])
    assert (pair["status"] == "ok").all() and (pair["std_N"] > 0).all()
    for name in ("psd.parquet", "timeseries"):
        new, old = pd.read_parquet(tmp_path / "out" / name), pd.read_parquet(tmp_path / "plain" / name)
        mine = new[new["case_id"].isin(set(single["case_id"]))].reset_index(drop=True)
        assert (mine["pantograph"] == 0).all()
        value = "psd" if name == "psd.parquet" else "force_N"
        np.testing.assert_array_equal(mine[value].to_numpy(), old[value].to_numpy())
        assert set(new[new["case_id"].isin(set(pair["case_id"]))]["pantograph"]) == {0, 1}
    comp = pd.read_parquet(tmp_path / "out" / "comparison.parquet")
    tl = comp[(comp["comparison"] == "trailing_vs_leading") & (comp["level"] == "pair")
              & (comp["quantity"] == "delta_max_N")]
    assert len(tl) == 2 and (tl["pantograph"] == 1).all()
    for r in tl.itertuples():
        rows = pair[pair["case_id"] == r.case_id_a]
        assert r.case_id_a == r.case_id_b
        assert r.value == rows["max_N"].iloc[1] - rows["max_N"].iloc[0]
    assert read_provenance(tmp_path / "out" / "cases.parquet")["schema_version"] == SCHEMA_VERSION
    rep = build_report(tmp_path / "out")
    files = {f.file for f in rep.written}
    assert {"trains_vs_speed.png", "train_force_0.png", "std_vs_speed.png"} <= files
    assert "Trailing pantographs against the leading one" in rep.html_path.read_text()


@pytest.mark.parametrize("pantograph, sweep, key, words", [
    ("positions_m = [10.0]", "", "pantograph.positions_m", "the leading pantograph at 0 m"),
    ("positions_m = [0, 20, 10]", "", "pantograph.positions_m", "increasing"),
    ("positions_m = [0, -5]", "", "pantograph.positions_m[1]", "0"),
    ("positions_m = [0, 1, 2, 3, 4]", "", "pantograph.positions_m", "4"),
    ("positions_m = [0, 40]", "", "pantograph.positions_m", "inside the anchors"),
    ("", "pantograph_positions_m = [[0], [0, 20], [0, 35]]", "sweep.pantograph_positions_m[2]",
     "inside the anchors"),
    ("positions_m = [0, 20]", "pantograph_positions_m = [[0]]", "sweep.pantograph_positions_m", "not both"),
])
def test_bad_pantograph_positions_name_the_key(tmp_path, pantograph, sweep, key, words):
    f = tmp_path / "bad.toml"
    f.write_text(tiny_scenario(speeds=(300,), sweep=sweep, extra=f"[pantograph]\n{pantograph}" if pantograph else ""))
    with pytest.raises(ScenarioError) as err:
        build_plan(load_scenario(f))
    assert err.value.key == key and words in err.value.expected, str(err.value)


def test_a_train_outside_the_section_exits_2_with_the_numbers(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(tiny_scenario(speeds=(300,), extra="[pantograph]\npositions_m = [0, 40]"))
    assert run(["run", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "pantograph.positions_m = [0.0, 40.0]" in err and "would start at -10 m" in err and "Traceback" not in err


def test_a_failed_train_case_has_a_failed_row_per_pantograph(tmp_path):
    """A case that fails (here: every displacement above a tiny limit) is recorded as failed
    on every pantograph's row, with its error; the run exits 1."""
    f = tmp_path / "f.toml"
    f.write_text(tiny_scenario(speeds=(300,), methods=("ideal",), extra="[pantograph]\npositions_m = [0, 20]")
                 .replace("[dynamics]\n", "[dynamics]\nmax_displacement_m = 1e-5\n"))
    assert run(["run", str(f), "--out", str(tmp_path / "o")]) == 1
    cases = pd.read_parquet(tmp_path / "o" / "cases.parquet")
    assert list(cases["pantograph"]) == [0, 1] and cases["case_id"].nunique() == 1
    assert (cases["status"] == "failed").all() and cases["error"].str.contains("max_displacement_m").all()
    assert cases["std_N"].isna().all()
