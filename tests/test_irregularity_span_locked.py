"""Span-locked stochastic irregularities (``irregularity.stochastic_model = "span_locked"``,
`sweep.irregularity.span_locked`, docs/model.md#span-locked-realisations).

1. On a record synthesised from a KNOWN span-locked model (bay shape, mean span shape,
   random support offsets and sine coefficients) plus a KNOWN random-phase residual, the fit
   recovers each part within a tolerance taken from the estimator's sampling error (each
   test says how it is derived).
2. Over 200 realisations (key-point and grid maths only, no dynamics), the record's
   span-synchronous RMS and mid-span sag term (the measures of docs/paper_reproduction.md,
   computed by `sweep.irregularity.span_measures`, which the reproduction uses, on the key-point offsets
   joined linearly over the default analysis window, two spans in from each end) lie in
   the realisations' 10-90 % range, and the realisations' mean PSD matches the record's
   band by band — on the shipped record with the paper preset as
   ``scenarios/paper_monte_carlo.toml`` uses it, and on a second synthetic record with
   another span pattern (where the PSD model, as a control, fails).
3. ``stochastic_model = "psd"`` gives bitwise the realisations of the PSD path.
4. The CLI writes span_model.json and the two figures; a model file of the wrong kind is one
   line and exit 2.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import small_design, write

from sweep.errors import InputError, ScenarioError
from sweep.irregularity.config import IrregularityConfig
from sweep.irregularity.psd import welch_psd
from sweep.irregularity.records import uniform_grid
from sweep.irregularity.span_locked import (
    ETA,
    XI,
    SpanLockedModel,
    basis_names,
    coefficient_count,
    fit_span_model,
    layout,
    span_locked_part,
)
from sweep.irregularity.stochastic import PsdModel, draw_realisation

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "data" / "synthetic_contact_wire_record.csv"
Z = 3.0  # tolerances: 3 standard errors (a mean or a std) unless a test says otherwise
N_REAL = 200
# Welch (Hann, 50 % overlap): the relative variance of one bin of a Gaussian process is
# 1.056 / n_segments (the overlap's correlation); Hann's equivalent noise bandwidth is
# 1.5 bins, so a sum over M bins has relative variance 1.5 * 1.056 / (n_segments * M).
HANN_BINS, OVERLAP = 1.5, 1.056
BANDS = ((0.0, 0.01), (0.01, 0.03), (0.03, 0.07), (0.07, 0.13), (0.13, 0.3), (0.3, 1.0), (1.0, 5.0))


def _load(name: str, rel: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / rel)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _welch_segments(n: int, step_m: float, segment_m: float) -> int:
    seg = int(round(segment_m / step_m))
    return (n - seg) // (seg // 2) + 1


def _band_rel_se(n_segments: int, n_bins: int) -> float:
    return float(np.sqrt(HANN_BINS * OVERLAP / (n_segments * n_bins)))


# --- 1. the fit against a known model -----------------------------------------------------------
PATTERN = (45.0, 50.0, 55.0, 48.0, 52.0, 40.0)
S_KNOWN = 36  # spans: the rule gives p = min(9, floor(35 / 5)) = 7 (offset + 6 sines)
MU = np.array([-1.5e-3, 0.6e-3, 0.3e-3])  # mean span shape: sum_k MU_k sin(k pi xi)
SIG = np.array([1.0e-3, 0.8e-3, 0.0])  # per-span sine coefficients' std (k = 1, 2, 3)
SIG_V = 2.0e-3  # support offsets' std (independent per support)
BAY_M, BAY_REF_M = -2.0e-3, 10.0  # bay shape: (s / 10 m)^2 * BAY_M * 4 eta (1 - eta)
_F = np.linspace(0.0, 5.0, 5001)
RESIDUAL = PsdModel("welch_smoothed", freq_per_m=tuple(_F), psd_m3=tuple(4e-8 * _F**2 / (_F**2 + 0.1**2)))


N_NOISE = 40  # residual-only draws behind the noise part of a standard error


@pytest.fixture(scope="module")
def known():
    """A record of the known model on the 36-span section, the fit to it, the fit to its
    deterministic part alone (bay + mean span shape: the estimator's bias) and fits to
    `N_NOISE` independent residual draws alone. The estimator is linear, so fit(record) is
    the sum of the fits to its parts, and the spread of the residual-only fits is the noise
    part of each estimate's standard error, through every path (the residual in a span, in
    the bay fit that is taken out of every span, ...)."""
    design = small_design(spans=PATTERN * (S_KNOWN // len(PATTERN)))
    x = uniform_grid(0.0, design.length_m, 0.1)
    lay = layout(design)
    rng = np.random.default_rng(20250224)
    s_bay, eta = lay.bay_eta(x)
    bay = (s_bay / BAY_REF_M) ** 2 * BAY_M * 4.0 * eta * (1.0 - eta)
    j, xi = lay.span_xi(x)
    sines = np.sin(np.pi * np.outer(xi, [1, 2, 3]))
    mean = sines @ MU
    v = rng.normal(0.0, SIG_V, design.n_spans + 1)
    c = rng.standard_normal((design.n_spans, 3)) * SIG
    per_span = v[j] * (1.0 - xi) + v[j + 1] * xi + np.sum(c[j] * sines, axis=1)
    r = draw_realisation(RESIDUAL, x.size, 0.1, 5, 0)

    def fit(y):
        return fit_span_model(design, x, y, 0.1, 400.0)

    noise = [fit(draw_realisation(RESIDUAL, x.size, 0.1, 100 + i, 0)) for i in range(N_NOISE)]
    return {"design": design, "x": x, "r": r, "fit": fit(bay + mean + per_span + r),
            "mean_only": fit(bay + mean), "noise": noise}


def _shape_coefficients(fit):
    """(sine coefficients k = 1..3 of m - m(0) by least squares on XI, m - m(0))."""
    m = np.asarray(fit.model.mean_shape_m)
    a = np.sin(np.pi * np.outer(XI, [1, 2, 3]))
    return np.linalg.lstsq(a, m - m[0], rcond=None)[0], m - m[0]


def test_coefficient_rule():
    """p = min(9, floor((S - 1) / 5)): offset first, then sin(k pi xi)."""
    assert [coefficient_count(s) for s in (2, 5, 6, 10, 11, 14, 30, 36, 46, 500)] == [0, 0, 1, 1, 2, 2, 5, 7, 9, 9]
    assert basis_names(3) == ["support_offset", "sin(1 pi xi)", "sin(2 pi xi)"] and basis_names(0) == []


def test_fit_recovers_mean_span_shape(known):
    """The mean span shape's sine coefficients (least squares on sin(k pi xi), k = 1..3, of
    m - m(0)) within 3 standard errors of their expectation: SE_k^2 = SIG_k^2 / S (the mean of
    S spans' random coefficients) + the variance of the residual-only fits' coefficient (the
    noise, `known`). The expectation is MU plus the estimator's deterministic bias (the fit to
    bay + mean shape alone: the bay fit takes a little of the span shape's curvature within
    each bay; the bias is below one SE). Pointwise, at every xi: |error| <= 4 SE(xi),
    SE(xi)^2 = sum_k SIG_k^2 sin^2(k pi xi) / S + the residual-only fits' variance at xi."""
    S = known["design"].n_spans
    a = np.sin(np.pi * np.outer(XI, [1, 2, 3]))
    got, shape = _shape_coefficients(known["fit"])
    expected, expected_shape = _shape_coefficients(known["mean_only"])
    noise = [_shape_coefficients(f) for f in known["noise"]]
    se = np.sqrt(SIG**2 / S + np.var([c for c, _ in noise], axis=0, ddof=1))
    assert np.all(np.abs(expected - MU) <= se)  # the bias: 0.02, 0.0002, 0.006 mm
    assert np.all(np.abs(got - expected) <= Z * se), (got * 1e3, expected * 1e3, se * 1e3)
    se_pt = np.sqrt(np.sum((SIG * a) ** 2, axis=1) / S + np.var([m for _, m in noise], axis=0, ddof=1))
    assert np.all(np.abs(shape - expected_shape)[1:-1] <= 4.0 * se_pt[1:-1])
    # the level: both ends at one value (continuity across supports)
    m = np.asarray(known["fit"].model.mean_shape_m)
    assert m[0] == pytest.approx(m[-1], abs=1e-15)


