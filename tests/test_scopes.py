"""What a result depends on, declared once (`sweep.scopes`): every setting has a scope, and
the case id, the share key, the system key, the schema-to-settings mapping and the kernel's
per-case columns follow from the declarations; a new per-case scalar reaches all of them;
case ids are those of before the declaration existed."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import spec, tiny_scenario, write

from kernels import layout
from sweep.dynamics.linear_model import system_key
from sweep.dynamics.types import DynamicsSettings
from sweep.run.cases import expand_cases, share_key
from sweep.study.plan import build_plan
from sweep.scenario import load_scenario
from sweep.scenario.schema import DynamicsSection, dynamics_settings
from sweep.scopes import (IN_CASE_ID, SECTION_SCOPES, SHARED, Scope, apply_settings, get_path, scoped,
                          setting_scopes, settings_scope_of)
from sweep.study.points import build_study

REPO = Path(__file__).resolve().parents[1]


def plan_of(tmp_path: Path, text: str = tiny_scenario(methods=("ideal", "tcud"))):
    return build_plan(load_scenario(write(tmp_path / "s.toml", text)))


def changed(value):
    """Another valid value of a setting (a bool flipped, a number moved)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * 1.5 if value else 0.5
    if dataclasses.is_dataclass(value):  # the reference solver's Newton settings, as a whole
        f = dataclasses.fields(value)[0]
        return dataclasses.replace(value, **{f.name: changed(getattr(value, f.name))})
    raise TypeError(value)


def keys_of(plan):
    c = expand_cases(plan)
    return [x.case_id for x in c], {x.geometry_id for x in c}, share_key(plan), system_key(plan.settings)


def test_every_setting_declares_its_scope():
    scopes = setting_scopes(DynamicsSettings)
    assert scopes["time_step_s"] is Scope.FACTOR and scopes["contact_stiffness_N_m"] is Scope.CASE
    assert scopes["linearised.geometric_window_m"] is Scope.STEP and scopes["newton"] is Scope.CASE
    undeclared = dataclasses.make_dataclass("Undeclared", [("gain", float, dataclasses.field(default=1.0))])
    with pytest.raises(TypeError, match="Undeclared.gain: a setting without a scope"):
        setting_scopes(undeclared)


@pytest.mark.parametrize("path", sorted(setting_scopes(DynamicsSettings)))
def test_a_setting_enters_the_keys_of_its_scope(tmp_path, path):
    """Changing one dynamics setting changes the case ids (every scope but run), the share
    key exactly for geometry, factor and batch scope, the system key exactly for factor
    scope, and never the geometry ids (no dynamics setting makes a static state)."""
    plan = plan_of(tmp_path)
    scope = setting_scopes(DynamicsSettings)[path]
    other = dataclasses.replace(plan, settings=apply_settings(plan.settings, {path: changed(get_path(plan.settings,
                                                                                                      path))}))
    (ids0, geo0, share0, sys0), (ids1, geo1, share1, sys1) = keys_of(plan), keys_of(other)
    assert (not set(ids0) & set(ids1)) == (scope in IN_CASE_ID)
    assert (share0 != share1) == (scope in SHARED)
    assert (sys0 != sys1) == (scope is Scope.FACTOR)
    assert geo0 == geo1


def test_the_settings_dict_is_declared_section_by_section(tmp_path):
    """Every section of the settings dict (what case ids hash) has a scope; the geometry
    ids hash those of geometry scope, the share key those of `SHARED`."""
    plan = plan_of(tmp_path)
    d = plan.settings_dict()
    assert set(d) == set(SECTION_SCOPES)
    shared = plan.settings_of(SHARED)
    assert set(shared) == {"catenary", "mesh", "statics", "analysis", "dynamics"}
    assert set(shared["dynamics"]) == {"backend", "time_step_s", "rayleigh_alpha_1_s", "rayleigh_beta_s",
                                       "steady_arm_stiffness_N_m"}
    bad = dataclasses.replace(plan)
    object.__setattr__(bad, "_settings_dict", {**d, "dynamics": {**d["dynamics"], "gain": 1.0}})
    with pytest.raises(KeyError, match="dynamics.gain: a setting without a scope"):
        bad.settings_of(SHARED)


def test_every_dynamics_key_names_a_setting_and_reaches_it(tmp_path):
    """Each [dynamics] key but backend and batch_cases names the setting it sets (with its
    default), and a value in the file arrives there; every setting but the reference
    solver's Newton details has a key."""
    section = DynamicsSection()
    named = {}
    for name, info in DynamicsSection.model_fields.items():
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        if name in ("backend", "batch_cases"):
            assert "setting" not in extra
            continue
        named[name] = extra["setting"]
        assert get_path(DynamicsSettings(), named[name]) == getattr(section, name)
    assert set(named.values()) == set(setting_scopes(DynamicsSettings)) - {"newton"} | {
        "newton.force_tolerance", "newton.max_iterations"}
    for name, path in named.items():
        value = changed(getattr(section, name))
        s = dynamics_settings(section.model_copy(update={name: value}))
        assert get_path(s, path) == value
        assert s == apply_settings(DynamicsSettings(), {path: value})
    text = tiny_scenario().replace("time_step_s = 0.002", "time_step_s = 0.002\nmax_solves = 7\nnewton_tolerance_N = 0.5")
    plan = plan_of(tmp_path, text)
    assert plan.settings.linearised.max_solves == 7 and plan.settings.newton.force_tolerance == 0.5


