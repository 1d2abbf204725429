"""Batched Taichi kernels (`kernels.newmark_batch`) against their numpy twin
(`sweep.dynamics.linearised`) and the linearised model against the full nonlinear reference
solver (`sweep.dynamics.reference`).

All on a three-span catenary with the paper's wires (0.5 m contact-wire elements; 0.25 m for the agreement with the reference), which
keeps the Taichi compile (~6 s, once per session) the dominant cost.
"""

from __future__ import annotations

import functools
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import (FIELDS, REF_RMS_OF_SIGMA, TWIN_DISPLACEMENT_BOUND_M, TWIN_FORCE_BOUND_N,
                     TWIN_SOLVES_DIFFERING_MAX, WINDOW_M, settings_of, small_design, spec)

from sweep.catenary.mesh import build_mesh
from sweep.dynamics import DynamicsSettings, LinearisedSettings
from sweep.dynamics.batch import CaseSpec, run_cases
from sweep.dynamics.methods import UniformProfile, prepare_case
from sweep.irregularity.keypoints import keypoint_frame
from sweep.pantograph import dsa380_like, faiveley_cx, tune_uplift
from sweep.stats.contact import force_statistics, lowpass_force
from sweep.statics.tcud import solve_tcud

# `states` (the three-span catenary's ideal and tcud states and rigid z_r) is in conftest.py;
# `spec` (over helpers.RUN_M), `settings_of`, WINDOW_M and the bounds FIELDS, TWIN_* and REF_RMS_OF_SIGMA
# in helpers.py.


def dense_profile(length_m: float = 150.0) -> UniformProfile:
    """A rigid z_r like the filtered irregularity (`irregularity.rigid_profile = "filtered"`):
    a 0.1 m grid with content between the key points (8 m and 37 m wavelengths)."""
    x = np.arange(0.0, length_m + 0.05, 0.1)
    return UniformProfile(0.0, 0.1, 0.002 * np.sin(2 * np.pi * x / 8.0) + 0.003 * np.sin(2 * np.pi * x / 37.0))


def mixed_batch(states):
    _, ideal, tcud, z_r = states
    return [
        spec(ideal, 300.0, "ideal-300"),
        spec(tcud, 250.0, "tcud-250", geometric_window_m=15.0),  # a window that moves along
        spec(ideal, 320.0, "rigid-320", z_r=z_r),
        spec(tcud, 280.0, "dsa-280", pantograph=dsa380_like()),
        spec(ideal, 290.0, "rigid-filtered-290", z_r=dense_profile()),
    ]




@pytest.mark.parametrize("tolerance_N", [None, 1e-9])
def test_taichi_matches_numpy_twin(states, tolerance_N):
    """Same algorithm, different round-off (SuperLU's solve against the kernel's own
    triangular solves). Round-off can decide whether the slack-dropper iteration stops one
    iteration earlier, and the contact dynamics amplify that (by ~1e3 for the three-mass
    pantograph), so the comparison runs at the default slack tolerance and at 1e-9 N."""
    specs = mixed_batch(states)
    if tolerance_N is not None:
        specs = [replace(s, settings=replace(s.settings, linearised=replace(s.settings.linearised,
                                                                           slack_tolerance_N=tolerance_N)))
                 for s in specs]
    tk = run_cases(specs, backend="taichi")
    tw = run_cases(specs, backend="numpy")
    for a, b in zip(tk, tw):
        assert a.ok and b.ok, (a.error, b.error)
        assert np.max(np.abs(a.output.contact_force_N - b.output.contact_force_N)) < TWIN_FORCE_BOUND_N
        for f in FIELDS[1:]:
            assert np.max(np.abs(getattr(a.output, f) - getattr(b.output, f))) < TWIN_DISPLACEMENT_BOUND_M
        assert np.mean(a.output.solves != b.output.solves) <= TWIN_SOLVES_DIFFERING_MAX
        np.testing.assert_array_equal(a.output.t_s, b.output.t_s)