def test_fit_recovers_coefficient_stds(known):
    """The fitted covariance's standard deviations: support offset, sin(pi xi) .. sin(6 pi xi)
    (p = 7 for 36 spans), each within 3 SE of sqrt(sigma^2 + s^2), SE = sd / sqrt(2 (S - 1))
    (the standard error of a standard deviation from S samples); sigma the known spread (0 for
    sin(3 pi xi) .. sin(6 pi xi): the mean shape's sin(3 pi xi) must stay in the mean, not
    leak into the spread), s^2 the residual's own variance on that coefficient (the mean over
    the residual-only fits: the estimator is linear, so the covariances add)."""
    model = known["fit"].model
    S = known["design"].n_spans
    assert model.n_coefficients == 7 and model.n_spans == S
    true = np.concatenate([[SIG_V], SIG, np.zeros(model.n_coefficients - 4)])
    expected = np.sqrt(true**2 + np.mean([f.model.std_m() ** 2 for f in known["noise"]], axis=0))
    se = expected / np.sqrt(2 * (S - 1))
    got = model.std_m()
    assert np.all(np.abs(got - expected) <= Z * se), (got * 1e3, expected * 1e3, se * 1e3)
    assert np.all(np.abs(np.asarray(model.coef_mean_m)) <= Z * expected / np.sqrt(S))


