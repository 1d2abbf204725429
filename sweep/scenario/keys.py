"""The scenario key reference, generated from the pydantic schema (`sweep.scenario.schema`).

One `Key` per field of every section model, by its dotted path as written in TOML
(``catenary.contact_wire.tension_N``); a table of named tables is ``defects.NAME`` and the
tables of a list ``defects.NAME.items[].kind``. Each key has its type, its constraint (the
Field's bounds and lengths, ``Literal`` choices, and the ``constraint`` of
`sweep.scenario.base.key_info` for what a validator or the loader checks), its default, its
unit (``key_info``'s ``unit``, else from the name's suffix: ``_N``, ``_m``, ``_kmh``, ...)
and its description.

``pantosweep keys`` prints them and docs/scenarios.md holds `markdown()` between the
`BEGIN` and `END` markers (``docs/gen_scenarios.py`` rewrites it; a test checks it).
"""

from __future__ import annotations

import difflib
import inspect
import json
import math
import typing
from dataclasses import dataclass
from typing import Any, Literal

import annotated_types
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from sweep.errors import InputError
from sweep.scenario.annotations import constraints as _unwrap
from sweep.scenario.annotations import strip as _strip
from sweep.scenario.annotations import union_members as _members

BEGIN = "<!-- keys:begin -->"
END = "<!-- keys:end -->"

# Unit of a key from the end of its name, longest suffix first.
UNIT_SUFFIXES = (
    ("_Ns2_m2", "N s²/m²"), ("_Ns_m", "N s/m"), ("_N_m", "N/m"), ("_kg_m", "kg/m"), ("_per_m", "1/m"),
    ("_1_s", "1/s"), ("_kmh", "km/h"), ("_hz", "Hz"), ("_pct", "%"), ("_kg", "kg"), ("_mm", "mm"),
    ("_ms", "ms"), ("_N", "N"), ("_m", "m"), ("_s", "s"),
)
NAME = "NAME"  # the path segment of a table of named tables


@dataclass(frozen=True)
class Key:
    """One scenario key. ``owner`` and ``field`` name the schema model and field it comes from."""

    path: str
    type: str
    constraint: str
    default: str
    unit: str
    description: str
    section: str  # the top-level table ("" for top-level keys)
    owner: str
    field: str
    default_is_value: bool = False  # ``default`` is a TOML value (not words such as "required")


# --- the walk ---------------------------------------------------------------------------------


def scenario_keys() -> list[Key]:
    """Every key of a scenario file, in schema order (a table's row before its keys)."""
    from sweep.scenario.schema import ScenarioFile

    out: list[Key] = []
    _walk(ScenarioFile, "", "", out)
    return out


def _walk(model: type[BaseModel], prefix: str, section: str, out: list[Key]) -> None:
    for name, info in model.model_fields.items():
        path = f"{prefix}.{name}" if prefix else name
        sec = section or (name if _table_of(info.annotation) else "")
        kind, inner = _table_of(info.annotation) or ("value", None)
        if kind == "named":
            path = f"{path}.{NAME}"
        typ, cons = ("table", []) if kind in ("table", "named") else _describe(info.annotation, info.metadata)
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        if extra.get("constraint"):
            cons = [*cons, str(extra["constraint"])]
        if len(cons) > 1:  # "finite" goes without saying next to another constraint
            cons = [c for c in cons if c not in ("finite", "each finite", "each: each finite")]
        description = info.description or ""
        if kind == "named":
            description += f" (one [{path}] table each)" if description else ""
        default, is_value = _default(info, path, kind)
        out.append(Key(
            path=path, type=typ, constraint="; ".join(cons), default=default, default_is_value=is_value,
            unit=str(extra.get("unit") or _unit(name)), description=description, section=sec,
            owner=model.__name__, field=name,
        ))
        if inner is not None:
            _walk(inner, f"{path}[]" if kind == "list" else path, sec, out)


def _table_of(ann: Any) -> tuple[str, type[BaseModel]] | None:
    """("table" | "named" | "list", model) when ``ann`` is a section model, a dict of them
    (named tables) or a list of them; else None."""
    for a in _members(_strip(ann)) or [_strip(ann)]:
        a = _strip(a)
        origin, args = typing.get_origin(a), typing.get_args(a)
        if _is_model(a):
            return "table", a
        if origin is dict and args and _is_model(_strip(args[-1])):
            return "named", _strip(args[-1])
        if origin is list and args and _is_model(_strip(args[0])):
            return "list", _strip(args[0])
    return None


def _is_model(a: Any) -> bool:
    return inspect.isclass(a) and issubclass(a, BaseModel)








_NOUNS = {float: "number", int: "integer", str: "string", bool: "boolean"}


