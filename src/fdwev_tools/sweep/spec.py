"""Sweep specs (``config/sweeps/*.yaml``): the cases of a sweep as products over axes.

A spec has ``matrix`` (one mapping of axis -> list of values, or a list of such mappings: each
is a product, the cases of all are joined) and ``plants`` (named plant-vehicle perturbations the
``plant`` axis picks from). The axes:

- ``scenario``: scenario names or files (``fdwev_common.scenario``); ``{random_park_seed}`` in
  a name is filled from that axis;
- ``controller``: any registered controller, plugins included;
- ``speed_kmh``: the planner's set speed (``null``: the scenario's own ``set_speed_kmh``);
- ``steering_mode``: front, four_wheel, crab (the chassis', which the tracker follows);
- ``mu``: the scenario's road adhesion overridden (``null``: the scenario's own);
- ``plant``: a name of ``plants``; each is a mapping of vehicle-file keys
  (``vehicle.mass_kg``) to an absolute value or a relative change (``"+20%"``), plus
  ``cg_shift_m`` (the CG moved rearward, the wheelbase kept). The plant (the sim) gets the
  perturbed vehicle file, the controllers keep the nominal one: a model mismatch;
- ``noise_seed``: the sim's measurement-noise seed (noise itself via ``set``);
- ``random_park_seed``: the seed of a random-park scenario's generator (its ``random_park:``
  mapping, e.g. ``scenario: [random_park]``), or filled into a scenario name (see ``scenario``).

Other keys: ``description``, ``set`` (``NODE.PARAM: value`` for every case, as the launcher's
``--set``), ``wall_timeout_s`` (per case), ``keep_bags`` (the worst N cases keep their bags).
A bad spec raises :class:`SpecError` naming the key.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from fdwev_common.config_files import ConfigError, read_yaml
from fdwev_common.lateral_model import STEERING_MODES
from fdwev_common.scenario import load_scenario, road_adhesion
from fdwev_common.vehicle_params import load_vehicle_params, vehicle_file_values, vehicle_with_file_values

#: Axis -> the value a case takes when a matrix leaves the axis out.
AXIS_DEFAULTS: dict[str, Any] = {
    "scenario": "park",
    "controller": "mpc",
    "speed_kmh": None,  # the scenario's own
    "steering_mode": "front",
    "mu": None,
    "plant": "nominal",
    "noise_seed": 0,
    "random_park_seed": None,
}
TOP_LEVEL_KEYS = {"description", "matrix", "plants", "set", "wall_timeout_s", "keep_bags"}
#: The plant perturbation that moves the CG rearward [m] and keeps the wheelbase.
CG_SHIFT_KEY = "cg_shift_m"
NOMINAL_PLANT = "nominal"
DEFAULT_WALL_TIMEOUT_S = 300.0
DEFAULT_KEEP_BAGS = 5
_RELATIVE = re.compile(r"^([+-]\d+(?:\.\d+)?)\s*%$")


class SpecError(ValueError):
    """A sweep spec is invalid: the file, the key and the reason."""

    def __init__(self, file: str | Path, key: str, reason: str) -> None:
        self.key = key
        super().__init__(f"{file}: key '{key}': {reason}")


def scenario_name(scenario: str, random_park_seed: int | None) -> str:
    """The scenario axis' value with ``{random_park_seed}`` filled in."""
    return scenario.replace("{random_park_seed}", str(random_park_seed))


@dataclass(frozen=True)
class SweepCase:
    """One case: a value on every axis. ``case_id`` is a hash of them, the key of resumption."""

    scenario: str
    controller: str
    speed_kmh: float
    steering_mode: str
    mu: float | None
    plant: str
    noise_seed: int
    random_park_seed: int | None
    #: The plant's vehicle-file changes (key -> absolute value), from ``plants[plant]``.
    plant_values: dict[str, float] = field(default_factory=dict, compare=False)

    @property
    def scenario_name(self) -> str:
        return scenario_name(self.scenario, self.random_park_seed)

    @property
    def case_id(self) -> str:
        text = json.dumps({**asdict(self), "scenario": self.scenario_name}, sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:12]

    @property
    def label(self) -> str:
        mu = "own" if self.mu is None else f"{self.mu:g}"
        return (f"{Path(self.scenario_name).stem}/{self.controller}/{self.speed_kmh:g}kmh/"
                f"mu{mu}/{self.plant}/{self.steering_mode}/noise{self.noise_seed}")

    def parameters(self) -> dict[str, Any]:
        """Every axis of the case, as a result row lists them."""
        return {**asdict(self), "scenario": self.scenario_name}


