"""As-built dropper positions (``irregularity.dropper_position_std_m``, docs/model.md#as-built-dropper-positions).

A line is not built exactly as designed: each dropper's chainage deviates from its design
position (Song, Jiang, Nåvik, Rønnquist, Railway Eng. Sci. 29 (2021) 350–361 draw dropper
positions as Gaussian together with a PSD vertical irregularity). With a standard deviation
σ > 0, realisation k of a sweep draws every dropper's position as

    p' = p + δ,   δ ~ N(0, σ²) truncated to [-3σ, +3σ] (and to the dropper's room),

independently for every dropper, from its design position p (its distance from the span's
first support).

Clearance rule
    Droppers keep their order and their span, and never come closer than `MIN_CLEARANCE_M`
    to a neighbouring dropper or to a support (registration point). Each dropper may move
    within its *room*: towards a neighbouring dropper of its span by half their design gap
    less ``MIN_CLEARANCE_M / 2`` (so that two neighbours moving towards each other keep
    ``MIN_CLEARANCE_M`` between them, whatever the other one draws), towards a support by
    the design gap less ``MIN_CLEARANCE_M`` (supports do not move). The draw is truncated at
    ``min(3σ, room)`` on each side (`truncation_bounds_m`).

Impossible σ
    A σ whose 3σ exceeds the smallest room of any dropper of the design is refused
    (`std_problem`, a `ScenarioError` naming the key): the clearance would then cut the
    distribution tighter than ±3σ there, so the positions would no longer be the stated
    ±3σ-truncated Gaussian. For every accepted σ the truncation is exactly ±3σ for every
    dropper (the room bound is kept in the code as the rule, and never binds), so every δ/σ
    is a standard normal truncated at ±3: standard deviation `TRUNCATED_STD_FACTOR` σ.

Seeding
    Realisation k of base seed ``seed`` (``irregularity.seed``) draws its droppers, in track
    order, by inversion from one uniform each of
    ``numpy.random.default_rng(numpy.random.SeedSequence([seed, k, SEED_TAG]))``: the same on
    every machine, independent of how many realisations are drawn and of the other
    realisations, and independent of the irregularity's own draws (the PSD model uses
    ``SeedSequence([seed, k])``, the span-locked model the tags 1, 2 and 3). A record or no
    irregularity has one realisation, 0, drawn the same way.

The as-built design (`as_built_design`) is the design with the drawn positions: same spans,
same number of droppers per span in the same order, so a dropper keeps its identity
(span and number, `CatenaryDesign.dropper_table`'s ``dropper_id``; what defects refer to).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.special import ndtr, ndtri

from sweep.catenary.design import CatenaryDesign

MIN_CLEARANCE_M = 0.5  # droppers never closer than this to a neighbouring dropper or a support
TRUNCATION_SIGMAS = 3.0
SEED_TAG = 0x44524F50  # "DROP": the dropper positions' stream of a realisation

# Standard deviation of N(0, 1) truncated to [-3, 3]: sqrt(1 - 2 a phi(a) / (2 Phi(a) - 1)), a = 3.
TRUNCATED_STD_FACTOR = float(np.sqrt(1.0 - 2.0 * TRUNCATION_SIGMAS * np.exp(-0.5 * TRUNCATION_SIGMAS**2)
                                     / np.sqrt(2.0 * np.pi) / (2.0 * ndtr(TRUNCATION_SIGMAS) - 1.0)))

Positions = tuple[tuple[float, ...], ...]


def dropper_rooms_m(design: CatenaryDesign) -> tuple[np.ndarray, np.ndarray]:
    """(n_droppers,) each twice, in track order: how far each dropper may move back
    (towards the previous dropper or support) and forward, by the clearance rule (module
    docstring)."""
    back, fwd = [], []
    c = MIN_CLEARANCE_M
    for L, pos in zip(design.span_lengths_m, design.dropper_positions_m):
        p = np.asarray(pos, dtype=float)
        edges = np.concatenate([[0.0], p, [float(L)]])
        gap_back, gap_fwd = p - edges[:-2], edges[2:] - p
        n = p.size
        b = 0.5 * gap_back - 0.5 * c
        f = 0.5 * gap_fwd - 0.5 * c
        b[0] = gap_back[0] - c  # towards the span's first support
        f[n - 1] = gap_fwd[n - 1] - c  # towards its second support
        back.append(b)
        fwd.append(f)
    return np.concatenate(back), np.concatenate(fwd)


def largest_std_m(design: CatenaryDesign) -> float:
    """The largest σ the design accepts: the smallest room over 3 (<= 0: none)."""
    back, fwd = dropper_rooms_m(design)
    return float(min(back.min(), fwd.min()) / TRUNCATION_SIGMAS)


def std_problem(design: CatenaryDesign, sigma_m: float) -> str | None:
    """What is wrong with ``sigma_m`` for ``design`` (an "expected ..." phrase), or None."""
    if not sigma_m > 0.0:
        return None
    back, fwd = dropper_rooms_m(design)
    rooms = np.minimum(back, fwd)
    i = int(np.argmin(rooms))
    room = float(rooms[i])
    if TRUNCATION_SIGMAS * sigma_m <= room:
        return None
    table = design.dropper_table()
    span = int(table["span"][i])
    number = i - int(np.searchsorted(table["span"], span)) + 1
    toward = "back" if back[i] <= fwd[i] else "forward"
    rule = (f"droppers keep their order and stay at least {MIN_CLEARANCE_M:g} m from a neighbouring dropper and "
            f"from a support, so each moves at most half the gap to a neighbour less {MIN_CLEARANCE_M / 2:g} m, or "
            f"the gap to a support less {MIN_CLEARANCE_M:g} m")
    where = f"dropper {number} of span {span + 1} has {room:g} m ({toward})"
    if room <= 0.0:
        return f"0 (no standard deviation > 0 fits this catenary: {rule}; {where})"
    return (f"a standard deviation of at most {room / TRUNCATION_SIGMAS:g} m for this catenary: the draw is a "
            f"Gaussian truncated at +-3 sigma = +-{TRUNCATION_SIGMAS * sigma_m:g} m, and {rule}; {where}")


def truncation_bounds_m(design: CatenaryDesign, sigma_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(n_droppers,) lower (<= 0) and upper (>= 0) bounds of δ: ±3σ within the room."""
    back, fwd = dropper_rooms_m(design)
    t = TRUNCATION_SIGMAS * sigma_m
    return -np.minimum(t, np.maximum(back, 0.0)), np.minimum(t, np.maximum(fwd, 0.0))