def test_batch_equals_each_case_alone_bitwise(states):
    """Mixed states, speeds, methods and pantographs in one launch; every case run alone
    gives bit-identical histories on the CPU."""
    specs = mixed_batch(states)
    batch = run_cases(specs, backend="taichi")
    for s, b in zip(specs, batch):
        alone = run_cases([s], backend="taichi")[0]
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(b.output, f), getattr(alone.output, f))
        np.testing.assert_array_equal(b.output.solves, alone.output.solves)


def test_diverging_case_fails_alone(states):
    """A case whose displacement limit is exceeded is reported failed with the step and
    chainage; the other cases of its batch are bit-identical to a batch without it."""
    specs = mixed_batch(states)
    bad = replace(specs[1], case_id="bad", settings=DynamicsSettings(max_displacement_m=1e-3))
    res = run_cases([specs[0], bad, specs[2]], backend="taichi")
    ref = run_cases([specs[0], specs[2]], backend="taichi")
    assert [r.status for r in res] == ["ok", "failed", "ok"]
    assert "exceeds max_displacement_m" in res[1].error and "x = " in res[1].error
    assert res[1].output is None
    for a, b in zip((res[0], res[2]), ref):
        np.testing.assert_array_equal(a.output.contact_force_N, b.output.contact_force_N)
    twin = run_cases([bad], backend="numpy")[0]
    assert twin.status == "failed" and "exceeds max_displacement_m" in twin.error


def test_bad_case_input_fails_without_stopping_the_batch(states):
    _, ideal, _, _ = states
    outside = replace(spec(ideal), case_id="outside", end_x_m=1e4)
    res = run_cases([outside, spec(ideal)], backend="taichi")
    assert res[0].status == "failed" and "anchor" in res[0].error
    assert res[1].ok


@pytest.mark.parametrize("caps, reason", [
    (dict(max_slack_iterations=1), "slack-dropper iteration did not converge"),
    (dict(max_solves=1), "geometric (cable remainder) iteration did not converge"),
])
def test_iteration_caps_are_separate(states, caps, reason):
    """max_slack_iterations caps the slack-dropper iteration, max_solves the geometric one:
    each cap alone fails a case whose steps need more (2 slack iterations where a dropper
    goes slack; 2 solves at a tight geometric tolerance), in the kernel and the twin alike,
    while the other cap keeps its default."""
    tight = dict(geometric_tolerance_m=1e-9)
    base = spec(states[1], 300.0, "cap", **tight)
    out = run_cases([base], backend="taichi")[0].output
    assert out.slack_droppers.max() > 0 and out.solves.max() >= 2
    capped = replace(base, settings=settings_of(**tight, **caps))
    others = {k: getattr(capped.settings.linearised, k) for k in ("max_solves", "max_slack_iterations")
              if k not in caps}
    assert others == {k: getattr(LinearisedSettings(), k) for k in others}
    tk, tw = run_cases([capped], backend="taichi")[0], run_cases([capped], backend="numpy")[0]
    assert tk.status == tw.status == "failed"
    assert reason in tk.error and tk.error == tw.error, (tk.error, tw.error)


# The linearised model (kernels) against the full nonlinear reference at 300 km/h, 0.25 m.
# Observed (tcud / rigid-filtered, 2026-12-15): filtered-force RMS difference 0.32 / 0.23 %
# of sigma, mean -0.007 / -0.005 %, sigma +0.018 / -0.003 %, steady-arm uplift 2.9e-4 /
# 1.7e-4 of the largest. The RMS bound is the kernels' acceptance criterion (1 %); the others ~10x.
REF_MEAN_REL = 1e-3
REF_STD_REL = 2e-3
REF_UPLIFT_REL = 3e-3


