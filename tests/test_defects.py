"""Local defects: the statics of each kind against an independent estimate, the
dynamics in every backend, zero severity bitwise equal to no defect through the sweep, and
the scenario's checks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.sparse.linalg as spla
from helpers import FIELDS, REF_RMS_OF_SIGMA, TWIN_DISPLACEMENT_BOUND_M, TWIN_FORCE_BOUND_N, small_design, tiny_scenario

from sweep.catenary.mesh import build_mesh
from sweep.cli.app import run
from sweep.defects.install import height_change, install
from sweep.defects.model import Defect, DefectSet, dropper_index
from sweep.dynamics import DynamicsSettings
from sweep.dynamics.batch import CaseSpec, run_cases
from sweep.errors import ScenarioError
from sweep.pantograph import faiveley_cx, tune_uplift
from sweep.report.build import build_report
from sweep.study.plan import build_plan
from sweep.scenario.loader import load_scenario
from sweep.statics.assembly import tangents
from sweep.statics.tcud import solve_tcud
from sweep.stats.contact import lowpass_force

# Broken dropper against the taut-string estimate (observed 2026-12-15: 0.30 % mid-span,
# 0.28 % next to a steady arm; the neighbouring key points move 0.44 % and 0.38 % of the drop).
STRING_ESTIMATE_REL = 0.02
NEIGHBOUR_MOVE_REL = 0.01
# Point mass against its weight over the linear static stiffness (observed 0.06 %).
POINT_MASS_REL = 0.005


@pytest.fixture(scope="module")
def intact():
    design = small_design(spans=(50.0, 50.0, 50.0))  # droppers 5, 15, ..., 45 m into each span
    return design, solve_tcud(build_mesh(design, 0.25))


def _z(state, node):
    return state.X_m[node, 2]


@pytest.mark.parametrize("span, dropper", [(2, 3), (2, 1)])  # mid-span; next to the steady arm at 50 m
def test_broken_dropper_sags_as_a_taut_string(intact, span, dropper):
    """With the dropper gone, the contact wire between its neighbouring key points (droppers
    or steady arm, a and b from it) hangs as a string under tension T: below their chord by
    w a b / (2T) (own weight) + P a b / (L T) (the clamp left on the wire). It started on
    the design's pre-sag, which lies below that chord by the curvature of the pre-sag; the
    drop is the difference. The neighbours themselves barely move (the messenger above the
    broken dropper rises instead, carrying nothing more)."""
    design, st = intact
    broken = install(st, DefectSet("b", (Defect("dropper_broken", span=span, dropper=dropper),)))
    mesh = st.mesh
    i = dropper_index(design, span, dropper)
    node = mesh.dropper_nodes[i, 1]
    x = st.X_m[node, 0]
    kp = np.concatenate([mesh.dropper_nodes[:, 1], mesh.steady_arm_nodes])
    kp_x = st.X_m[kp, 0]
    left, right = kp[kp_x < x - 1e-9][np.argmax(kp_x[kp_x < x - 1e-9])], kp[kp_x > x + 1e-9][np.argmin(kp_x[kp_x > x + 1e-9])]
    xa, xb = st.X_m[left, 0], st.X_m[right, 0]
    a, b, L = x - xa, xb - x, xb - xa
    T = design.contact.tension_N
    w = design.contact.mass_per_length_kg_m * design.gravity_m_s2
    P = mesh.point_mass_kg[node] * design.gravity_m_s2
    chord0 = (b * _z(st, left) + a * _z(st, right)) / L
    string = w * a * b / (2 * T) + P * a * b / (L * T)
    expected_drop = string - (chord0 - _z(st, node))
    chord1 = (b * _z(broken, left) + a * _z(broken, right)) / L
    drop_from_neighbours = chord1 - _z(broken, node) - (chord0 - _z(st, node))
    drop = _z(st, node) - _z(broken, node)
    assert abs(drop_from_neighbours / expected_drop - 1) < STRING_ESTIMATE_REL
    moved = max(abs(_z(broken, left) - _z(st, left)), abs(_z(broken, right) - _z(st, right)))
    assert moved < NEIGHBOUR_MOVE_REL * drop
    assert _z(broken, mesh.dropper_nodes[i, 0]) > _z(st, mesh.dropper_nodes[i, 0])  # the messenger rises
    dz = height_change(st, broken)
    assert dz["dz_m"].min() == pytest.approx(-drop, abs=1e-12)


def test_point_mass_lowers_the_wire_by_its_weight_over_the_static_stiffness(intact):
    """The forward solve with a 5 kg mass between two nodes against m g N^T K^-1 N, K the
    linear static tangent of the shape-found catenary (static supports)."""
    design, st = intact
    x0, m = 70.1, 5.0
    loaded = install(st, DefectSet("p", (Defect("point_mass", x_m=x0, mass_kg=m),)))
    cw, cx = st.contact_wire_nodes()
    e = int(np.searchsorted(cx, x0) - 1)
    Nj = (x0 - cx[e]) / (cx[e + 1] - cx[e])
    drop = -((1 - Nj) * (_z(loaded, cw[e]) - _z(st, cw[e])) + Nj * (_z(loaded, cw[e + 1]) - _z(st, cw[e + 1])))
    mesh = st.mesh
    K = tangents(mesh, st.X_m, st.l0_cable_m, st.l0_dropper_m, st.forces, dropper_on=~st.dropper_released,
                 U=np.zeros_like(st.X_m)).K
    free = np.flatnonzero(mesh.forward_free.ravel())
    N = np.zeros(3 * mesh.n_nodes)
    N[3 * cw[e] + 2], N[3 * cw[e + 1] + 2] = 1 - Nj, Nj
    u = np.zeros_like(N)
    u[free] = spla.spsolve(K[free][:, free].tocsc(), N[free])
    assert abs(drop / (m * design.gravity_m_s2 * (N @ u)) - 1) < POINT_MASS_REL
    assert loaded.mesh.point_mass_kg.sum() == pytest.approx(st.mesh.point_mass_kg.sum() + m)


@pytest.mark.parametrize("x0", [70.0, 90.0])
def test_point_mass_shows_as_a_local_force_peak(intact, x0):
    """The filtered contact force with a 5 kg hard spot departs most from the intact one
    within 15 m (one and a half dropper spacings) of it, where the head meets its sag and
    its inertia, and little before."""
    _, st = intact
    p = tune_uplift(faiveley_cx(), 300.0)
    loaded = install(st, DefectSet("p", (Defect("point_mass", x_m=x0, mass_kg=5.0),)))
    a, b = (r.output for r in run_cases([CaseSpec(n, s, p, 300.0, 20.0, 130.0, None, DynamicsSettings())
                                         for n, s in (("intact", st), ("mass", loaded))], backend="numpy"))
    fa, fb = lowpass_force(a.contact_force_N, a.time_step_s), lowpass_force(b.contact_force_N, b.time_step_s)
    x = a.x_m
    inside = (x > 40.0) & (x < 110.0)
    d = np.where(inside, np.abs(fb - fa), 0.0)
    assert abs(x[np.argmax(d)] - x0) <= 15.0
    before = inside & (x < x0 - 15.0)
    assert d[before].max() < 0.3 * d.max()


@pytest.fixture(scope="module")
def every_kind(intact):
    """One set with every kind (the height fault built into the TCUD targets)."""
    design, st = intact
    from sweep.dynamics.methods import method_inputs
    faults = (Defect("height_fault", x_m=90.0, amplitude_m=-0.01, length_m=25.0),)
    geometry, _ = method_inputs("ideal", None, None, faults, design.keypoints()["x_m"])
    faulted = solve_tcud(build_mesh(design, 0.25, None, geometry.x_m, geometry.z_m))
    items = (Defect("dropper_broken", span=2, dropper=3), Defect("dropper_length_error_m", span=2, dropper=1, delta_m=0.01),
             Defect("point_mass", x_m=62.0, mass_kg=2.0), Defect("wire_wear", x_m=80.0, length_m=10.0, wear_fraction=0.2))
    return install(faulted, DefectSet("all", items))


def test_every_kind_runs_in_every_backend_with_the_usual_tolerances(every_kind):
    p = tune_uplift(faiveley_cx(), 300.0)
    s = CaseSpec("all", every_kind, p, 300.0, 20.0, 120.0, None, DynamicsSettings())
    tk, tw, ref = (run_cases([s], backend=b)[0] for b in ("taichi", "numpy", "reference"))
    assert tk.ok and tw.ok and ref.ok, (tk.error, tw.error, ref.error)
    assert np.max(np.abs(tk.output.contact_force_N - tw.output.contact_force_N)) < TWIN_FORCE_BOUND_N
    for f in FIELDS[1:]:
        assert np.max(np.abs(getattr(tk.output, f) - getattr(tw.output, f))) < TWIN_DISPLACEMENT_BOUND_M
    dt, x = s.settings.time_step_s, tk.output.x_m
    m = (x >= 40.0) & (x <= 110.0)
    fk, fr = lowpass_force(tk.output.contact_force_N, dt), lowpass_force(ref.output.contact_force_N, dt)
    assert np.sqrt(np.mean((fk - fr)[m] ** 2)) <= REF_RMS_OF_SIGMA * np.std(fr[m])


ZERO = """
[defects.zero]
items = [{ kind = "dropper_length_error_m", span = 2, dropper = 3, delta_m = 0.0 },
         { kind = "point_mass", x_m = 60.0, mass_kg = 0.0 },
         { kind = "height_fault", x_m = 80.0, amplitude_m = 0.0, length_m = 12.0 },
         { kind = "wire_wear", x_m = 65.0, length_m = 10.0, wear_fraction = 0.0 }]