def test_fit_recovers_bay_shape(known):
    """The mean bay shape, scaled to a 10 m bay, within 4 SE(eta) of BAY_M 4 eta (1 - eta)
    plus the estimator's bias on the known mean shape (the fit to bay + mean shape alone), at
    every eta. SE^2 = the residual-only fits' variance at eta + the per-span sines' curvature
    in a bay, (s_ref^2 / 8) SIG_k (k pi / L_min)^2 (a bay less its chord keeps
    -(s^2 / 8) y'' 4 eta (1 - eta) of a smooth y), averaged over S spans."""
    model = known["fit"].model
    design = known["design"]
    bays = np.diff(layout(design).clamps_m)
    ref = model.reference_bay_m
    assert ref == pytest.approx(float(np.median(bays)))
    to_10m = (BAY_REF_M / ref) ** 2
    got = np.asarray(model.bay_shape_m) * to_10m
    expected = np.asarray(known["mean_only"].model.bay_shape_m) * to_10m
    assert np.max(np.abs(expected - BAY_M * 4.0 * ETA * (1.0 - ETA))) < 0.1e-3  # the bias: 0.04 mm
    k = np.arange(1, 4)
    curv = (ref**2 / 8.0) * SIG * (k * np.pi / min(PATTERN)) ** 2
    noise = np.var([np.asarray(f.model.bay_shape_m) for f in known["noise"]], axis=0, ddof=1)
    se = to_10m * np.sqrt(noise + np.sum(curv**2) / design.n_spans)
    inner = slice(1, -1)  # b(0) = b(1) = 0 by construction
    assert np.all(np.abs(got - expected)[inner] <= 4.0 * se[inner]), (np.max(np.abs(got - expected)) * 1e3,)
    assert got[0] == got[-1] == 0.0


def test_fit_recovers_residual_psd(known):
    """The residual's PSD model against the known one, integrated over bands from 0.1 to
    4.9 1/m (above the sines' frequencies, 6 / (2 x 40 m) = 0.075 1/m): the ratio within 3 SE
    of 1, SE = sqrt(1.5 x 1.056 / (n_segments M)) for M Welch bins (module constants), plus
    the share of the residual the mean shapes take as their own (1/S + 1/n_bays)."""
    fit = known["fit"]
    f = fit.residual_freq_per_m
    got, true = fit.model.residual.evaluate(f), RESIDUAL.evaluate(f)
    n_seg = _welch_segments(known["x"].size, 0.1, 400.0)
    bias = 1.0 / known["design"].n_spans + 1.0 / fit.model.meta["n_bays"]
    for lo, hi in ((0.1, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 4.9)):
        sel = (f > lo) & (f <= hi)
        ratio = got[sel].sum() / true[sel].sum()
        assert abs(ratio - 1.0) <= Z * _band_rel_se(n_seg, int(sel.sum())) + bias, (lo, hi, ratio)
    assert fit.model.residual.kind == "welch_smoothed"


