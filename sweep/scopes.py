"""What a result depends on, declared once: every setting that reaches a result has a *scope*.

The scope says what must be equal for two cases to share a computation, and so where the
setting enters (docs/development.md#inputs-by-scope):

=========  ====================================================  =============================
scope      what it sets                                          enters
=========  ====================================================  =============================
run        what is written and how (``[output]``, batch size)    nothing a result depends on
geometry   the mesh and the static state                         geometry id, share key, case id
factor     the linear system S of the linearised backends        system key, share key, case id
batch      what a batch carries for all its cases (`RunContext`)  share key, case id
case       a case's own values (a lane's columns in the kernel)   case id
step       a case's per-step arrays                               case id
=========  ====================================================  =============================

A dynamics setting declares its scope on its `sweep.dynamics.types.DynamicsSettings` field
(`scoped`; a dataclass-valued field without a scope is walked into); the sections of a
plan's settings dict declare theirs in `sweep.study.plan.SECTION_SCOPES`; a ``[dynamics]``
key of the scenario names the setting it sets (``json_schema_extra={"setting": path}``,
`sweep.scenario.schema`); a kernel column that carries a setting names it
(`kernels.layout.LaneColumn`). From these: the case id and the geometry id
(`sweep.run.cases`), the share key (`sweep.run.cases.share_key`), the system key
(`sweep.dynamics.linear_model.system_key`), the schema-to-settings mapping
(`apply_settings`) and the kernel's per-case columns and their fill
(`kernels.layout.lane_columns`).
"""

from __future__ import annotations

import dataclasses
import functools
from enum import Enum
from types import MappingProxyType
from typing import Any, Mapping


class Scope(str, Enum):
    RUN = "run"
    GEOMETRY = "geometry"
    FACTOR = "factor"
    BATCH = "batch"
    CASE = "case"
    STEP = "step"


# Must be equal for cases to run in one batch (on one static state and one factor).
SHARED = frozenset({Scope.GEOMETRY, Scope.FACTOR, Scope.BATCH})
# Enter the case id (every scope but run).
IN_CASE_ID = frozenset(Scope) - {Scope.RUN}


def scoped(default: Any = dataclasses.MISSING, scope: Scope = Scope.CASE, *,
           default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with its ``scope`` in its metadata."""
    return dataclasses.field(default=default, default_factory=default_factory, metadata={"scope": Scope(scope)})


@functools.lru_cache(maxsize=None)
def setting_scopes(settings_type: type) -> Mapping[str, Scope]:
    """Every setting of the dataclass ``settings_type`` by dotted path, with its scope: a
    field with a scope is one setting (a dataclass value too, as a whole); a dataclass-valued
    field without one is walked into. A field with neither raises TypeError: every setting
    must declare its scope."""
    out: dict[str, Scope] = {}
    hints = _field_types(settings_type)
    for f in dataclasses.fields(settings_type):
        scope = f.metadata.get("scope")
        if scope is not None:
            out[f.name] = Scope(scope)
            continue
        sub = hints.get(f.name)
        if isinstance(sub, type) and dataclasses.is_dataclass(sub):
            out.update({f"{f.name}.{k}": s for k, s in setting_scopes(sub).items()})
            continue
        raise TypeError(f"{settings_type.__name__}.{f.name}: a setting without a scope (declare it with "
                        "sweep.scopes.scoped: docs/development.md#inputs-by-scope)")
    return MappingProxyType(out)


def _field_types(cls: type) -> dict[str, Any]:
    """The field types of a dataclass (resolving the string annotations of
    ``from __future__ import annotations``), from the defaults where a type is a string."""
    import typing

    try:
        return typing.get_type_hints(cls)
    except Exception:  # noqa: BLE001 - an unresolvable annotation: fall back on the default's type
        out = {}
        for f in dataclasses.fields(cls):
            if f.default_factory is not dataclasses.MISSING:
                out[f.name] = type(f.default_factory())
            elif f.default is not dataclasses.MISSING:
                out[f.name] = type(f.default)
        return out


def get_path(obj: Any, path: str) -> Any:
    """``obj.a.b`` for ``path`` "a.b"."""
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def apply_settings(base: Any, values: dict[str, Any]) -> Any:
    """``base`` (a frozen dataclass) with the settings at each dotted path of ``values``
    replaced (nested dataclasses replaced in turn)."""
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for path, value in values.items():
        head, _, rest = path.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[head] = value
    for head, sub in nested.items():
        top[head] = apply_settings(top.get(head, getattr(base, head)), sub)
    return dataclasses.replace(base, **top) if top else base


def values_of(settings: Any, scopes: frozenset[Scope] | set[Scope]) -> tuple:
    """The values of the settings of ``settings`` (a dataclass) whose scope is in ``scopes``,
    in declaration order."""
    return tuple(get_path(settings, p) for p, s in setting_scopes(type(settings)).items() if s in scopes)


def restrict(d: dict[str, Any], scope_of: Mapping[str, Scope], keep: frozenset[Scope] | set[Scope]) -> dict[str, Any]:
    """The entries of the nested dict ``d`` whose dotted path's scope (``scope_of``: paths of
    entries or of sub-dicts) is in ``keep``; an entry whose path and prefixes have no scope
    raises KeyError (an undeclared setting)."""

    def walk(sub: dict[str, Any], prefix: str) -> dict[str, Any]:
        out = {}
        for k, v in sub.items():
            path = f"{prefix}{k}"
            scope = scope_of.get(path)
            if scope is None:
                if not isinstance(v, dict):
                    raise KeyError(f"{path}: a setting without a scope (docs/development.md#inputs-by-scope)")
                inner = walk(v, path + ".")
                if inner:
                    out[k] = inner
            elif scope in keep:
                out[k] = v
        return out

    return walk(d, "")


# The scope of each section of a plan's settings dict (`sweep.study.plan.RunPlan.settings_dict`,
# what case ids hash); the dynamics section's settings declare theirs on `DynamicsSettings`.
SECTION_SCOPES: Mapping[str, Scope | None] = MappingProxyType({
    "catenary": Scope.GEOMETRY, "mesh": Scope.GEOMETRY, "statics": Scope.GEOMETRY,
    "pantograph": Scope.CASE, "mean_force_target": Scope.CASE,  # each case carries its tuned pantograph
    "dynamics": None,  # by setting (`settings_scope_of`)
    "analysis": Scope.BATCH,  # the batch's RunContext: window, stretch, filter
})
# A batch runs one backend.
BACKEND_SCOPE = Scope.BATCH


def sections_of(scope: Scope) -> tuple[str, ...]:
    """The settings dict's sections of ``scope``."""
    return tuple(k for k, v in SECTION_SCOPES.items() if v is scope)


@functools.lru_cache(maxsize=8)
def settings_scope_of(settings_type: type) -> Mapping[str, Scope]:
    """Scope by dotted path of a plan's settings dict: its sections' and the dynamics
    settings' (those of ``settings_type``, the plan's `DynamicsSettings`)."""
    out = {k: v for k, v in SECTION_SCOPES.items() if v is not None}
    out["dynamics.backend"] = BACKEND_SCOPE
    out.update({f"dynamics.{k}": v for k, v in setting_scopes(settings_type).items()})
    return MappingProxyType(out)
