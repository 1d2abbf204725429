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
    """A taichi scenario: a measured step time, an estimate that grows with the steps, the
    kernel memory of a batch as a fixed part per case plus a part per step."""
    scn = write(tmp_path / "s.toml", tiny_scenario((250,), ("ideal",)).replace('backend = "numpy"',
                                                                               'backend = "taichi"'))
    p = preview(scn)
    c = p.calibration
    assert c.backend == "taichi" and c.step_s > 0 and c.steps > 0
    assert c.case_bytes_fixed > 0 and c.case_bytes_per_step > 0
    assert p.estimate_s >= p.steps_total * c.step_s
    assert p.batch_bytes() == [c.case_bytes_fixed + p.steps_total * c.case_bytes_per_step]
    assert run(["plan", str(scn)]) == 0
    out = capsys.readouterr().out
    assert "estimate      about" in out and "an estimate" in out and "memory" in out


def test_plan_bad_input_exits_2(tmp_path, capsys):
    scn = write(tmp_path / "s.toml", tiny_scenario().replace("speeds_kmh", "speed_kmh"))
    assert run(["plan", str(scn)]) == 2
    assert "did you mean speeds_kmh" in capsys.readouterr().err
    assert run(["plan", str(tmp_path / "s.toml"), "--workers", "0"]) == 2