@pytest.mark.parametrize("method", ["tcud", "rigid"])
def test_linearised_model_agrees_with_reference(states, method):
    """The kernels' acceptance criterion (filtered contact-force RMS difference <= 1 % of sigma) and the
    named bounds above, at 300 km/h with the default 0.25 m elements, on the irregular
    (tcud) section (with 0.5 m elements the RMS is 0.93 %; the 5-span paper section 0.34 %,
    docs/convergence_kernel.md) and on the nominal section with a dense rigid z_r (the
    previous method, filtered profile).
    Irregular geometry or z_r so that the droppers slacken unevenly."""
    design, _, _, _ = states
    if method == "tcud":
        kp = keypoint_frame(design)
        offsets = kp.assign(offset_m=0.004 * np.sin(2 * np.pi * kp["x_m"].to_numpy() / 37.0))
        s = spec(prepare_case(design, offsets, "tcud", 0.25)[0], 300.0)
    else:
        s = spec(solve_tcud(build_mesh(design, 0.25)), 300.0, z_r=dense_profile())
    k = run_cases([s], backend="taichi")[0].output
    r = run_cases([s], backend="reference")[0].output
    dt = s.settings.time_step_s
    m = (k.x_m >= WINDOW_M[0]) & (k.x_m <= WINDOW_M[1])
    fk, fr = lowpass_force(k.contact_force_N, dt), lowpass_force(r.contact_force_N, dt)
    sk = force_statistics(k.contact_force_N, k.x_m, dt, WINDOW_M)
    sr = force_statistics(r.contact_force_N, r.x_m, dt, WINDOW_M)
    rms = float(np.sqrt(np.mean((fk - fr)[m] ** 2)))
    assert rms <= REF_RMS_OF_SIGMA * sr["std_N"]
    assert abs(sk["mean_N"] / sr["mean_N"] - 1) <= REF_MEAN_REL
    assert abs(sk["std_N"] / sr["std_N"] - 1) <= REF_STD_REL
    uplift = np.max(np.abs(k.steady_arm_max_uplift_m - r.steady_arm_max_uplift_m))
    assert uplift < REF_UPLIFT_REL * np.max(r.steady_arm_max_uplift_m)


def test_slow_pantograph_presses_with_its_static_force():
    """As the reference test: at 1 km/h (2 m in 7.2 s, dt = 0.02 s) inertia and damping
    vanish and the contact force equals the tuned static force (70.001 N) within 1 %."""
    d = small_design(spans=(50.0, 50.0))
    st = solve_tcud(build_mesh(d, 1.0))
    p = tune_uplift(faiveley_cx(), 1.0)
    s = CaseSpec("slow", st, p, 1.0, 60.0, 62.0, None, DynamicsSettings(time_step_s=0.02))
    o = run_cases([s], backend="taichi")[0].output
    assert np.max(np.abs(o.contact_force_N / (0.00097 + 70.0) - 1)) < 0.01
    assert not o.contact_loss.any() and o.slack_droppers.max() == 0


@functools.lru_cache(maxsize=1)
def _cuda_probe() -> subprocess.CompletedProcess:
    """Try CUDA in a child process (one Taichi runtime per process)."""
    code = ("from kernels import runtime\n"
            "try:\n    runtime.init('cuda')\n    print('CUDA-OK')\n"
            "except runtime.ArchUnavailableError as e:\n    print('ERR', e)\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_cuda_requested_without_gpu_is_a_clear_error():
    """Asking for CUDA where there is none raises an error naming the arch."""
    out = _cuda_probe()
    if "CUDA-OK" in out.stdout:
        pytest.skip("a CUDA device is present")
    assert "ERR" in out.stdout and "cuda" in out.stdout, out.stdout + out.stderr


# Two cases of the mixed batch, built the same way in the child process and here.
_CUDA_CASES = """
import numpy as np
from helpers import small_design
from sweep.catenary.mesh import build_mesh
from sweep.dynamics import DynamicsSettings
from sweep.dynamics.batch import CaseSpec, run_cases
from sweep.pantograph import dsa380_like, faiveley_cx, tune_uplift
from sweep.statics.tcud import solve_tcud
st = solve_tcud(build_mesh(small_design(spans=(50.0, 50.0, 50.0)), 0.5))
specs = [CaseSpec(n, st, tune_uplift(p, v), v, 20.0, 120.0, None, DynamicsSettings())
         for n, p, v in (("cx-300", faiveley_cx(), 300.0), ("dsa-280", dsa380_like(), 280.0))]
"""


def test_cuda_matches_cpu(tmp_path):
    """Where a GPU is present, the same cases on CUDA and on the CPU agree to the twin's
    bound (different round-off: the GPU's fused multiply-adds)."""
    if "CUDA-OK" not in _cuda_probe().stdout:
        pytest.skip("no CUDA device")
    out = tmp_path / "cuda.npy"
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r})\n" + _CUDA_CASES
            + f"res = run_cases(specs, backend='taichi', arch='cuda')\n"
            f"np.save({str(out)!r}, np.concatenate([r.output.contact_force_N for r in res]))\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    ns: dict = {}
    exec(_CUDA_CASES, ns)
    cpu = np.concatenate([r.output.contact_force_N for r in ns["run_cases"](ns["specs"], backend="taichi")])
    assert np.max(np.abs(np.load(out) - cpu)) < 1e-4


