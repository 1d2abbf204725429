"""Scenario keys as a study addresses them: ``"catenary.contact_wire.tension_N"``,
``"pantograph.mass_kg[0]"`` (a list element), ``"defects.dip.items[0].amplitude_m"``.

`parse_key` checks a key against the scenario schema (an unknown name gets the closest valid
one, as in a file), refuses the keys whose sweeping is meaningless or unsafe (`REFUSED`),
and returns a `KeyPath`. `set_value` writes a value into the parsed TOML of a scenario, as if
the file said so; `scenario_value` reads the scenario's own value of a key (what the file
says, else the section's default, else the catenary preset's or the pantograph preset's
value), which ``relative = true`` multiplies and an index into an absent list needs.
"""

from __future__ import annotations

import copy
import inspect
import re
import typing
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from sweep.errors import ScenarioError, UnknownKeyError
from sweep.scenario.annotations import strip, union_members
from sweep.scenario.schema import ScenarioFile

# Keys a study may not vary, with the reason (a prefix ending in "." covers its table).
REFUSED = {
    "name": "the scenario's name names the run, not a case",
    "description": "free text, not a model input",
    "output.": "output options change what is written, not the results",
    "dynamics.backend": "the backend is how the cases run, not a model input (the backends are compared by "
                        "separate runs)",
    "dynamics.batch_cases": "the batch size changes how the cases are grouped, not their results",
    "sweep.": "the sweep's own keys are its dimensions already",
}

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


@dataclass(frozen=True)
class KeyPath:
    """A parsed key: ``text`` as written, ``parts`` the table names and list indices."""

    text: str
    parts: tuple[str | int, ...]

    @property
    def list_key(self) -> str:
        """The key without its trailing indices (``pantograph.mass_kg[0]`` -> ``pantograph.mass_kg``)."""
        return re.sub(r"(\[\d+\])+$", "", self.text)


def _split(text: str) -> tuple[str | int, ...] | None:
    parts: list[str | int] = []
    for piece in text.split("."):
        m = _PART.match(piece)
        if m is None:
            return None
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return tuple(parts)


def _list_member(ann: Any) -> Any | None:
    """The element annotation of ``ann`` where it is (or may be) a list."""
    ann = strip(ann)
    for m in union_members(ann) or [ann]:
        m = strip(m)
        if typing.get_origin(m) in (list, tuple):
            args = typing.get_args(m)
            return args[0] if args else Any
    return None


def _model_member(ann: Any) -> tuple[str, Any] | None:
    """``("model", cls)`` or ``("table", value annotation)`` where ``ann`` is a section or a
    dict of tables."""
    ann = strip(ann)
    for m in union_members(ann) or [ann]:
        m = strip(m)
        if inspect.isclass(m) and issubclass(m, BaseModel):
            return "model", m
        if typing.get_origin(m) is dict:
            return "table", typing.get_args(m)[1]
    return None


def parse_key(text: str, file, where: str) -> KeyPath:
    """Check ``text`` against the schema; ``where`` is the key the error names
    (``sweep.grid."KEY"``). ScenarioError for a malformed, unknown, non-leaf or refused key."""
    parts = _split(text)
    if not parts or not isinstance(parts[0], str):
        raise ScenarioError(file, where, text, "a dotted scenario key such as catenary.contact_wire.tension_N, "
                                               "list elements as [i] (pantograph.mass_kg[0])")
    for prefix, reason in REFUSED.items():
        if text == prefix or (prefix.endswith(".") and text.startswith(prefix)):
            raise ScenarioError(file, where, text, f"a key a study may vary: {reason}")
    ann: Any = ScenarioFile
    walked = ""
    for part in parts:
        if isinstance(part, int):
            element = _list_member(ann)
            if element is None:
                raise ScenarioError(file, where, text, f"an index only on a list: {walked} is not a list")
            ann, walked = element, f"{walked}[{part}]"
            continue
        member = _model_member(ann)
        if member is None:
            raise ScenarioError(file, where, text, f"a key inside a table: {walked} is a value, not a table")
        kind, inner = member
        if kind == "table":  # a name of the file's own (``defects.NAME``)
            ann, walked = inner, f"{walked}.{part}"
            continue
        info = inner.model_fields.get(part)
        if info is None:
            err = UnknownKeyError(file, f"{walked}.{part}".lstrip("."), None, list(inner.model_fields))
            hint = f"did you mean {err.suggestion}?" if err.suggestion else f"expected {err.expected}"
            raise ScenarioError(file, where, text, f"a key of the scenario: {err.key} is unknown; {hint}")
        ann, walked = info.annotation, f"{walked}.{part}".lstrip(".")
    if _model_member(ann) is not None and _list_member(ann) is None:
        raise ScenarioError(file, where, text, f"a value, not a table: name a key inside [{text}]")
    return KeyPath(text, parts)