# --- realisations: seeding, continuity ------------------------------------------------------------
def test_realisations_seeded_continuous_and_independent_of_margin(known):
    """Realisation k is the same drawn alone or after others; the section's span-locked part
    does not depend on the margin (the section's spans draw from SeedSequence([seed, k, 1]));
    the span-locked part is continuous at every support, also across the mirrored spans of
    the margins; the residual is the PSD path's draw of realisation k (SeedSequence([seed, k]))."""
    from sweep.irregularity.pipeline import StochasticIrregularity, window_grid

    design, model = known["design"], known["fit"].model
    cfg = IrregularityConfig(seed=9, stochastic_model="span_locked")
    gen = StochasticIrregularity(design, cfg, model)
    alone = gen.window(4).raw_m
    for k in range(4):
        gen.window(k)
    np.testing.assert_array_equal(gen.window(4).raw_m, alone)
    x = window_grid(design, cfg)
    np.testing.assert_allclose(alone - span_locked_part(model, design, x, 9, 4),
                               draw_realisation(model.residual, x.size, 0.1, 9, 4), rtol=0, atol=1e-17)
    sec = uniform_grid(0.0, design.length_m, 0.1)
    a = span_locked_part(model, design, np.concatenate([[-50.0], sec, [design.length_m + 50.0]]), 9, 4)[1:-1]
    b = span_locked_part(model, design, np.concatenate([[-170.0], sec, [design.length_m + 3.0]]), 9, 4)[1:-1]
    np.testing.assert_array_equal(a, b)
    lay = layout(design, -120.0, design.length_m + 120.0)
    assert lay.n_before == 3 and lay.n_after == 3
    xs = lay.supports_m[1:-1]
    left = span_locked_part(model, design, np.concatenate([[-120.0], xs - 1e-7, [design.length_m + 120.0]]), 9, 4)
    right = span_locked_part(model, design, np.concatenate([[-120.0], xs + 1e-7, [design.length_m + 120.0]]), 9, 4)
    assert np.max(np.abs(left[1:-1] - right[1:-1])) < 1e-7  # continuous (slope x 2e-7 m)
    assert not np.array_equal(span_locked_part(model, design, sec, 9, 5), span_locked_part(model, design, sec, 9, 4))


def test_few_spans():
    """5 spans: p = 0 (mean shapes and residual only, every span the same locked shape); 1 span
    is an InputError naming the count."""
    design = small_design(spans=(50.0,) * 5)
    x = uniform_grid(0.0, design.length_m, 0.1)
    y = 1e-3 * np.sin(2 * np.pi * x / 50.0) + draw_realisation(RESIDUAL, x.size, 0.1, 1, 0)
    model = fit_span_model(design, x, y, 0.1, 100.0).model
    assert model.n_coefficients == 0 and model.to_dict()["basis"] == []
    part = span_locked_part(model, design, x, 0, 0)
    np.testing.assert_allclose(part[:500], part[500:1000], atol=1e-15)
    with pytest.raises(InputError, match="at least 2 spans"):
        fit_span_model(small_design(spans=(50.0,)), x[:501], y[:501], 0.1, 40.0)