def test_unknown_arch_is_rejected():
    from kernels import runtime

    with pytest.raises(runtime.ArchUnavailableError, match="unknown arch"):
        runtime.init("metal")


def test_time_chunks_are_bitwise_one_launch(states):
    """The time loop launched in chunks of 7 steps (the loop state carried between launches)
    gives bit-identical histories, statuses and steady-arm maxima to one launch of the whole
    loop, for the mixed batch with a diverging case in it; the adaptive chunking (default)
    too."""
    from kernels import newmark_batch
    from sweep.dynamics.linearised import prepare_all, run_prepared_taichi

    specs = mixed_batch(states)
    specs[1] = replace(specs[1], settings=replace(specs[1].settings, max_displacement_m=1e-3))  # fails early
    prepared = prepare_all(specs)
    n_max = max(pc.n_steps for pc in prepared)
    whole = run_prepared_taichi(prepared, chunk_steps=n_max)
    for chunk in (7, None):
        chunked = run_prepared_taichi(prepared, chunk_steps=chunk)
        for (sa, fa, oa), (sb, fb, ob) in zip(whole, chunked):
            assert (sa, fa) == (sb, fb)
            if oa is None:
                assert ob is None
                continue
            for f in FIELDS:
                np.testing.assert_array_equal(getattr(oa, f), getattr(ob, f))
            np.testing.assert_array_equal(oa.solves, ob.solves)
    assert whole[1][0] != 0 and whole[0][0] == 0
    from kernels.layout import PackedBatch, pack

    arrays = pack(prepared)
    assert isinstance(arrays, PackedBatch)
    assert newmark_batch.run_packed(arrays, chunk_steps=7) == -(-n_max // 7)


# Kernel vs twin on the branches the mixed batch does not take, in one batch (two time
# steps in it). Observed on this machine: force within 4.0e-6 N (the 5 ms step; <= 2e-8 N
# elsewhere), displacements within 1.2e-10 m, solve counts identical at every step.
BRANCH_FORCE_BOUND_N = 5e-5
BRANCH_DISPLACEMENT_BOUND_M = 2e-9
BRANCH_SOLVES_DIFFERING_MAX = 0.01  # share of steps whose solve counts may differ


def test_kernel_matches_twin_on_every_branch(states):
    """Linear cables (no second-order force); a 5 ms step, where S is stiffness-dominated
    and the geometric iteration measures re-solves instead of the Jacobi estimate; a
    steady-arm spring; a state with a released dropper (an irregular target 6 cm up
    compresses it); a four-mass pantograph (the kernels' maximum)."""
    from sweep.dynamics.linear_model import build_linear_catenary
    from sweep.pantograph.model import Pantograph

    design, ideal, _, _ = states
    kp = keypoint_frame(design)
    off = kp.assign(offset_m=0.0)
    off.loc[kp[kp["kind"] == "dropper"].index[4], "offset_m"] = 0.06
    mesh = build_mesh(design, 0.5, None, off["x_m"].to_numpy(), off["offset_m"].to_numpy())
    released = solve_tcud(mesh, release_droppers=tuple(range(mesh.n_droppers)))
    assert released.dropper_released.sum() == 1
    four = Pantograph("four", (5.0, 6.0, 8.0, 10.0), (6000.0, 8000.0, 2000.0, 50.0), (5.0, 10.0, 40.0, 90.0), 70.0)
    specs = [spec(ideal, 300.0, "linear-cables", geometric_nonlinearity=False),
             spec(ideal, 300.0, "long-step", time_step_s=0.005),
             spec(ideal, 280.0, "steady-arm-spring", steady_arm_stiffness_N_m=300.0),
             spec(released, 300.0, "released-dropper"),
             spec(ideal, 310.0, "four-masses", pantograph=four)]
    assert not build_linear_catenary(ideal, specs[1].settings).jacobi_estimate
    assert build_linear_catenary(ideal, specs[0].settings).jacobi_estimate
    for a, b in zip(run_cases(specs, backend="taichi"), run_cases(specs, backend="numpy")):
        assert a.ok and b.ok, (a.case_id, a.error, b.error)
        assert np.max(np.abs(a.output.contact_force_N - b.output.contact_force_N)) < BRANCH_FORCE_BOUND_N, a.case_id
        for f in FIELDS[1:]:
            assert np.max(np.abs(getattr(a.output, f) - getattr(b.output, f))) < BRANCH_DISPLACEMENT_BOUND_M, f
        assert np.mean(a.output.solves != b.output.solves) <= BRANCH_SOLVES_DIFFERING_MAX
        assert a.output.slack_droppers.max() > 0  # the slack iteration ran in every case


def test_lane_position_and_group_do_not_change_a_case(states):
    """Lanes (`kernels.layout`): four cases of one factor (the ideal state: ideal and rigid
    at 300 km/h, ideal with the DSA pantograph at 320 and at 280 km/h) fill one group of
    four, whose factor values are stored once; a TCUD case has another factor, so another
    group (on the same pattern, stored once). The same case in lane 1 and in lane 2, alone
    at width 1, and next to lane-mates that differ (another speed and window, a failing
    case) gives bit-identical histories. A state with a released dropper has another
    pattern."""
    from kernels.layout import choose_lanes, group_cases, pack
    from sweep.dynamics.linearised import prepare_all, run_prepared_taichi

    _, ideal, tcud, z_r = states
    four = [spec(ideal, 300.0, "ideal"), spec(ideal, 300.0, "rigid", z_r=z_r),
            spec(ideal, 320.0, "dsa", pantograph=dsa380_like()), spec(ideal, 280.0, "slow")]
    prepared = prepare_all(four)
    assert len({id(pc.cat) for pc in prepared}) == 1
    assert group_cases(prepared, 4) == [[3, 0, 1, 2]]  # the longest first, equal step counts side by side
    assert choose_lanes(prepared, 4) == 4 and choose_lanes(prepared[:1], 4) == 1
    with_tcud = prepare_all(four + [spec(tcud, 300.0, "tcud")])
    arrays = pack(with_tcud, 4)
    fa = with_tcud[0].cat.factor_arrays()
    assert arrays.n_groups == 2 and len(arrays.pat_i) == 1  # two factors, one pattern
    assert len(arrays.L_val) == 2 * len(fa["L_val"]) and len(arrays.mass) == 2 * with_tcud[0].cat.n
    reordered = prepared[1:3] + prepared[3:] + prepared[:1]
    assert pack(prepared, 4).lane[0] == 1 and pack(reordered, 4).lane[3] == 2  # after the slower "slow"
    first = run_prepared_taichi(prepared, lanes=4)
    last = run_prepared_taichi(reordered, lanes=4)
    alone = run_prepared_taichi(prepared[:1], lanes=1)
    bad = replace(four[0], case_id="bad", speed_kmh=250.0, settings=settings_of(max_displacement_m=1e-3,
                                                                                geometric_window_m=15.0))
    mixed = run_prepared_taichi(prepare_all([four[0], bad, spec(ideal, 320.0, "fast")]), lanes=4)
    assert mixed[1][0] != 0 and mixed[0][0] == 0
    for other in (last[3], alone[0], mixed[0]):
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(first[0][2], f), getattr(other[2], f))
        np.testing.assert_array_equal(first[0][2].solves, other[2].solves)

    design = states[0]
    kp = keypoint_frame(design)
    off = kp.assign(offset_m=0.0)
    off.loc[kp[kp["kind"] == "dropper"].index[4], "offset_m"] = 0.06
    mesh = build_mesh(design, 0.5, None, off["x_m"].to_numpy(), off["offset_m"].to_numpy())
    released = solve_tcud(mesh, release_droppers=tuple(range(mesh.n_droppers)))
    assert len(group_cases(prepare_all([four[0], spec(released, 300.0, "released")]), 4)) == 2


