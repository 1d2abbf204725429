"""Reading the schema's type annotations: the one set of helpers the loader (its error
messages) and the key list (`sweep.scenario.keys`) share."""

from __future__ import annotations

import types
import typing
from typing import Any, Union

from pydantic.fields import FieldInfo


def strip(ann: Any) -> Any:
    """Remove ``Annotated`` wrappers (constraints are read separately)."""
    while typing.get_origin(ann) is typing.Annotated:
        ann = typing.get_args(ann)[0]
    return ann


def union_members(ann: Any) -> list[Any]:
    """Members of a union other than None ([] when ``ann`` is not a union)."""
    if typing.get_origin(ann) in (Union, types.UnionType):
        return [a for a in typing.get_args(ann) if a is not type(None)]
    return []


def constraints(ann: Any, metadata: list[Any]) -> tuple[Any, list[Any]]:
    """Unwrap ``Annotated`` and collect annotated-types constraints (from FieldInfo too)."""
    found: list[Any] = []
    for m in metadata:
        found.extend(m.metadata if isinstance(m, FieldInfo) else [m])
    while typing.get_origin(ann) is typing.Annotated:
        base, *extra = typing.get_args(ann)
        for m in extra:
            found.extend(m.metadata if isinstance(m, FieldInfo) else [m])
        ann = base
    return ann, found
