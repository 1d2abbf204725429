"""Local catenary defects (docs/defects.md): what each kind is, its validation against a design,
and the height faults as a profile.

Kinds (spans and droppers counted from 1, droppers within their span along the track):

==========================  =====================================================================
``dropper_broken``          the dropper is removed after installation (its clamp masses stay)
``dropper_length_error_m``  its unstretched length is off by ``delta_m`` after installation
                            (> 0: longer, the contact wire hangs lower)
``point_mass``              a hard spot (splice, clamp, section insulator): ``mass_kg`` at
                            chainage ``x_m`` on the contact wire, added after installation
``height_fault``            a local bump (``amplitude_m`` > 0) or dip (< 0) of the contact wire,
                            a raised cosine of ``length_m`` centred at ``x_m``, built into the
                            TCUD targets like an irregularity (under ``rigid``: into z_r)
``wire_wear``               over ``length_m`` centred at ``x_m`` the contact wire has lost
                            ``wear_fraction`` of its cross-section: mass and EA scale by
                            ``1 - wear_fraction`` (after installation)
==========================  =====================================================================

"After installation": TCUD finds the design's lengths, then the defect changes the
structure and a forward static solve gives the state the train meets
(`sweep.defects.install`). A defect of zero severity (``delta_m``, ``mass_kg``,
``amplitude_m`` or ``wear_fraction`` 0) changes nothing and is left out, so its results are
bitwise those of no defect.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sweep.catenary.design import CatenaryDesign

KINDS = ("dropper_broken", "dropper_length_error_m", "point_mass", "height_fault", "wire_wear")
NO_DEFECTS = "none"  # the defect set of the intact catenary


@dataclass(frozen=True)
class Defect:
    """One defect; the fields a kind does not use stay None (see the module docstring)."""

    kind: str
    span: int | None = None
    dropper: int | None = None
    delta_m: float | None = None
    x_m: float | None = None
    mass_kg: float | None = None
    amplitude_m: float | None = None
    length_m: float | None = None
    wear_fraction: float | None = None

    @property
    def zero_severity(self) -> bool:
        return {"dropper_broken": False, "dropper_length_error_m": self.delta_m == 0.0,
                "point_mass": self.mass_kg == 0.0, "height_fault": self.amplitude_m == 0.0,
                "wire_wear": self.wear_fraction == 0.0}[self.kind]

    @property
    def installation(self) -> bool:
        """Applied to the shape-found catenary (every kind but the height fault)."""
        return self.kind != "height_fault"

    def describe(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass(frozen=True)
class DefectSet:
    name: str
    items: tuple[Defect, ...] = ()

    @property
    def active(self) -> tuple[Defect, ...]:
        """The items that change something (zero-severity ones left out)."""
        return tuple(d for d in self.items if not d.zero_severity)

    @property
    def height_faults(self) -> tuple[Defect, ...]:
        return tuple(d for d in self.active if d.kind == "height_fault")

    @property
    def installation(self) -> tuple[Defect, ...]:
        return tuple(d for d in self.active if d.installation)

    def describe(self) -> list[dict]:
        """What sets the results (case ids): the active items."""
        return [d.describe() for d in self.active]


class DefectError(ValueError):
    """A defect that does not fit the catenary: its ``field``, ``value`` and what was
    ``expected`` (in words)."""

    def __init__(self, field: str, value, expected: str):
        self.field, self.value, self.expected = field, value, expected
        super().__init__(f"{field} = {value!r}: expected {expected}")


def dropper_index(design: CatenaryDesign, span: int, dropper: int) -> int:
    """Index (along the track, `CatenaryDesign.dropper_table`) of dropper ``dropper`` of
    span ``span`` (both from 1). Raises DefectError naming what exists."""
    if not 1 <= span <= design.n_spans:
        raise DefectError("span", span, f"a span number 1..{design.n_spans}")
    n = len(design.dropper_positions_m[span - 1])
    if not 1 <= dropper <= n:
        raise DefectError("dropper", dropper, f"a dropper number 1..{n} (span {span} has {n})")
    return int(sum(len(p) for p in design.dropper_positions_m[: span - 1]) + dropper - 1)


REQUIRED = {"dropper_broken": ("span", "dropper"), "dropper_length_error_m": ("span", "dropper", "delta_m"),
            "point_mass": ("x_m", "mass_kg"), "height_fault": ("x_m", "amplitude_m", "length_m"),
            "wire_wear": ("x_m", "length_m", "wear_fraction")}


def check(design: CatenaryDesign, d: Defect) -> None:
    """Raise DefectError unless ``d`` fits ``design``: its keys those of its kind, the span
    and dropper existing, the chainage (and the stretch of a length) inside the section."""
    if d.kind not in KINDS:
        raise DefectError("kind", d.kind, f"one of {', '.join(KINDS)}")
    need = REQUIRED[d.kind]
    given = {k for k in d.describe() if k != "kind"}
    for k in need:
        if k not in given:
            raise DefectError(k, None, f"a value: a {d.kind} takes {', '.join(need)}")
    extra = sorted(given - set(need))
    if extra:
        raise DefectError(extra[0], getattr(d, extra[0]), f"no such key for a {d.kind} (it takes {', '.join(need)})")
    if d.span is not None:
        dropper_index(design, d.span, d.dropper)
    lo, hi = 0.0, design.length_m
    if d.x_m is not None and not lo < d.x_m < hi:
        raise DefectError("x_m", d.x_m, f"a chainage inside the section, between the anchors at {lo:g} and {hi:g} m")
    if d.length_m is not None and not d.length_m > 0:
        raise DefectError("length_m", d.length_m, "a length > 0 in m")
    if d.mass_kg is not None and not d.mass_kg >= 0:
        raise DefectError("mass_kg", d.mass_kg, "a mass >= 0 in kg")
    if d.wear_fraction is not None and not 0 <= d.wear_fraction < 1:
        raise DefectError("wear_fraction", d.wear_fraction, "the worn share of the cross-section, 0 <= w < 1")
    if d.length_m is not None and not (lo < d.x_m - d.length_m / 2 and d.x_m + d.length_m / 2 < hi):
        raise DefectError("length_m", d.length_m, f"a stretch x_m +- length_m / 2 = {d.x_m - d.length_m / 2:g}.."
                          f"{d.x_m + d.length_m / 2:g} m inside the anchors at {lo:g} and {hi:g} m")
    if d.kind == "height_fault" and not d.zero_severity:
        if not np.any(height_fault_m(d, design.keypoints()["x_m"]) != 0.0):
            raise DefectError("length_m", d.length_m, f"a fault at x_m = {d.x_m:g} long enough to cover a dropper or "
                              "steady-arm point, where TCUD sets the heights")


def location_m(design: CatenaryDesign, d: Defect) -> float:
    """Chainage of a defect (a dropper's from the design)."""
    if d.span is not None:
        return float(design.dropper_table()["x_m"][dropper_index(design, d.span, d.dropper)])
    return float(d.x_m)


def height_fault_m(d: Defect, x_m: np.ndarray) -> np.ndarray:
    """The raised cosine ``A (1 + cos(2 pi (x - x_c) / L)) / 2`` within ``L / 2`` of ``x_c``."""
    x = np.asarray(x_m, dtype=float)
    s = (x - d.x_m) / d.length_m
    return np.where(np.abs(s) < 0.5, d.amplitude_m * 0.5 * (1.0 + np.cos(2.0 * np.pi * s)), 0.0)


@dataclass(frozen=True)
class FaultProfile:
    """``z(x)`` of a set's height faults (a z_r term of the rigid method)."""

    faults: tuple[Defect, ...]

    def __call__(self, x_m):
        x = np.asarray(x_m, dtype=float)
        z = np.zeros(np.shape(x))
        for d in self.faults:
            z = z + height_fault_m(d, x)
        return z if np.ndim(x_m) else float(z)


@dataclass(frozen=True)
class SumProfile:
    """``z(x) = sum of parts(x)``: the rigid irregularity plus the height faults."""

    parts: tuple

    def __call__(self, x_m):
        z = self.parts[0](x_m)
        for p in self.parts[1:]:
            z = z + p(x_m)
        return z