[defects.broken]
items = [{ kind = "dropper_broken", span = 2, dropper = 3 }]
"""


def test_zero_severity_defects_give_the_results_of_none_bitwise(tmp_path):
    """Through the whole sweep: the rows, PSD and time series of the zero-severity set equal
    those of "none" bit for bit (apart from ids and the set's name); a broken dropper
    changes them; "none" keeps the ids it has without defect sets."""
    scn = tmp_path / "d.toml"
    scn.write_text(tiny_scenario(speeds=(300,), sweep='defect_sets = ["none", "zero", "broken"]', extra=ZERO))
    plain = tmp_path / "plain.toml"
    plain.write_text(tiny_scenario(speeds=(300,)))
    for f, out in ((scn, "out"), (plain, "plain")):
        assert run(["run", str(f), "--out", str(tmp_path / out)]) == 0
    cases = pd.read_parquet(tmp_path / "out" / "cases.parquet")
    plain_cases = pd.read_parquet(tmp_path / "plain" / "cases.parquet")
    none, zero, broken = (cases[cases["defect_set"] == s].reset_index(drop=True) for s in ("none", "zero", "broken"))
    assert list(none["case_id"]) == list(plain_cases["case_id"])
    stats = [c for c in cases.columns if c.endswith("_N") or c in ("contact_loss_pct", "max_uplift_mm",
                                                                    "mean_solves_per_step", "max_slack_droppers")]
    for c in stats:
        np.testing.assert_array_equal(none[c].to_numpy(), zero[c].to_numpy(), err_msg=c)
    assert not np.array_equal(none["max_N"].to_numpy(), broken["max_N"].to_numpy())
    psd = pd.read_parquet(tmp_path / "out" / "psd.parquet")
    ts = pd.read_parquet(tmp_path / "out" / "timeseries")
    for a, b in zip(none["case_id"], zero["case_id"]):
        np.testing.assert_array_equal(psd[psd["case_id"] == a]["psd"].to_numpy(), psd[psd["case_id"] == b]["psd"].to_numpy())
        np.testing.assert_array_equal(ts[ts["case_id"] == a]["force_N"].to_numpy(), ts[ts["case_id"] == b]["force_N"].to_numpy())
    comp = pd.read_parquet(tmp_path / "out" / "comparison.parquet")
    zero_rows = comp[(comp["comparison"] == "defect_vs_none") & (comp["defect_set"] == "zero")]
    assert len(zero_rows) and (zero_rows["value"] == 0.0).all()
    # The report: method figures of "none", one figure of the sets against it, the force
    # around each set's defects.
    rep = build_report(tmp_path / "out")
    files = {f.file for f in rep.written}
    assert {"defects_vs_speed.png", "defect_force_zero.png", "defect_force_broken.png", "std_vs_speed.png"} <= files
    assert all("Defect set: 'none'" in f.caption for f in rep.written if f.file == "std_vs_speed.png")
    assert "Defect sets against the intact catenary" in rep.html_path.read_text()


@pytest.mark.parametrize("sweep, extra, key, words", [
    ('defect_sets = ["gone"]', "", "sweep.defect_sets", "[defects.NAME]"),
    ('defect_sets = ["d"]', '[defects.d]\nitems = [{ kind = "dropper_broken", span = 9, dropper = 1 }]',
     "defects.d.items[0].span", "1..3"),
    ('defect_sets = ["d"]', '[defects.d]\nitems = [{ kind = "dropper_broken", span = 1, dropper = 12 }]',
     "defects.d.items[0].dropper", "dropper number"),
    ('defect_sets = ["d"]', '[defects.d]\nitems = [{ kind = "point_mass", x_m = 500.0, mass_kg = 2.0 }]',
     "defects.d.items[0].x_m", "inside the section"),
    ('defect_sets = ["d"]', '[defects.d]\nitems = [{ kind = "point_mass", x_m = 50.0 }]',
     "defects.d.items[0].mass_kg", "point_mass takes"),
    ('defect_sets = ["d"]', '[defects.d]\nitems = [{ kind = "point_mass", x_m = 50.0, mass_kg = 2.0, span = 1 }]',
     "defects.d.items[0].span", "no such key"),
    ('defect_sets = ["d"]', '[defects.d]\nitems = [{ kind = "height_fault", x_m = 52.5, amplitude_m = -0.01, '
     'length_m = 1.0 }]', "defects.d.items[0].length_m", "cover a dropper"),
    ('defect_sets = ["none"]', '[defects.none]\nitems = []', "defects.none", "another name"),
])
def test_bad_defects_name_the_key(tmp_path, sweep, extra, key, words):
    f = tmp_path / "bad.toml"
    f.write_text(tiny_scenario(speeds=(300,), sweep=sweep, extra=extra))
    with pytest.raises(ScenarioError) as err:
        build_plan(load_scenario(f))
    assert err.value.key == key and words in err.value.expected, str(err.value)


def test_bad_defect_exits_2_with_one_line(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(tiny_scenario(speeds=(300,), sweep='defect_sets = ["d"]',
                               extra='[defects.d]\nitems = [{ kind = "dropper_broken", span = 9, dropper = 1 }]'))
    assert run(["run", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "defects.d.items[0].span = 9: expected a span number 1..3" in err and "Traceback" not in err


def test_shape_reports_the_height_change_of_a_defect_set(tmp_path, capsys):
    """``pantosweep shape --defects NAME``: the contact wire under a broken dropper drops by
    what the installation gives, the table and summary say so; an unknown set exits 2."""
    f = tmp_path / "s.toml"
    f.write_text(tiny_scenario(speeds=(300,), sweep='defect_sets = ["broken"]', extra=ZERO))
    assert run(["shape", str(f), "--out", str(tmp_path / "shape"), "--defects", "broken"]) == 0
    table = pd.read_parquet(tmp_path / "shape" / "defect_height_change.parquet")
    assert list(table.columns) == ["x_m", "z_intact_m", "z_defective_m", "dz_m"]
    np.testing.assert_array_equal(table["dz_m"], table["z_defective_m"] - table["z_intact_m"])
    scn = load_scenario(f)
    x_broken = scn.catenary.dropper_table()["x_m"][dropper_index(scn.catenary, 2, 3)]
    assert table["x_m"][table["dz_m"].idxmin()] == pytest.approx(x_broken)
    assert "contact wire down at most" in capsys.readouterr().out
    assert run(["shape", str(f), "--out", str(tmp_path / "shape2"), "--defects", "nope"]) == 2
    assert "--defects = 'nope'" in capsys.readouterr().err


def test_height_faults_go_into_the_targets_or_into_z_r(intact):
    """ideal and tcud build a height fault into the TCUD key-point targets (added to the
    irregularity), rigid adds it to z_r; the other methods' z_r stay 0."""
    from sweep.dynamics.methods import LinearProfile, method_inputs
    from sweep.defects.model import height_fault_m

    design, _ = intact
    kp_x = design.keypoints()["x_m"]
    fault = Defect("height_fault", x_m=75.0, amplitude_m=-0.02, length_m=30.0)
    irr = LinearProfile(kp_x, 0.003 * np.sin(kp_x / 7.0))
    g_ideal, z_ideal = method_inputs("ideal", irr, irr, (fault,), kp_x)
    g_tcud, z_tcud = method_inputs("tcud", irr, irr, (fault,), kp_x)
    g_rigid, z_rigid = method_inputs("rigid", irr, irr, (fault,), kp_x)
    np.testing.assert_array_equal(g_ideal.z_m, height_fault_m(fault, kp_x))
    np.testing.assert_array_equal(g_tcud.z_m, irr.z_m + height_fault_m(fault, kp_x))
    assert z_ideal is None and z_tcud is None and g_rigid is None
    x = np.linspace(40.0, 110.0, 71)
    np.testing.assert_array_equal(z_rigid(x), irr(x) + height_fault_m(fault, x))
    assert height_fault_m(fault, np.array([75.0]))[0] == -0.02


def test_mass_and_stiffness_defects_keep_the_matrix_patterns(intact):
    """A point mass and a worn stretch change values only: the linear model has the same
    DOFs and the same sparsity of K and of the Rayleigh stiffness (the LU factor's
    structure may still differ: SuperLU leaves out entries that come out exactly 0, which
    the level wire of the ideal geometry has and a loaded one has not)."""
    from sweep.dynamics.linear_model import build_linear_catenary

    _, st = intact
    worn = install(st, DefectSet("w", (Defect("point_mass", x_m=62.0, mass_kg=2.0),
                                       Defect("wire_wear", x_m=80.0, length_m=10.0, wear_fraction=0.2))))
    a, b = (build_linear_catenary(s, DynamicsSettings()) for s in (st, worn))
    for M in ("K", "K_damp"):
        np.testing.assert_array_equal(getattr(a, M).indptr, getattr(b, M).indptr)
        np.testing.assert_array_equal(getattr(a, M).indices, getattr(b, M).indices)
    for name in ("dropper_dof", "cable_dof", "cw_dof", "sa_dof"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.mass_kg, b.mass_kg) and not np.array_equal(a.K.data, b.K.data)
