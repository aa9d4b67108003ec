"""Sweep specs: products over the axes, plant perturbations, and bad specs refused naming the key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fdwev_common.scenario import load_scenario
from fdwev_common.vehicle_params import load_vehicle_params, vehicle_file_values
from fdwev_tools.sweep.case import write_case_files
from fdwev_tools.sweep.spec import SpecError, load_spec

# Checking a controller or a speed reads the nodes' declarations (their modules import rclpy).
pytestmark = pytest.mark.ros

DEFAULT_SPEC = Path(__file__).resolve().parents[1] / "config" / "sweeps" / "default.yaml"


def _spec(tmp_path: Path, text: str) -> Path:
    file = tmp_path / "spec.yaml"
    file.write_text(text)
    return file


def test_default_spec_covers_every_suite_scenario_with_both_controllers() -> None:
    spec = load_spec(DEFAULT_SPEC)
    suite = {p.stem for p in (DEFAULT_SPEC.parents[1] / "scenarios").glob("*.yaml")}
    # The mu variants of a scenario are its own mu axis: mu 0.5 (and 0.85) on every scenario.
    assert {c.scenario for c in spec.cases} | {"park_mu05", "lane_change_mu05"} == suite
    for scenario in {c.scenario for c in spec.cases}:
        assert {c.controller for c in spec.cases if c.scenario == scenario} == {"cc", "mpc"}
    assert {c.mu for c in spec.cases} == {0.85, 0.5, None}
    assert {c.plant for c in spec.cases} == {"nominal", "mismatch"}
    assert len({c.case_id for c in spec.cases}) == len(spec.cases)


def test_a_null_speed_is_the_scenarios_own(tmp_path: Path) -> None:
    spec = load_spec(_spec(tmp_path, "matrix: {scenario: [hairpin, park], speed_kmh: [null, 50.0]}\n"))
    assert sorted((c.scenario, c.speed_kmh) for c in spec.cases) == sorted([
        ("hairpin", load_scenario("hairpin").set_speed_kmh), ("hairpin", 50.0),
        ("park", load_scenario("park").set_speed_kmh), ("park", 50.0)])


def test_plant_perturbations_are_absolute_vehicle_values(tmp_path: Path) -> None:
    nominal = vehicle_file_values(load_vehicle_params())
    spec = load_spec(_spec(tmp_path, """
matrix: {plant: [nominal, heavy]}
plants:
  heavy:
    vehicle.mass_kg: "+20%"
    tyre.cornering_stiffness_factor: 12.0
    cg_shift_m: 0.1
    sensing.delay_s: 0.1
"""))
    heavy = next(c for c in spec.cases if c.plant == "heavy")
    assert heavy.plant_values["vehicle.mass_kg"] == pytest.approx(1.2 * nominal["vehicle.mass_kg"])
    assert heavy.plant_values["tyre.cornering_stiffness_factor"] == 12.0
    values = heavy.plant_values
    wheelbase = values["vehicle.cg_to_front_axle_m"] + values["vehicle.cg_to_rear_axle_m"]
    front, rear = nominal["vehicle.cg_to_front_axle_m"], nominal["vehicle.cg_to_rear_axle_m"]
    assert wheelbase == pytest.approx(front + rear)
    assert heavy.plant_values["vehicle.cg_to_front_axle_m"] == pytest.approx(front + 0.1)
    assert next(c for c in spec.cases if c.plant == "nominal").plant_values == {}


def test_matrices_join_and_duplicates_count_once(tmp_path: Path) -> None:
    spec = load_spec(_spec(tmp_path, """
matrix:
  - {controller: [cc, mpc], speed_kmh: [30.0]}
  - {controller: [cc], speed_kmh: [30.0, 50.0], noise_seed: [0, 1]}
"""))
    assert sorted((c.controller, c.speed_kmh, c.noise_seed) for c in spec.cases) == [
        ("cc", 30.0, 0), ("cc", 30.0, 1), ("cc", 50.0, 0), ("cc", 50.0, 1), ("mpc", 30.0, 0)]


def test_random_park_seed_fills_the_scenario_name(tmp_path: Path) -> None:
    scenario = (DEFAULT_SPEC.parents[1] / "scenarios" / "short.yaml").read_text()
    for seed in (1, 2):
        (tmp_path / f"park_{seed}.yaml").write_text(scenario)
    spec = load_spec(_spec(tmp_path, f"""
matrix: {{scenario: ["{tmp_path}/park_{{random_park_seed}}.yaml"], random_park_seed: [1, 2]}}
"""))
    assert sorted(Path(c.scenario_name).name for c in spec.cases) == ["park_1.yaml", "park_2.yaml"]


def test_random_park_seed_reseeds_a_random_park_scenario(tmp_path: Path) -> None:
    spec = load_spec(_spec(tmp_path, """
matrix: {scenario: [random_park_seed7], random_park_seed: [3, 4]}
"""))
    parks = []
    for case in spec.cases:
        scenario_file, _vehicle = write_case_files(case, tmp_path / str(case.random_park_seed))
        scenario = load_scenario(scenario_file)
        parks.append(sorted((o.x_m, o.y_m) for o in scenario.obstacles))
    assert parks[0] != parks[1], "each seed makes its own park"
    assert sorted((o.x_m, o.y_m) for o in load_scenario("random_park_seed7").obstacles) not in parks


@pytest.mark.parametrize(("text", "key"), [
    ("matrix: {speed: [30.0]}", "matrix.speed"),
    ("matrix: {controller: [nope]}", "matrix.controller[0]"),
    ("matrix: {speed_kmh: [-5.0]}", "matrix.speed_kmh[0]"),
    ("matrix: {mu: [2.0]}", "matrix.mu[0]"),
    ("matrix: {steering_mode: [sideways]}", "matrix.steering_mode[0]"),
    ("matrix: {plant: [light]}", "matrix.plant[0]"),
    ("matrix: {plant: [nominal]}\nplants: {x: {vehicle.mass_kgs: 1.0}}", "plants.x.vehicle.mass_kgs"),
    ("matrix: {plant: [x]}\nplants: {x: {vehicle.mass_kg: 1.0}}", "plants.x"),  # below the plausible range
    ("matrix: {plant: [x]}\nplants: {x: {vehicle.mass_kg: twice}}", "plants.x.vehicle.mass_kg"),
    ("matrix: {noise_seed: [1.5]}", "matrix.noise_seed[0]"),
    ("matrix: {scenario: [no_such_scenario]}", "matrix.scenario"),
    ("matrix: {scenario: [park]}\nkeep_bags: -1", "keep_bags"),
    ("matrix: {scenario: [park]}\nwall_timeout_s: 0", "wall_timeout_s"),
    ("matrix: {scenario: [park]}\nset: {chassis.no_such_parameter: 1.0}", "set.chassis.no_such_parameter"),
    ("matrix: {scenario: [park]}\ncases: []", "cases"),
    ("description: no matrix", "matrix"),
])
def test_bad_spec_is_refused_naming_the_key(tmp_path: Path, text: str, key: str) -> None:
    with pytest.raises(SpecError) as error:
        load_spec(_spec(tmp_path, text))
    assert error.value.key == key


def test_sweep_refuses_a_bad_spec_in_one_line_with_exit_2(tmp_path: Path) -> None:
    spec = _spec(tmp_path, "matrix: {speed_kmh: [30.0, fast]}")
    command = [sys.executable, "-m", "fdwev_tools.sweep", str(spec), "--out", str(tmp_path / "o")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "matrix.speed_kmh[1]" in lines[0] and "Traceback" not in done.stderr
    assert not (tmp_path / "o").exists()