# --- the psd model is unchanged -------------------------------------------------------------------
def test_psd_model_bitwise_unchanged(tmp_path):
    """stochastic_model = "psd" (the default): realisation k through StochasticIrregularity
    is bitwise the PSD path (draw_realisation on the window grid, then process_irregularity),
    fitted from a record or read from psd_model.json; the key is left out of the dump, so
    case ids and run fingerprints stay as they were."""
    from sweep.irregularity.pipeline import (
        StochasticIrregularity,
        Window,
        analyse_record,
        fit_model,
        process_irregularity,
        window_grid,
    )

    design = small_design(spans=(50.0, 55.0, 48.0) * 4)
    rec_cfg = IrregularityConfig(source="record", record=str(RECORD))
    record = analyse_record(design, rec_cfg, RECORD)
    cfg = IrregularityConfig(source="stochastic", record=str(RECORD), seed=5)
    assert "stochastic_model" not in cfg.model_dump() and "stochastic_model" not in cfg.model_dump_json()
    assert IrregularityConfig(stochastic_model="span_locked").model_dump()["stochastic_model"] == "span_locked"
    model = fit_model(design, cfg, record)
    model.save_json(tmp_path / "psd_model.json")
    from_record = StochasticIrregularity.from_config(design, cfg, tmp_path)
    from_file = StochasticIrregularity.from_config(
        design, IrregularityConfig(source="stochastic", psd_model_file="psd_model.json", seed=5), tmp_path)
    x = window_grid(design, cfg)
    for k in (0, 3, 11):
        manual = process_irregularity(design, cfg, Window(x, draw_realisation(model, x.size, 0.1, 5, k)))
        for gen in (from_record, from_file):
            got = gen.realisation(k)
            np.testing.assert_array_equal(got.raw_m, manual.raw_m)
            np.testing.assert_array_equal(got.filtered_m, manual.filtered_m)
            np.testing.assert_array_equal(got.keypoints["offset_m"], manual.keypoints["offset_m"])


# --- the model file -------------------------------------------------------------------------------
def test_model_file_roundtrip_and_errors(known, tmp_path):
    """span_model.json: saved and read back, it draws the same realisations; the format
    holds what the fit found. A file of the wrong kind is an error naming
    irregularity.psd_model_file (InputError from the pipeline, ScenarioError when the
    scenario is loaded); a broken span model is a one-line InputError."""
    from sweep.irregularity.pipeline import load_model_file
    from sweep.scenario import load_scenario

    design, model = known["design"], known["fit"].model
    path = tmp_path / "span_model.json"
    model.save_json(path)
    data = json.loads(path.read_text())
    assert data["kind"] == "span_locked" and data["n_coefficients"] == 7 and data["n_spans"] == 36
    assert data["basis"][:2] == ["support_offset", "sin(1 pi xi)"] and "floor((n_spans - 1) / 5)" in data["rule"]
    assert len(data["coefficient_cov_m2"]) == 7 and data["residual_psd"]["kind"] == "welch_smoothed"
    assert len(data["spans"]["support_offsets_m"]) == 37 and len(data["spans"]["sine_coefficients_m"]) == 36
    again = load_model_file(path, "span_locked")
    x = uniform_grid(-50.0, design.length_m + 50.0, 0.1)
    np.testing.assert_array_equal(span_locked_part(again, design, x, 2, 3), span_locked_part(model, design, x, 2, 3))
    psd_path = tmp_path / "psd_model.json"
    RESIDUAL.save_json(psd_path)
    with pytest.raises(InputError, match="irregularity.psd_model_file: expected a span-locked model"):
        load_model_file(psd_path, "span_locked")
    with pytest.raises(InputError, match='expected a PSD model.*set stochastic_model = "span_locked"'):
        load_model_file(path, "psd")
    broken = dict(data)
    broken["coefficient_cov_m2"] = [[1.0]]
    write(tmp_path / "broken.json", json.dumps(broken))
    with pytest.raises(InputError) as err:
        load_model_file(tmp_path / "broken.json", "span_locked")
    assert "\n" not in str(err.value) and "not a span-locked model" in str(err.value)
    sc = write(tmp_path / "s.toml", '[catenary]\npreset = "paper"\n[irregularity]\nsource = "stochastic"\n'
               'stochastic_model = "span_locked"\npsd_model_file = "psd_model.json"\n')
    with pytest.raises(ScenarioError) as err:
        load_scenario(sc)
    assert err.value.key == "irregularity.psd_model_file" and "\n" not in str(err.value)


# --- 2. realisations against records --------------------------------------------------------------
def _ensemble(design, cfg, record, model, pr):
    """The record's and 200 realisations' synchronous RMS and sag term (mm) and raw PSDs."""
    from sweep.dynamics.methods import keypoint_profile
    from sweep.irregularity.pipeline import StochasticIrregularity

    window = (float(design.support_x_m[2]), float(design.support_x_m[-3]))
    gen = StochasticIrregularity(design, cfg, model)

    def measures(result):
        prof = keypoint_profile(result.keypoints)
        return pr.synchronous_rms_mm(design, prof, window), pr.span_sag_mm(design, prof, window)

    real = [gen.realisation(k) for k in range(N_REAL)]
    return {"record": measures(record), "real": np.array([measures(r) for r in real]),
            "f": record.psd["frequency_per_m"].to_numpy(), "psd_record": record.psd["psd_raw"].to_numpy(),
            "psd_real": np.array([r.psd["psd_raw"].to_numpy() for r in real]),
            "n_seg": _welch_segments(record.x_m.size, cfg.grid_step_m, cfg.psd_segment_m)}