def _describe(ann: Any, metadata: list[Any]) -> tuple[str, list[str]]:
    """(type, constraints) of an annotation, e.g. ("list of numbers", ["non-empty", "each > 0"])."""
    ann, cons = _unwrap(ann, list(metadata))
    members = _members(ann)
    if len(members) > 1:
        parts = [_describe(m, []) for m in members]
        typ = " or ".join(dict.fromkeys(t for t, _ in parts))
        with_cons = [(t, c) for t, c in parts if c]
        if len(with_cons) > 1:  # say which member each constraint is of
            return typ, ["; ".join(f"{t.split(' ')[0]}: {', '.join(c)}" for t, c in with_cons)]
        return typ, [x for _, c in with_cons for x in c]
    if members:
        return _describe(members[0], cons)
    origin = typing.get_origin(ann)
    if origin is Literal:
        values = typing.get_args(ann)
        typ = " or ".join(dict.fromkeys(_NOUNS.get(type(v), type(v).__name__) for v in values))
        return typ, ["one of " + ", ".join(_toml(v) for v in values)]
    if origin in (list, tuple):
        args = typing.get_args(ann)
        elem_t, elem_c = _describe(args[0], []) if args else ("value", [])
        own = []
        for c in cons:
            if isinstance(c, annotated_types.MinLen) and c.min_length > 0:
                own.append("non-empty" if c.min_length == 1 else f"at least {c.min_length} items")
            elif isinstance(c, annotated_types.MaxLen):
                own.append(f"at most {c.max_length} items")
        if elem_c:
            scalar = typing.get_origin(_strip(args[0])) not in (list, tuple)
            own.append(("each " if scalar else "each: ") + ", ".join(elem_c))
        return f"list of {_plural(elem_t)}", own
    if _is_model(ann):
        return "table", []
    return _NOUNS.get(ann, getattr(ann, "__name__", str(ann))), _bounds(cons, ann is float)


def _plural(t: str) -> str:
    if t.startswith("list of "):
        return "lists of " + t[len("list of "):]
    return " or ".join(w + "s" for w in t.split(" or "))


def _bounds(cons: list[Any], is_float: bool) -> list[str]:
    lo = hi = None
    finite = None
    for c in cons:
        if isinstance(c, annotated_types.Gt):
            lo = ("(", c.gt)
        elif isinstance(c, annotated_types.Ge):
            lo = ("[", c.ge)
        elif isinstance(c, annotated_types.Lt):
            hi = (")", c.lt)
        elif isinstance(c, annotated_types.Le):
            hi = ("]", c.le)
        elif getattr(c, "allow_inf_nan", None) is not None:
            finite = not c.allow_inf_nan
    out = []
    if lo and hi:
        out.append(f"in {lo[0]}{_num(lo[1])}, {_num(hi[1])}{hi[0]}")
    elif lo:
        out.append(f"{'>' if lo[0] == '(' else '>='} {_num(lo[1])}")
    elif hi:
        out.append(f"{'<' if hi[0] == ')' else '<='} {_num(hi[1])}")
    elif finite and is_float:
        out.append("finite")
    if finite is False and is_float:
        out.append("inf allowed")
    return out