def test_kernel_columns_carry_their_settings(states):
    """Each per-lane column filled from a setting names a declared one of case or factor
    scope, and `pack` writes the case's value there (a changed value moves its column, and
    what derives from it)."""
    from sweep.dynamics.linearised import prepare_all

    scopes = setting_scopes(DynamicsSettings)
    columns = [c for c in layout.CASE_I_COLUMNS + layout.CASE_F_COLUMNS if c.setting]
    assert {c.setting for c in columns} == {p for p in scopes if p.startswith("linearised.") and scopes[p] is Scope.CASE
                                            and p != "linearised.geometric_window_m"} | {"contact_stiffness_N_m",
                                                                                         "max_displacement_m"}
    _, ideal, _, _ = states
    base = spec(ideal, 300.0, "base")
    ref = layout.pack(prepare_all([base]))
    for c in columns:
        table = "case_i" if c in layout.CASE_I_COLUMNS else "case_f"
        value = changed(get_path(base.settings, c.setting))
        other = dataclasses.replace(base, settings=apply_settings(base.settings, {c.setting: value}))
        packed = layout.pack(prepare_all([other]))
        j = getattr(layout, c.name)
        assert packed[table][0, j] == value
        diff = set(np.flatnonzero(packed[table][0] != ref[table][0]).tolist())
        # the head's reference height sits f_s / K_s below the wire: the contact stiffness moves it too
        assert diff == {j} | ({layout.F_ZP0_M} if c.name == "F_KS_N_M" else set()), c.name


def test_a_new_per_case_scalar_reaches_the_ids_the_sharing_the_twin_and_the_kernel_columns(states, tmp_path,
                                                                                             monkeypatch):
    """A setting added to `DynamicsSettings` with case scope and a kernel column naming it:
    its value changes the case ids, not the share key, the geometry ids or the system key;
    the twin's prepared case carries it; `pack` fills its column, after the declared ones."""
    from sweep.dynamics.linearised import prepare_all

    extended = dataclasses.make_dataclass("ExtendedSettings", [("gain_N_m", float, scoped(7.0, Scope.CASE))],
                                          bases=(DynamicsSettings,), frozen=True)
    assert setting_scopes(extended)["gain_N_m"] is Scope.CASE
    assert settings_scope_of(extended)["dynamics.gain_N_m"] is Scope.CASE

    def with_gain(settings, gain):
        return extended(**{f.name: getattr(settings, f.name) for f in dataclasses.fields(DynamicsSettings)},
                        gain_N_m=gain)

    plan = plan_of(tmp_path)
    a, b = (dataclasses.replace(plan, settings=with_gain(plan.settings, g)) for g in (7.0, 9.0))
    (ids_a, geo_a, share_a, sys_a), (ids_b, geo_b, share_b, sys_b) = keys_of(a), keys_of(b)
    assert not set(ids_a) & set(ids_b) and not set(ids_a) & set(keys_of(plan)[0])
    assert (geo_a, share_a, sys_a) == (geo_b, share_b, sys_b)

    column = layout.LaneColumn("F_GAIN_N_M", "gain_N_m")
    columns = layout.CASE_F_COLUMNS + (column,)
    monkeypatch.setattr(layout, "CASE_F_COLUMNS", columns)
    monkeypatch.setattr(layout, "F_ZP0_TRAILING", len(columns))
    _, ideal, _, _ = states
    s = spec(ideal, 300.0, "gain")
    pc = prepare_all([dataclasses.replace(s, settings=with_gain(s.settings, 9.0))])[0]
    assert pc.settings.gain_N_m == 9.0  # what the twin reads
    packed = layout.pack([pc])
    assert packed.case_f.shape[1] == len(columns) and packed.case_f[0, len(columns) - 1] == 9.0


# Digests of (case id, compute id, geometry id) of every case of the scenarios, computed by
# the code before the declaration (a9f74ca, 2026-12-22): ids must never change. The two
# studies were pinned when uq_paper.toml was rewritten (the same day; the Saltelli study it
# had gave 22f8624a1f5c7791 there), by the code of ebf2d7d.
IDS_BEFORE = {
    "quick.toml": ("490f44730df7c6b6", 9),
    "trains.toml": ("ec5c9cd4e05e9c84", 30),
    "defects.toml": ("80dae35e12851854", 80),
    "uq_paper.toml": ("0af0fe46b5a736be", 256),  # a Sobol' sample crossed with span-locked realisations
    "uq_paper_check.toml": ("575deecafde371ac", 3072),  # a Saltelli sample
}


@pytest.mark.parametrize("name", sorted(IDS_BEFORE))
def test_case_ids_are_those_of_before(name):
    study = build_study(load_scenario(REPO / "scenarios" / name))
    rows = [(c.case_id, c.compute_id, c.geometry_id) for p in study.points
            for c in expand_cases(p.plan, p.realisations, p.index)]
    assert (hashlib.sha256(json.dumps(rows).encode()).hexdigest()[:16], len(rows)) == IDS_BEFORE[name]


def test_every_declared_number_is_checked_for_finiteness(states):
    """`check_finite_inputs` refuses NaN in any declared setting (the Newton settings field
    by field), naming it; inf only where it is a value (the remainder's window)."""
    from sweep.dynamics.prepare import _setting_numbers, check_finite_inputs

    _, ideal, _, _ = states
    base = spec(ideal, 300.0, "base")
    paths = [p for p, _ in _setting_numbers(base.settings)]
    assert "newton.force_tolerance" in paths and "linearised.max_solves" in paths
    assert "linearised.geometric_nonlinearity" not in paths  # a boolean
    check_finite_inputs(base)
    for path in paths:
        bad = dataclasses.replace(base, settings=apply_settings(base.settings, {path: float("nan")}))
        with pytest.raises(ValueError, match=f"settings {path}"):
            check_finite_inputs(bad)
    inf = dataclasses.replace(base, settings=apply_settings(base.settings, {"linearised.geometric_window_m": np.inf}))
    check_finite_inputs(inf)
