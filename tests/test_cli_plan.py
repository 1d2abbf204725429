"""``pantosweep plan``: its counts are the run's, and its calibration gives a time and a
memory estimate."""

from __future__ import annotations

import json

from helpers import tiny_scenario, write
from sweep.cli.app import run
from sweep.run.driver import run_sweep
from sweep.run.preview import preview


class Sink:
    def start(self, total, completed, steps_total, steps_done):
        self.started = (total, completed, steps_total, steps_done)

    def steps(self, n): ...
    def advance(self, n, n_failed): ...
    def warn(self, message): ...


def test_plan_counts_are_the_runs(tmp_path, capsys):
    """Two realisations x two speeds x ideal/tcud/rigid: the cases, the computations (ideal
    shared over the realisations), the static states and the batches the plan counts are
    those the run records, and so are the time steps the run's progress starts from."""
    text = tiny_scenario((250, 300), batch_cases=3).replace(
        'source = "record"', 'source = "stochastic"\nn_realisations = 2\nseed = 5')
    scn = write(tmp_path / "s.toml", text)
    p = preview(scn, calibrate=False)
    assert (p.n_cases, p.n_computations) == (12, 10)
    assert [d[:2] for d in p.dimensions] == [("speeds_kmh", 2), ("realisations", 2), ("trains", 1),
                                            ("defect_sets", 1), ("methods", 3)]
    sink = Sink()
    s = run_sweep(scn, tmp_path / "out", progress=sink)
    rec = json.loads((tmp_path / "out" / "run.json").read_text())["invocations"][-1]
    assert s.n_cases == p.n_cases and s.n_computed == rec["computations"] == p.n_computations
    assert rec["static_states"] == p.n_states == 3  # nominal, and tcud of each realisation
    assert rec["batches"] == len(p.batches)
    assert sink.started[2] == p.steps_total

    assert run(["plan", str(scn), "--no-calibrate"]) == 0
    out = capsys.readouterr().out
    assert "2 x 2 x 1 x 1 x 3 = 12 cases" in out and "10 computed" in out and "3 TCUD solves" in out
    assert f"batches       {len(p.batches)} for 1 worker" in out


def test_plan_calibrates_time_and_memory(tmp_path, capsys):
    """A taichi scenario: a measured step time and an estimate at least the steps at that
    rate; the memory estimate (from two short passages) equals the packed arrays of the
    whole case, packed here."""
    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal",)).replace('backend = "numpy"',
                                                                               'backend = "taichi"'))
    p = preview(scn)
    c = p.calibration
    assert c.backend == "taichi" and c.step_s > 0 and c.steps > 0
    assert c.case_bytes_fixed > 0 and c.case_bytes_per_step > 0
    assert p.estimate_s >= p.steps_total * c.step_s
    assert p.batch_bytes() == [_packed_bytes(scn)]
    assert run(["plan", str(scn)]) == 0
    out = capsys.readouterr().out
    assert "estimate      about" in out and "an estimate" in out and "memory" in out


def _batches(scn):
    from sweep.run.cases import expand_cases, make_batches, run_context
    from sweep.study.plan import build_plan
    from sweep.run.profiles import realisation_profiles
    from sweep.scenario import load_scenario

    plan = build_plan(load_scenario(scn))
    cases = [c for c in expand_cases(plan) if c.computed]
    profiles = realisation_profiles(plan, {c.realisation for c in cases if c.needs_offsets})
    return make_batches(plan, run_context(plan, "cpu"), cases, profiles)


def _prepared(batch):
    """The batch's cases prepared as the worker prepares them (`sweep.run.worker.run_batch`)."""
    from sweep.dynamics.prepare import prepare_all
    from sweep.run.worker import static_state

    ctx = batch.context
    state = static_state(ctx, batch.geometry_id, batch.geometry_offsets, batch.defects)
    return prepare_all([t.spec.with_state(state) for t in batch.tasks])


def _packed_bytes(scn) -> int:
    from kernels.layout import pack

    (batch,) = _batches(scn)
    arrays = pack(_prepared(batch), lanes=1)
    return sum(arrays[k].nbytes for k in arrays.field_names())


def test_planned_steps_are_the_backends_steps(tmp_path):
    """The steps the plan and the progress bar count per case are the steps the backends
    run, for one pantograph and for a train (whose leading pantograph runs on by the
    largest position)."""
    text = tiny_scenario((250, 300), ("ideal",), sweep="pantograph_positions_m = [[0], [0, 10]]")
    (batch,) = _batches(write(tmp_path / "s.toml", text))
    planned = [t.n_steps for t in batch.tasks]
    assert [pc.n_steps for pc in _prepared(batch)] == planned
    assert len(set(planned)) == 4  # two speeds x two trains: the train runs longer


def test_plan_bad_input_exits_2(tmp_path, capsys):
    scn = write(tmp_path / "s.toml", tiny_scenario().replace("speeds_kmh", "speed_kmh"))
    assert run(["plan", str(scn)]) == 2
    assert "did you mean speeds_kmh" in capsys.readouterr().err
    assert run(["plan", str(tmp_path / "s.toml"), "--workers", "0"]) == 2