def _failures(ens) -> list[str]:
    """The checks of part 2 that fail: the record's synchronous RMS and sag term inside the
    realisations' 10-90 % range; per band, the realisations' mean PSD over the record's within
    3 SE, SE^2 = the record's Welch band error (module constants; the record read as one draw
    of a stationary Gaussian process) + the realisations' mean's (their spread / sqrt(200))."""
    out = []
    for i, name in enumerate(("synchronous RMS", "mid-span sag term")):
        lo, hi = np.percentile(ens["real"][:, i], [10, 90])
        if not lo <= ens["record"][i] <= hi:
            out.append(f"{name} {ens['record'][i]:.3f} mm outside [{lo:.3f}, {hi:.3f}]")
    f = ens["f"]
    for a, b in BANDS:
        sel = (f > a) & (f <= b)
        band = ens["psd_real"][:, sel].sum(axis=1)
        ratio = band.mean() / ens["psd_record"][sel].sum()
        se = np.hypot(_band_rel_se(ens["n_seg"], int(sel.sum())), band.std() / band.mean() / np.sqrt(N_REAL))
        if abs(ratio - 1.0) > Z * se:
            out.append(f"PSD {a}-{b} 1/m: realisations/record {ratio:.3f}, tolerance 1 +- {Z * se:.3f}")
    return out


@pytest.fixture(scope="module")
def reproduction():
    """The measures of docs/paper_reproduction.md (`sweep.irregularity.span_measures`)."""
    from sweep.irregularity import span_measures

    return span_measures


def test_realisations_match_the_shipped_record(tmp_path, reproduction):
    """scenarios/paper_monte_carlo.toml (paper preset, 14 spans, the shipped record) with
    stochastic_model = "span_locked", the model fitted from the record as a run does: the
    record inside the realisations' ranges and PSD bands (`_failures`)."""
    from sweep.irregularity.pipeline import StochasticIrregularity, analyse_record
    from sweep.scenario import load_scenario

    text = (ROOT / "scenarios" / "paper_monte_carlo.toml").read_text()
    text = text.replace('record = "../data/', f'record = "{ROOT}/data/').replace(
        'psd_model = "parametric"', 'psd_model = "parametric"\nstochastic_model = "span_locked"')
    sc = load_scenario(write(tmp_path / "mc.toml", text))
    design, cfg = sc.catenary, sc.irregularity
    assert cfg.stochastic_model == "span_locked" and design.n_spans == 14
    gen = StochasticIrregularity.from_config(design, cfg, sc.base_dir)
    assert gen.model.n_coefficients == 2  # floor(13 / 5)
    record = analyse_record(design, cfg, cfg.record_path(sc.base_dir))
    ens = _ensemble(design, cfg, record, gen.model, reproduction)
    assert _failures(ens) == []


def test_realisations_match_a_second_record(reproduction):
    """A synthetic record with another span pattern (60-65 m spans, 24 of them, its droppers
    by the same rule; `data/make_synthetic_record.synthetic_irregularity`, another seed): the
    span-locked model passes the checks of `_failures`; the PSD model, as a control, fails
    some (its realisations scatter the sag term symmetrically about zero)."""
    from sweep.irregularity.pipeline import Window, fit_model, fit_span_locked, process_irregularity, window_grid

    gen = _load("make_synthetic_record", "data/make_synthetic_record.py")
    design = small_design(spans=(60.0, 65.0, 58.0, 63.0, 55.0, 62.0) * 4)
    cfg = IrregularityConfig(source="stochastic", record="unused.csv", stochastic_model="span_locked", seed=7)
    x = window_grid(design, cfg)
    record = process_irregularity(design, cfg, Window(
        x, gen.synthetic_irregularity(x, design.span_lengths_m, design.dropper_positions_m, seed=4242)))
    model = fit_span_locked(design, cfg, record).model
    assert model.n_coefficients == 4  # floor(23 / 5)
    assert _failures(_ensemble(design, cfg, record, model, reproduction)) == []
    psd_cfg = cfg.model_copy(update={"stochastic_model": "psd"})
    control = _failures(_ensemble(design, psd_cfg, record, fit_model(design, psd_cfg, record), reproduction))
    assert any("sag" in c for c in control) and len(control) >= 3, control