def get_data(data: dict, path: KeyPath) -> Any:
    """The value the parsed TOML ``data`` holds at ``path``, or `MISSING`."""
    node: Any = data
    for part in path.parts:
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                return MISSING
            node = node[part]
        else:
            if not isinstance(node, dict) or part not in node:
                return MISSING
            node = node[part]
    return node


MISSING = object()


def set_value(data: dict, path: KeyPath, value: Any, own_list: Any = MISSING) -> dict:
    """A copy of the parsed TOML ``data`` with ``value`` at ``path``: tables are created
    where the file has none. An index into a list the file does not give needs that list
    (``own_list``: the scenario's own, e.g. the preset's masses); IndexError where the index
    is past its end."""
    # Copied along the path only: the rest is shared with ``data`` (nothing here or in the
    # validation changes it), which keeps a study of thousands of points fast.
    out = dict(data)
    node: Any = out
    parts = path.parts
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(part, int):
            node[part] = copy.copy(node[part])
            node = node[part]
            continue
        if part not in node:
            if isinstance(nxt, int):
                if own_list is MISSING:
                    raise IndexError(f"{path.list_key} is not in the file and has no value of its own to index")
                node[part] = list(own_list)
            else:
                node[part] = {}
        else:
            node[part] = copy.copy(node[part])
        node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            n = len(node) if isinstance(node, list) else 0
            raise IndexError(f"{path.list_key} has {n} element{'s' if n != 1 else ''} (indices 0 to {n - 1})")
        node[last] = value
    else:
        node[last] = value
    return out


# Where the catenary's resolved design keeps a key of [catenary] (absent: the same name).
_DESIGN_TABLES = {"contact_wire": "contact", "messenger_wire": "messenger"}


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, BaseModel):
        return value.model_dump(mode="json")
    return value


def scenario_value(scn, data: dict, path: KeyPath, pantograph=None) -> Any:
    """The scenario's own value of the key: what the file (its parsed TOML ``data``) says, else the section's default, else the catenary design's value (the
    preset with the file's overrides) or, for ``pantograph.*``, ``pantograph`` (the preset
    with overrides, `sweep.study.plan`); None where it has none (an optional key left out)."""
    value = get_data(data, path)
    if value is not MISSING:
        return value
    node: Any = scn.raw
    for part in path.parts:
        node = node[part] if isinstance(part, int) else (node.get(part) if isinstance(node, dict)
                                                        else getattr(node, part, None))
        if node is None:
            break
    if node is not None:
        return _plain(node)
    head = path.parts[0]
    if head == "catenary":
        obj: Any = scn.catenary
        for part in path.parts[1:]:
            if isinstance(part, int):
                obj = obj[part] if isinstance(obj, (list, tuple)) and part < len(obj) else None
            else:
                obj = getattr(obj, _DESIGN_TABLES.get(part, part), None)
            if obj is None:
                return None
        return _plain(obj)
    if head == "pantograph" and pantograph is not None and len(path.parts) >= 2:
        obj = getattr(pantograph, str(path.parts[1]), None)
        for part in path.parts[2:]:
            obj = obj[part] if isinstance(obj, (list, tuple)) and isinstance(part, int) and part < len(obj) else None
        return _plain(obj)
    return None


def own_list(scn, data: dict, path: KeyPath, pantograph=None) -> Any:
    """The list an indexed key's index points into (the scenario's own), or MISSING."""
    if not isinstance(path.parts[-1], int):
        return MISSING
    i = len(path.parts) - 1
    while isinstance(path.parts[i - 1], int):
        i -= 1
    parent = KeyPath(path.list_key, path.parts[:i])
    value = scenario_value(scn, data, parent, pantograph)
    return MISSING if value is None else value