def _num(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _toml(v: Any) -> str:
    """A value as written in TOML."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    return str(v)


def _default(info: FieldInfo, path: str, kind: str) -> tuple[str, bool]:
    """The default as shown and whether it is a TOML value."""
    if info.is_required():
        return "required", False
    if kind in ("table", "named") and info.default_factory is not None:
        return ("none" if kind == "named" else ""), False  # a table of defaults: its keys say them
    value = info.default_factory() if info.default_factory is not None else info.default  # type: ignore[call-arg]
    if value is PydanticUndefined:
        return "required", False
    if value is None:
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        if extra.get("default"):
            return str(extra["default"]), False
        # "[catenary]: every optional key is None when absent, meaning keep the preset's value" (schema)
        return ("preset" if path.startswith("catenary.") else "—"), False
    if isinstance(value, BaseModel):
        return "", False
    return _toml(value), True


def _unit(name: str) -> str:
    return next((unit for suffix, unit in UNIT_SUFFIXES if name.endswith(suffix)), "")


# --- selection ----------------------------------------------------------------------------------


def _segments(path: str) -> list[str]:
    return [s.removesuffix("[]") for s in path.split(".")]


def _under(key: Key, prefix: list[str]) -> bool:
    segs = _segments(key.path)
    return len(segs) >= len(prefix) and all(s == p or s == NAME for s, p in zip(segs, prefix))


def select(prefix: str | None = None, keys: list[Key] | None = None) -> list[Key]:
    """The keys at or under the dotted ``prefix`` (all without one); a ``[defects.NAME]``
    table's keys match any name (``defects.broken_mid.items``). An unknown prefix raises
    `InputError` naming the closest known one."""
    keys = scenario_keys() if keys is None else keys
    if not prefix or not prefix.strip("."):
        return keys
    prefix = prefix.strip().strip(".")
    chosen = [k for k in keys if _under(k, _segments(prefix))]
    if chosen:
        return chosen
    known = sorted({".".join(_segments(k.path)[:n]) for k in keys for n in range(1, len(_segments(k.path)) + 1)})
    close = difflib.get_close_matches(prefix, known, n=1, cutoff=0.6)
    hint = f"did you mean {close[0]}?" if close else "the top-level keys are " + ", ".join(
        dict.fromkeys(_segments(k.path)[0] for k in keys))
    raise InputError(f"no scenario key {prefix!r}: {hint}")


def sections(keys: list[Key]) -> dict[str, list[Key]]:
    """The keys by top-level section, in schema order ("" first: the top-level keys)."""
    out: dict[str, list[Key]] = {}
    for k in keys:
        out.setdefault(k.section, []).append(k)
    return dict(sorted(out.items(), key=lambda kv: kv[0] != ""))


def section_title(section: str, rows: list[Key]) -> str:
    """``[catenary]``, ``[defects.NAME]``; "" for the top-level keys."""
    if not section:
        return ""
    return f"[{rows[0].path}]" if rows and rows[0].section == section and rows[0].type == "table" else f"[{section}]"


def section_description(section: str) -> str:
    from sweep.scenario.schema import ScenarioFile

    info = ScenarioFile.model_fields.get(section)
    return (info.description or "") if info is not None else ""


# --- output -------------------------------------------------------------------------------------

COLUMNS = ("key", "type", "constraint", "default", "unit", "description")


def _row(k: Key) -> tuple[str, ...]:
    return (k.path, k.type, k.constraint, k.default, k.unit, k.description)


def _md(text: str) -> str:
    return text.replace("|", "\\|")




def markdown(keys: list[Key] | None = None) -> str:
    """Markdown tables, one per top-level section (the generated part of docs/scenarios.md)."""
    keys = scenario_keys() if keys is None else keys
    parts = []
    for section, rows in sections(keys).items():
        title = f"### `{section_title(section, rows)}`" if section else "### Top-level keys"
        lines = [title, ""]
        if section_description(section):
            lines += [section_description(section)[0].upper() + section_description(section)[1:] + ".", ""]
        lines += ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
        for k in rows:
            cells = (f"`{k.path}`", k.type, k.constraint, f"`{k.default}`" if k.default_is_value else k.default,
                     k.unit, k.description)
            lines.append("| " + " | ".join(_md(c) for c in cells) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


def tsv(keys: list[Key]) -> str:
    """Tab-separated lines with a header (for pipes: ``pantosweep keys | grep _kmh``)."""
    return "\n".join("\t".join(r) for r in [COLUMNS, *map(_row, keys)]) + "\n"


STYLES = ("bold cyan", "green", "yellow", "magenta", "blue", "")  # of the columns, on a terminal


def rich_tables(keys: list[Key], width: int = 160) -> list[Any]:
    """Renderables for a terminal ``width`` columns wide, one per top-level section: a
    `rich.table.Table` from 120 columns on, else each key on a line and its details indented
    below it (all plain text: no rich markup)."""
    from rich.table import Table
    from rich.text import Text

    out: list[Any] = []
    for section, rows in sections(keys).items():
        title = Text(section_title(section, rows) or "top-level keys", style="bold")
        if width < 120:
            text = Text()
            text.append_text(title)
            for k in rows:
                text.append(f"\n{k.path}\n", style=STYLES[0])
                details = [(k.type + (f", {k.constraint}" if k.constraint else ""), STYLES[1]),
                           (k.default if k.default in ("required", "—", "") else f"default {k.default}", STYLES[3]),
                           (k.unit, STYLES[4])]
                text.append("    ")
                for i, (part, style) in enumerate(p for p in details if p[0] not in ("", "—")):
                    text.append(" · " if i else "")
                    text.append(part, style=style)
                if k.description:
                    text.append(f"\n    {k.description}")
            out.append(text)
            continue
        table = Table(title=title, title_justify="left", expand=False)
        for c, style in zip(COLUMNS, STYLES):
            table.add_column(c, style=style, overflow="fold", no_wrap=c in ("key", "unit"),
                             ratio=2 if c in ("constraint", "description") else 1 if c != "key" else None)
        for k in rows:
            table.add_row(*(Text(c) for c in _row(k)))
        out.append(table)
    return out


def replace_generated(text: str, generated: str) -> str:
    """``text`` with the part between the `BEGIN` and `END` markers replaced by ``generated``."""
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ValueError(f"expected one {BEGIN} before one {END}")
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    return f"{head}{BEGIN}\n\n{generated}\n{END}{tail}"


def generated_part(text: str) -> str:
    """The part of ``text`` between the markers, as `replace_generated` writes it."""
    inner = text.split(BEGIN, 1)[1].split(END, 1)[0]
    return inner.removeprefix("\n\n").removesuffix("\n")