@dataclass(frozen=True)
class SweepSpec:
    file: str
    description: str
    cases: tuple[SweepCase, ...]
    #: NODE -> PARAM -> value for every case.
    parameter_overrides: dict[str, dict[str, Any]]
    wall_timeout_s: float
    keep_bags: int


def _number(value: Any, file: str, key: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SpecError(file, key, f"must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise SpecError(file, key, f"must be > 0, got {value!r}")
    return float(value)


def _plant_values(raw: Any, file: str, key: str, nominal: dict[str, float]) -> dict[str, float]:
    """A plant perturbation -> absolute vehicle-file values, validated as a vehicle file is."""
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise SpecError(file, key, "must be a mapping of vehicle-file keys to values")
    values: dict[str, float] = {}
    for name, change in raw.items():
        item = f"{key}.{name}"
        if name == CG_SHIFT_KEY:
            shift = _number(change, file, item)
            values["vehicle.cg_to_front_axle_m"] = nominal["vehicle.cg_to_front_axle_m"] + shift
            values["vehicle.cg_to_rear_axle_m"] = nominal["vehicle.cg_to_rear_axle_m"] - shift
            continue
        if name not in nominal:
            raise SpecError(file, item, f"no vehicle-file key '{name}' (e.g. vehicle.mass_kg, "
                                        f"tyre.cornering_stiffness_factor, sensing.delay_s, {CG_SHIFT_KEY})")
        if isinstance(change, str) and (match := _RELATIVE.match(change.strip())):
            values[name] = nominal[name] * (1.0 + float(match.group(1)) / 100.0)
        elif isinstance(change, str):
            raise SpecError(file, item, f"expected a number or a relative change like '+20%', got {change!r}")
        else:
            values[name] = _number(change, file, item)
    try:
        vehicle_with_file_values(load_vehicle_params(), values, f"{file}: {key}")
    except ConfigError as exc:
        raise SpecError(file, key, f"{exc.field}: {exc.reason}") from exc
    return values


def _axis_value(axis: str, value: Any, file: str, key: str, plants: Mapping[str, Any]) -> Any:
    """One axis value, checked and normalised."""
    if axis == "scenario":
        if not isinstance(value, str) or not value:
            raise SpecError(file, key, f"must be a scenario name or file, got {value!r}")
        return value
    if axis == "controller":
        from fdwev_control.tracker_node import controller_registry

        registered = controller_registry()[0]
        if value not in registered:
            raise SpecError(file, key, f"'{value}' is not a registered controller "
                                       f"(registered: {', '.join(sorted(registered))})")
        return value
    if axis == "speed_kmh":
        from fdwev_tools.launch import _speed_problem

        if value is None:
            return None  # the scenario's own, filled in per case
        speed = _number(value, file, key, positive=True)
        if problem := _speed_problem(speed):
            raise SpecError(file, key, problem)
        return speed
    if axis == "steering_mode":
        if value not in STEERING_MODES:
            raise SpecError(file, key, f"must be one of {', '.join(STEERING_MODES)}, got {value!r}")
        return value
    if axis == "mu":
        if value is None:
            return None
        try:
            return road_adhesion(_number(value, file, key), file)
        except ConfigError as exc:
            raise SpecError(file, key, exc.reason) from exc
    if axis == "plant":
        if value not in plants:
            raise SpecError(file, key, f"no plant '{value}' in plants (plants: {', '.join(sorted(plants))})")
        return value
    # noise_seed, random_park_seed
    if value is None and axis == "random_park_seed":
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**31:
        raise SpecError(file, key, f"must be an integer in [0, 2^31), got {value!r}")
    return value


def _expand(matrix: Any, file: str, key: str, plants: dict[str, dict[str, float]]) -> list[SweepCase]:
    if not isinstance(matrix, dict) or not matrix:
        raise SpecError(file, key, "must be a mapping of axes to lists of values")
    axes: dict[str, list[Any]] = {}
    for axis, values in matrix.items():
        if axis not in AXIS_DEFAULTS:
            raise SpecError(file, f"{key}.{axis}", f"unknown axis (axes: {', '.join(AXIS_DEFAULTS)})")
        if not isinstance(values, list) or not values:
            raise SpecError(file, f"{key}.{axis}", "must be a non-empty list")
        axes[axis] = [_axis_value(axis, v, file, f"{key}.{axis}[{i}]", plants) for i, v in enumerate(values)]
    cases = []
    names = list(AXIS_DEFAULTS)
    for combination in itertools.product(*(axes.get(a, [AXIS_DEFAULTS[a]]) for a in names)):
        values = dict(zip(names, combination, strict=True))
        if "{random_park_seed}" in values["scenario"] and values["random_park_seed"] is None:
            raise SpecError(file, f"{key}.scenario",
                            f"'{values['scenario']}' needs the random_park_seed axis")
        if values["speed_kmh"] is None:  # the scenario's own
            name = scenario_name(values["scenario"], values["random_park_seed"])
            try:
                own = load_scenario(name).set_speed_kmh
            except ConfigError as exc:
                raise SpecError(file, f"{key}.scenario", str(exc)) from exc
            values["speed_kmh"] = _axis_value("speed_kmh", own, file, f"{key}.speed_kmh", plants)
        cases.append(SweepCase(**values, plant_values=plants[values["plant"]]))
    return cases


def _parameter_overrides(raw: Any, file: str) -> dict[str, dict[str, Any]]:
    from fdwev_tools.launch import check_declared_parameter, parse_parameter_override

    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise SpecError(file, "set", "must be a mapping NODE.PARAM: value")
    overrides: dict[str, dict[str, Any]] = {}
    for name, value in raw.items():
        try:
            node, parameter, _ = parse_parameter_override(f"{name}:=0")
            check_declared_parameter(node, parameter, value)
        except ValueError as exc:
            raise SpecError(file, f"set.{name}", str(exc)) from exc
        if parameter in ("steering_mode", "noise_seed", "vehicle_file"):
            raise SpecError(file, f"set.{name}", "is a sweep axis or set by the sweep")
        overrides.setdefault(node, {})[parameter] = value
    return overrides


def load_spec(path: str | Path) -> SweepSpec:
    """Read, check and expand a sweep spec; SpecError names the key of the first problem."""
    file = str(path)
    try:
        data = read_yaml(path)
    except ConfigError as exc:
        raise SpecError(file, exc.field, exc.reason) from exc
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            raise SpecError(file, str(key), f"unknown key (keys: {', '.join(sorted(TOP_LEVEL_KEYS))})")
    if "matrix" not in data:
        raise SpecError(file, "matrix", "is missing")
    nominal = vehicle_file_values(load_vehicle_params())
    raw_plants = data.get("plants") or {}
    if not isinstance(raw_plants, dict):
        raise SpecError(file, "plants", "must be a mapping of names to perturbations")
    plants = {NOMINAL_PLANT: {}} | {
        str(name): _plant_values(raw, file, f"plants.{name}", nominal) for name, raw in raw_plants.items()
    }
    matrices = data["matrix"] if isinstance(data["matrix"], list) else [data["matrix"]]
    cases: dict[str, SweepCase] = {}
    for i, matrix in enumerate(matrices):
        key = "matrix" if not isinstance(data["matrix"], list) else f"matrix[{i}]"
        for case in _expand(matrix, file, key, plants):
            cases.setdefault(case.case_id, case)
    for case in cases.values():
        try:
            load_scenario(case.scenario_name)
        except ConfigError as exc:
            raise SpecError(file, "matrix.scenario", str(exc)) from exc
    keep = data.get("keep_bags", DEFAULT_KEEP_BAGS)
    if isinstance(keep, bool) or not isinstance(keep, int) or keep < 0:
        raise SpecError(file, "keep_bags", f"must be an integer >= 0, got {keep!r}")
    return SweepSpec(
        file=file,
        description=str(data.get("description", "")),
        cases=tuple(cases.values()),
        parameter_overrides=_parameter_overrides(data.get("set"), file),
        wall_timeout_s=_number(data.get("wall_timeout_s", DEFAULT_WALL_TIMEOUT_S), file, "wall_timeout_s",
                               positive=True),
        keep_bags=keep,
    )
