"""The reference models of the validation: sections, choices, ranges, quantities (fast)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sweep.catenary.mesh import build_mesh
from sweep.dynamics.batch import CaseOutput, CaseResult
from sweep.dynamics.types import HeadHistory
from sweep.statics.tcud import solve_tcud
from sweep.validation import EN50318_2002_RANGES, MODELS, QUANTITIES, in_range, steady_arm_stiffness_N_m
from sweep.validation.run import quantities


def test_en50318_sections_and_static_force():
    """10 spans of 60 m: analysis over spans 5-6 (240-360 m), run over the whole section
    1 m inside the anchors; static force 115 N at both speeds (the pantograph has no
    aerodynamic force, so the tuned uplift is the static force)."""
    m = MODELS["en50318"]
    d = m.design()
    assert m.analysis_window_m(d) == (240.0, 360.0)
    assert m.run_m(d) == (1.0, 599.0)
    assert m.speeds_kmh == (250.0, 300.0)
    assert m.static_force_N(250.0) == m.static_force_N(300.0) == 115.0


def test_benchmark2015_sections_and_static_force():
    """10 spans of 55 m: spans 5-6 are 220-330 m; the static force follows the EN 50367
    curve 0.00097 v^2 + 70 N (169.3 N at 320 km/h); no ranges."""
    m = MODELS["benchmark2015"]
    d = m.design()
    assert m.analysis_window_m(d) == (220.0, 330.0)
    assert m.run_m(d) == (1.0, 549.0)
    assert m.static_force_N(320.0) == pytest.approx(0.00097 * 320**2 + 70.0)
    assert m.ranges is None


@pytest.mark.parametrize("name, tension, stagger, span", [("en50318", 20e3, 0.2, 60.0), ("benchmark2015", 22e3, 0.2, 55.0)])
def test_geometric_steady_arm_stiffness(name, tension, stagger, span):
    """An arm of length L pulled sideways by F_y has a vertical stiffness F_y / L. With
    the stagger alternating +-s over equal spans the wire turns by 4 s / span at each
    registration point, so F_y = T 4 s / span (20 kN x 0.8 / 60 = 266.7 N for EN 50318)."""
    m = MODELS[name]
    d = m.design()
    st = solve_tcud(build_mesh(d, 1.0))
    k = steady_arm_stiffness_N_m(m, st)
    assert k == pytest.approx(tension * 4 * stagger / span / d.steady_arm.length_m, rel=2e-3)


def test_ranges_as_documented():
    """The acceptance ranges of docs/model.md#en-50318-reference-model (spot checks of both
    speeds, all 8 quantities)."""
    assert set(EN50318_2002_RANGES) == {250.0, 300.0}
    for v in (250.0, 300.0):
        assert tuple(EN50318_2002_RANGES[v]) == QUANTITIES
    assert EN50318_2002_RANGES[250.0]["std_N"] == (26.0, 31.0)
    assert EN50318_2002_RANGES[300.0]["stat_min_N"] == (-5.0, 20.0)
    assert EN50318_2002_RANGES[300.0]["max_N"] == (190.0, 225.0)
    assert EN50318_2002_RANGES[250.0]["min_N"] == (50.0, 75.0)
    assert EN50318_2002_RANGES[300.0]["max_uplift_mm"] == (55.0, 65.0)
    assert EN50318_2002_RANGES[250.0]["contact_loss_pct"] == (0.0, 0.0)
    assert in_range(0.0, 0.0, 0.0) and in_range(110.0, 110.0, 120.0)
    assert not in_range(float("nan"), -1e9, 1e9) and not in_range(1e-9, 0.0, 0.0)


def _output(force, x, sa_x, sa_up, dt):
    n = len(force)
    z = np.zeros(n)
    return CaseOutput(t_s=dt * np.arange(n), heads=(HeadHistory(0.0, x, force, z, z),), steady_arm_x_m=sa_x,
                      steady_arm_max_uplift_m=sa_up,
                      solves=np.zeros(n, int), slack_droppers=np.zeros(n, int),
                      static_contact_force_N=100.0, speed_kmh=72.0, time_step_s=dt)


def test_quantities_of_a_known_history():
    """A slow sine 100 + 30 sin (2 Hz, well below the 20 Hz cut-off) over the window
    100-200 m: mean 100, sigma 30/sqrt(2), statistical max/min 100 +- 3 sigma, actual
    max/min ~ 130/70; the uplift is the largest of the arms inside the closed window
    (100 and 200 m count, 50 and 250 m do not); a force at zero counts as contact loss."""
    dt = 1e-3
    x = np.arange(0.0, 300.0, 20.0 * dt)  # 20 m/s
    t = x / 20.0
    f = 100.0 + 30.0 * np.sin(2 * np.pi * 2.0 * t)
    sa_x = np.array([50.0, 100.0, 150.0, 200.0, 250.0])
    sa_up = np.array([0.09, 0.04, 0.05, 0.06, 0.08])
    res = CaseResult("c", "ok", "", _output(f, x, sa_x, sa_up, dt), 0.0, "test")
    q = quantities(res, dt, (100.0, 200.0))
    assert tuple(q) == QUANTITIES
    assert q["mean_N"] == pytest.approx(100.0, abs=0.05)
    assert q["std_N"] == pytest.approx(30.0 / math.sqrt(2), rel=2e-3)
    assert q["stat_max_N"] == pytest.approx(q["mean_N"] + 3 * q["std_N"])
    assert q["max_N"] == pytest.approx(130.0, abs=0.1) and q["min_N"] == pytest.approx(70.0, abs=0.1)
    assert q["max_uplift_mm"] == pytest.approx(60.0)
    assert q["contact_loss_pct"] == 0.0
    f2 = f.copy()
    inside = np.flatnonzero((x >= 100.0) & (x <= 200.0))
    f2[inside[:50]] = 0.0
    q2 = quantities(CaseResult("c", "ok", "", _output(f2, x, sa_x, sa_up, dt), 0.0, "test"), dt, (100.0, 200.0))
    assert q2["contact_loss_pct"] == pytest.approx(100.0 * 50 / len(inside))


def test_failed_case_gives_nan():
    q = quantities(CaseResult("c", "failed", "ConvergenceError: x", None, 0.0, "test"), 1e-3, (0.0, 1.0))
    assert all(math.isnan(v) for v in q.values())