# --- 4. the command -------------------------------------------------------------------------------
def _span_scenario(tmp_path: Path, extra: str = "") -> Path:
    text = (ROOT / "scenarios" / "paper.toml").read_text()
    text = text.replace('source = "record"', f'source = "stochastic"\nstochastic_model = "span_locked"{extra}')
    text = text.replace('record = "../data/', f'record = "{ROOT}/data/')
    assert 'stochastic_model = "span_locked"' in text
    return write(tmp_path / "paper_span.toml", text)


def test_cli_writes_span_model_and_figures(tmp_path, capsys):
    """pantosweep irregularity on the shipped record with a span-locked paper scenario (30
    spans): span_model.json (kind span_locked, p = 5 by the rule, readable back),
    fig_span_shape.png, fig_span_psd.png, realisations from the span-locked model; the output
    states the rule and p."""
    from sweep.cli.app import run
    from sweep.io.parquet import read_provenance

    out = tmp_path / "out"
    rc = run(["irregularity", str(RECORD), "--scenario", str(_span_scenario(tmp_path)), "--out", str(out),
              "--realisations", "2"])
    text = capsys.readouterr().out
    assert rc == 0
    model = SpanLockedModel.load_json(out / "span_model.json")
    assert model.n_spans == 30 and model.n_coefficients == 5
    assert "p = min(9, floor((30 - 1) / 5)) = 5 random coefficients per span" in text
    for name in ("fig_span_shape.png", "fig_span_psd.png", "psd_model.json", "fig6_psd.png"):
        assert (out / name).is_file(), name
    meta = read_provenance(out / "realisations_keypoints.parquet")
    assert meta["span_model"]["kind"] == "span_locked"


def test_cli_bad_model_file_exits_2_with_one_line(tmp_path, capsys):
    """A span-locked scenario naming a PSD model file (and a PSD scenario naming a span
    model): exit 2, one line naming irregularity.psd_model_file."""
    from sweep.cli.app import run

    RESIDUAL.save_json(tmp_path / "psd_model.json")
    sc = _span_scenario(tmp_path, '\npsd_model_file = "psd_model.json"')
    rc = run(["irregularity", str(RECORD), "--scenario", str(sc), "--out", str(tmp_path / "o"), "--no-figures"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "irregularity.psd_model_file" in err and "span-locked" in err
    design = small_design(spans=(50.0,) * 6)
    x = uniform_grid(0.0, design.length_m, 0.1)
    fit_span_model(design, x, 1e-3 * np.sin(x), 0.1, 100.0).model.save_json(tmp_path / "span_model.json")
    sc2 = write(tmp_path / "psd.toml", '[catenary]\npreset = "paper"\n[irregularity]\nsource = "stochastic"\n'
                'psd_model_file = "span_model.json"\n')
    rc = run(["irregularity", str(RECORD), "--scenario", str(sc2), "--out", str(tmp_path / "o2"), "--no-figures"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "irregularity.psd_model_file" in err and "PSD model" in err


def test_welch_band_error_model():
    """The Welch band error the tolerances assume (a Gaussian process) is not smaller than a
    random-phase draw's: the spread of a band sum over 50 draws is at most the assumed SE."""
    n = 16001
    f, _ = welch_psd(np.zeros(n), 0.1, 400.0)
    sel = (f > 0.5) & (f <= 1.0)
    sums = np.array([welch_psd(draw_realisation(RESIDUAL, n, 0.1, 0, k), 0.1, 400.0)[1][sel].sum() for k in range(50)])
    assert sums.std() / sums.mean() <= _band_rel_se(_welch_segments(n, 0.1, 400.0), int(sel.sum()))
