"""Base class for scenario sections: strict pydantic models.

Unknown keys are errors (``extra="forbid"``), types are not coerced (``strict=True``,
except that an integer is accepted where a float is expected), and models are frozen.
`sweep.scenario.loader` turns validation errors into `sweep.errors.ScenarioError`
naming the file, the dotted key path, the value and what was expected.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def key_info(constraint: str | None = None, unit: str | None = None, default: str | None = None) -> dict[str, Any]:
    """``json_schema_extra`` of a scenario Field for the key reference (`sweep.scenario.keys`,
    ``pantosweep keys``, docs/scenarios.md): the ``constraint`` that a validator or the loader
    checks (the Field's own bounds are read from it), a ``unit`` where the key's name has no
    unit suffix, and in words the ``default`` that a ``None`` default stands for."""
    items = (("constraint", constraint), ("unit", unit), ("default", default))
    return {k: v for k, v in items if v is not None}