def test_lane_groups_idle_at_most_their_bound():
    """`kernels.layout.lane_parts`: full groups of one factor run wide, longest cases first
    (so that a group's lengths are close), where at most `MAX_IDLE_FRACTION` of the group's
    lane-steps idle; partial groups and groups that would idle more run one wide."""
    from types import SimpleNamespace

    from kernels import layout

    a, b = object(), object()  # two factors
    steps = [1000, 950, 900, 850, 1000, 1000, 300, 300]
    cats = [a, a, a, a, b, b, b, b]
    prepared = [SimpleNamespace(cat=c, n_steps=n) for c, n in zip(cats, steps)]
    # factor a: lengths like 300-360 km/h's, 7.5 % idle; factor b: two short cases, 35 %
    assert layout.idle_fraction(prepared, [0, 1, 2, 3], 4) == pytest.approx(0.075)
    assert layout.idle_fraction(prepared, [4, 5, 6, 7], 4) == pytest.approx(0.35)
    assert layout.lane_parts(prepared, 4) == [([0, 1, 2, 3], 4), ([4, 5, 6, 7], 1)]
    assert layout.idle_fraction(prepared, [4, 5, 6], 3) == pytest.approx(0.7 / 3)
    assert layout.lane_parts(prepared, 3) == [([0, 1, 2, 4, 5, 6], 3), ([3, 7], 1)]
    assert layout.lane_parts(prepared, 1) == [(list(range(8)), 1)]


