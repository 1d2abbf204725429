"""A parameter study: the scenario's ``[sweep.grid]`` and ``[sweep.sample]`` as points.

A point is the scenario with some keys set to one grid value each and/or one design sample:
its parsed TOML with those values written in (`sweep.study.keys.set_value`), loaded and
planned exactly as a file would be (`sweep.scenario.loader.scenario_from_data`,
`sweep.study.plan.build_plan`), so a point's cases have the ids the same scenario gets with
the values written into the file, and a value the file could not hold is refused with the
error the file would get, naming ``sweep.grid."KEY"[j]`` or the sampled parameter, the
sample and the value. Nothing is clipped.

Points are the grid's cartesian product (keys in the file's order, the last varying
fastest), each crossed with the samples 0..n-1 of the design (`sweep.study.design`):
``point = grid_index * n_samples + sample``. A scenario without a study is one point with
no values; its plan is the scenario's own.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from sweep.errors import ScenarioError
from sweep.study.plan import build_plan, resolved_pantograph
from sweep.scenario.loader import Scenario, scenario_from_data
from sweep.study.keys import KeyPath, own_list, parse_key, scenario_value, set_value

NO_SAMPLE = -1  # the sample column of a run without a sampled design
# Designs whose points are compared in sets (Saltelli's A, AB_i, B; Morris trajectories): a
# sample paired with the realisations would put the members of a set on different ones.
NOT_PAIRABLE = frozenset({"saltelli", "morris"})


@dataclass(frozen=True)
class SampleSpec:
    design: str
    n: int
    seed: int
    pair_with_realisations: bool
    keys: tuple[KeyPath, ...]
    marginals: tuple[Any, ...]  # sweep.study.design.Marginal, one per key
    values: np.ndarray  # (n_points, D) the draws on the scenario's own values, sample k in row k
    factors: np.ndarray | None = None  # the same, a relative marginal's column unscaled (its factors)

    @property
    def n_points(self) -> int:
        return int(self.values.shape[0])


@dataclass(frozen=True)
class Point:
    index: int
    sample: int  # NO_SAMPLE without a sampled design
    values: dict[str, Any]  # key -> value, the grid's keys first
    plan: Any  # sweep.study.plan.RunPlan of the scenario with these values
    realisations: tuple[int, ...] | None = None  # paired with a sample: its realisation only


@dataclass(frozen=True)
class Study:
    grid: dict[str, list[Any]]
    sample: SampleSpec | None
    points: tuple[Point, ...]
    warnings: tuple[str, ...] = ()

    @property
    def keys(self) -> tuple[str, ...]:
        """The study's keys: the grid's, then the sampled ones."""
        return tuple(self.grid) + (tuple(k.text for k in self.sample.keys) if self.sample else ())

    @property
    def is_study(self) -> bool:
        return bool(self.keys)

    def describe(self) -> dict[str, Any]:
        """The provenance's ``study`` block (docs/outputs.md#parameter-studies)."""
        sample = None
        if self.sample is not None:
            s = self.sample
            sample = {"design": s.design, "n": s.n, "seed": s.seed, "n_points": s.n_points,
                      "pair_with_realisations": s.pair_with_realisations, "names": [k.text for k in s.keys],
                      "parameters": {k.text: {"distribution": m.distribution, **m.params, "relative": m.relative}
                                     for k, m in zip(s.keys, s.marginals)}}
            if s.design == "saltelli":
                sample["second_order"] = True
            if s.design == "morris":
                from sweep.study.design import MORRIS_LEVELS

                sample["levels"] = MORRIS_LEVELS
        return {"keys": list(self.keys), "grid": self.grid, "sample": sample, "n_points": len(self.points)}


def _grid_where(key: str, j: int | None = None) -> str:
    return f'sweep.grid."{key}"' + (f"[{j}]" if j is not None else "")


def _sample_where(key: str) -> str:
    return f'sweep.sample.parameters."{key}"'