def position_rng(seed: int, k: int) -> np.random.Generator:
    """The generator of realisation ``k``'s dropper positions (module docstring)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(k), SEED_TAG]))


def as_built_positions(design: CatenaryDesign, sigma_m: float, seed: int, k: int) -> Positions:
    """Realisation ``k``'s dropper positions, per span like
    `CatenaryDesign.dropper_positions_m` (distances from the span's first support); the
    design's own positions for ``sigma_m`` 0. Raises ValueError for a σ `std_problem`
    refuses."""
    if sigma_m == 0.0:
        return design.dropper_positions_m
    problem = std_problem(design, sigma_m)
    if problem is not None:
        raise ValueError(f"dropper_position_std_m = {sigma_m!r}: expected {problem}")
    lo, hi = truncation_bounds_m(design, sigma_m)
    u = position_rng(seed, k).random(lo.size)
    a, b = ndtr(lo / sigma_m), ndtr(hi / sigma_m)
    delta = np.clip(sigma_m * ndtri(a + u * (b - a)), lo, hi)
    out, i = [], 0
    for pos in design.dropper_positions_m:
        n = len(pos)
        out.append(tuple(float(p + d) for p, d in zip(pos, delta[i: i + n])))
        i += n
    return tuple(out)


def as_built_design(design: CatenaryDesign, positions: Positions) -> CatenaryDesign:
    """``design`` with the dropper ``positions`` (the same count per span, in order)."""
    if [len(p) for p in positions] != [len(p) for p in design.dropper_positions_m]:
        raise ValueError("as-built positions need the design's number of droppers in every span")
    if positions == design.dropper_positions_m:
        return design
    return dataclasses.replace(design, dropper_positions_m=tuple(tuple(float(x) for x in p) for p in positions))


def realisation_design(design: CatenaryDesign, sigma_m: float, seed: int, k: int) -> CatenaryDesign:
    """The as-built design of realisation ``k`` (``design`` itself for ``sigma_m`` 0)."""
    if sigma_m == 0.0:
        return design
    return as_built_design(design, as_built_positions(design, sigma_m, seed, k))