def test_lanes_run_wide_only_where_cases_are_alike(states, monkeypatch):
    """`kernels.layout.lane_parts` on real cases: the full groups of one factor go wide,
    every other case one wide; a batch run so (`LANE_WIDTH` 4) is bitwise the batch run one
    wide."""
    from kernels import layout
    from sweep.dynamics.linearised import prepare_all, run_prepared_taichi

    _, ideal, tcud, z_r = states
    specs = [spec(ideal, 300.0, "ideal"), spec(ideal, 300.0, "rigid", z_r=z_r), spec(tcud, 300.0, "tcud"),
             spec(ideal, 300.0, "rigid-half", z_r=replace(z_r, z_m=0.5 * z_r.z_m)),
             spec(ideal, 320.0, "ideal-320"), spec(ideal, 300.0, "dsa", pantograph=dsa380_like())]
    prepared = prepare_all(specs)
    assert layout.lane_parts(prepared, 4) == [([0, 1, 3, 5], 4), ([4, 2], 1)]
    assert layout.lane_parts(prepared, 3) == [([0, 1, 3], 3), ([5, 4, 2], 1)]
    assert layout.lane_parts(prepared, 5) == [([0, 1, 3, 5, 4], 5), ([2], 1)]  # 300 and 320 km/h together
    assert layout.lane_parts(prepared, 8) == [([0, 1, 3, 5, 4, 2], 1)]
    assert layout.lane_parts(prepared, 1) == [([0, 1, 2, 3, 4, 5], 1)]
    one = run_prepared_taichi(prepared, lanes=1)
    from kernels import newmark_batch

    widths = []  # the lane width of every launch part the policy packs
    monkeypatch.setattr(newmark_batch, "pack", lambda part, lanes: widths.append(lanes) or layout.pack(part, lanes))
    monkeypatch.setattr(layout, "LANE_WIDTH", 4)
    policy = run_prepared_taichi(prepared)
    assert widths == [4, 1]
    for a, b in zip(one, policy):
        assert a[0] == b[0] == 0
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(a[2], f), getattr(b[2], f))
        np.testing.assert_array_equal(a[2].solves, b[2].solves)