def build_study(scn: Scenario) -> Study:
    """The points of ``scn`` (see the module docstring)."""
    grid_table = scn.sweep.grid or {}
    sample_table = scn.sweep.sample
    if not grid_table and sample_table is None:
        plan = build_plan(scn)
        return Study({}, None, (Point(0, NO_SAMPLE, {}, plan),), ())
    import copy
    import tomllib

    data = copy.deepcopy(scn.data) if scn.data is not None else tomllib.loads(scn.text)
    base = _without_study(data)
    base_scn = scenario_from_data(base, scn.path, scn.text)
    pantograph = resolved_pantograph(base_scn)  # the own value of pantograph.* keys
    grid_keys = [parse_key(k, scn.path, _grid_where(k)) for k in grid_table]
    sample, warnings = _sample(scn, base_scn, base, sample_table, pantograph) if sample_table is not None else (None, ())
    sampled = {k.text for k in sample.keys} if sample else set()
    for k in grid_keys:
        if k.text in sampled:
            raise ScenarioError(scn.path, _sample_where(k.text), k.text,
                                f'a key either in [sweep.grid] or in [sweep.sample], not both ({k.text} is in both)')
    own = {k.text: own_list(base_scn, base, k, pantograph) for k in grid_keys + list(sample.keys if sample else [])}

    combos = list(itertools.product(*[list(enumerate(grid_table[k.text])) for k in grid_keys]))
    n_samples = sample.n_points if sample else 1
    points: list[Point] = []
    for g, combo in enumerate(combos):
        grid_values = {path.text: v for path, (_, v) in zip(grid_keys, combo)}
        grid_where = {path.text: ("grid", j) for path, (j, _) in zip(grid_keys, combo)}
        grid_data = base
        for path in grid_keys:
            grid_data = _set(scn, grid_data, path, grid_values[path.text], own[path.text], grid_where[path.text])
        draws, own_g = (sample.values if sample else None), own
        if sample is not None and grid_keys and (any(m.relative for m in sample.marginals)
                                                 or any(isinstance(k.parts[-1], int) for k in sample.keys)):
            # The sample on this grid point: a relative marginal scales the point's own value
            # of its key, a list key keeps the point's own other entries (a grid over a preset
            # changes both).
            draws, own_g = _sample_on(scn, sample, grid_data, grid_values, grid_where, own)
        for k in range(n_samples):
            values: dict[str, Any] = dict(grid_values)
            where: dict[str, tuple[str, int | None]] = dict(grid_where)
            point_data = grid_data
            if sample:
                for d, path in enumerate(sample.keys):
                    values[path.text] = float(draws[k, d])
                    where[path.text] = ("sample", k)
                    point_data = _set(scn, point_data, path, values[path.text], own_g[path.text], where[path.text])
            plan = _point_plan(scn, point_data, values, where)
            realisations = None
            if sample is not None and sample.pair_with_realisations:
                n_realisations = plan.n_realisations
                if plan.seed < 0 or n_realisations < sample.n_points:
                    raise ScenarioError(
                        scn.path, "sweep.sample.pair_with_realisations", True,
                        f"a stochastic irregularity with at least as many realisations as the design's points "
                        f"({sample.n_points}; irregularity.n_realisations = {n_realisations}"
                        f"{'' if plan.seed >= 0 else ', source ' + repr(plan.scenario.irregularity.source)})")
                realisations = (k,)
            points.append(Point(len(points), k if sample else NO_SAMPLE, values, plan, realisations))
    return Study({k.text: list(grid_table[k.text]) for k in grid_keys}, sample, tuple(points), warnings)


def _set(scn: Scenario, data: dict, path: KeyPath, value: Any, own: Any, where: tuple[str, int | None]) -> dict:
    """``data`` with ``path`` set to ``value`` (`set_value`); a ScenarioError at the study's
    key for an index outside its list."""
    try:
        return set_value(data, path, value, own)
    except IndexError as err:
        kind, _ = where
        at = _grid_where(path.text) if kind == "grid" else _sample_where(path.text)
        raise ScenarioError(scn.path, at, path.text, f"an index inside the list: {err}") from None


def _sample_on(scn: Scenario, sample: SampleSpec, grid_data: dict, grid_values: dict, grid_where: dict,
               own: dict) -> tuple[np.ndarray, dict]:
    """The draws of ``sample`` and the own lists of its keys on one grid point (``grid_data``:
    the scenario with the point's grid values): a relative marginal's factors times the
    point's own value of its key, as `_sample` does for the scenario's."""
    grid_scn = _point_scenario(scn, grid_data, grid_values, grid_where)
    pantograph = resolved_pantograph(grid_scn)
    own_g = dict(own)
    draws = sample.values
    for d, path in enumerate(sample.keys):
        own_g[path.text] = own_list(grid_scn, grid_data, path, pantograph)
        if not sample.marginals[d].relative:
            continue
        base_value = _relative_base(scn, grid_scn, grid_data, path, pantograph,
                                    " at the grid point " + ", ".join(f"{k} = {_short(v)}" for k, v in grid_values.items()))
        if draws is sample.values:
            draws = sample.values.copy()
        draws[:, d] = sample.factors[:, d] * base_value
    _check_finite(scn, sample.keys, draws)
    return draws, own_g


def _point_scenario(scn: Scenario, data: dict, values: dict, where: dict) -> Scenario:
    try:
        return scenario_from_data(data, scn.path, scn.text)
    except ScenarioError as err:
        raise _blame(scn, err, values, where) from None


def _relative_base(scn: Scenario, own_scn: Scenario, data: dict, path: KeyPath, pantograph, at: str = "") -> float:
    """The own value of a relatively sampled key (a non-zero number; ScenarioError else)."""
    base_value = scenario_value(own_scn, data, path, pantograph)
    if isinstance(base_value, bool) or not isinstance(base_value, (int, float)) or base_value == 0 \
            or not np.isfinite(base_value):
        raise ScenarioError(scn.path, f"{_sample_where(path.text)}.relative", True,
                            f"a key with a non-zero number of its own to multiply ({path.text} is "
                            f"{'not set and has no preset value' if base_value is None else repr(base_value)}{at})")
    return base_value


def _check_finite(scn: Scenario, keys, values: np.ndarray) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        k, d = map(int, np.argwhere(bad)[0])
        raise ScenarioError(scn.path, _sample_where(keys[d].text), float(values[k, d]),
                            f"a finite draw (sample {k})")


def _without_study(data: dict) -> dict:
    out = dict(data)
    sweep = dict(out.get("sweep", {}))
    sweep.pop("grid", None)
    sweep.pop("sample", None)
    out["sweep"] = sweep
    return out


def _point_plan(scn: Scenario, data: dict, values: dict, where: dict):
    """The plan of one point; a ScenarioError names the study's key (the grid value or the
    sample) and says what the file would have been told."""
    try:
        point_scn = scenario_from_data(data, scn.path, scn.text)
        return build_plan(point_scn, fingerprint=False)
    except ScenarioError as err:
        raise _blame(scn, err, values, where) from None


def _blame(scn: Scenario, err: ScenarioError, values: dict, where: dict) -> ScenarioError:
    """``err`` of a point restated at the study's key: the key itself (or its list) is the
    study's value; another key failed because of the values (e.g. a speed above a lowered
    wave speed): said with the point's values."""
    for key, (kind, j) in where.items():
        if err.key == key or err.key == KeyPath(key, ()).list_key or key.startswith(err.key + "["):
            if kind == "grid":
                return ScenarioError(scn.path, _grid_where(key, j), values[key], err.expected)
            return ScenarioError(scn.path, _sample_where(key), values[key], f"{err.expected} (sample {j})")
    at = ", ".join(f"{k} = {_short(values[k])}" + (f" (sample {j})" if kind == "sample" else f" ({_grid_where(k, j)})")
                   for k, (kind, j) in where.items())
    return ScenarioError(scn.path, err.key, err.value, f"{err.expected}, at the study's point {at}")


def _short(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else json.dumps(v)


def _sample(scn: Scenario, base_scn: Scenario, base: dict, table, pantograph) -> tuple[SampleSpec, tuple[str, ...]]:
    """The design's draws (validated as distributions here, as values by the points) and
    its warnings (a Saltelli N that is not a power of 2)."""
    from sweep.study import design as dz

    if table.pair_with_realisations and table.design in NOT_PAIRABLE:
        raise ScenarioError(scn.path, "sweep.sample.pair_with_realisations", True,
                            f"false with design {table.design!r}: its estimator compares points that share "
                            "coordinates (Saltelli's rows A, AB_i and B of one base sample; a Morris trajectory's "
                            "steps), which must see the same irregularity, or the realisations' noise is counted "
                            "as a parameter effect; cross the sample with the realisations (the default), or pair "
                            "a random, lhs or sobol design")
    keys, marginals, bases = [], [], []
    for name, dist in table.parameters.items():
        path = parse_key(name, scn.path, _sample_where(name))
        params = {p: getattr(dist, p) for p in dz.DISTRIBUTIONS.get(dist.distribution, ())}
        given = {p for p in ("low", "high", "mean", "std", "median", "sigma_log", "mode") if getattr(dist, p) is not None}
        m = dz.Marginal(dist.distribution, {p: v for p, v in params.items() if v is not None}, dist.relative)
        try:
            extra = sorted(given - set(params))
            if extra:
                raise dz.DesignError(f'parameters."{name}".{extra[0]}', getattr(dist, extra[0]),
                                     f"no {extra[0]}: {dist.distribution} takes {', '.join(params)}")
            m.check(name)
        except dz.DesignError as err:
            raise ScenarioError(scn.path, f"sweep.sample.{err.field}", err.value, err.expected) from None
        base_value = _relative_base(scn, base_scn, base, path, pantograph) if dist.relative else None
        keys.append(path)
        marginals.append(m)
        bases.append(base_value)
    try:
        dz.check_size(table.design, table.n, len(keys))
    except dz.DesignError as err:
        raise ScenarioError(scn.path, f"sweep.sample.{err.field}", err.value, err.expected) from None
    # The marginals' draws (a relative one's factors), then scaled by the scenario's own
    # values (each grid point scales the factors by its own: `_sample_on`).
    names = [k.text for k in keys]
    factors = dz.sample_values(table.design, table.n, table.seed, marginals,
                               [1.0 if m.relative else None for m in marginals], names=names)
    values = factors.copy()
    for d, m in enumerate(marginals):
        if m.relative:
            values[:, d] *= bases[d]
    _check_finite(scn, keys, values)
    spec = SampleSpec(table.design, table.n, table.seed, table.pair_with_realisations, tuple(keys),
                      tuple(marginals), values, factors)
    return spec, tuple(dz.design_warnings(table.design, table.n, len(keys)))


def point_columns(study: Study) -> dict[str, str]:
    """Each study key's column type: "float", "int", "bool" or "str" (a list value: its JSON text)."""
    kinds: dict[str, str] = {}
    for key in study.keys:
        seen = {type(p.values[key]) for p in study.points}
        if seen <= {bool}:
            kinds[key] = "bool"
        elif seen <= {int}:
            kinds[key] = "int"
        elif seen <= {int, float}:
            kinds[key] = "float"
        else:
            kinds[key] = "str"
    return kinds


def column_value(value: Any, kind: str) -> Any:
    if kind == "str":
        return value if isinstance(value, str) else json.dumps(value)
    if kind == "float":
        return float(value)
    return value

