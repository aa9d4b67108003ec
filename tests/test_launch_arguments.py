"""The launcher from a plain shell: every registered controller is accepted, and every bad
argument or file is refused before anything starts, with exit status 2 and one line naming the
argument or file, the field and the reason (no traceback, no run that dies or hangs later)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
import yaml

from test_tracker_controller_plugin import write_plugin_distribution
from test_vehicle_file_plausible_ranges import changed_vehicle_file

pytestmark = pytest.mark.ros  # the launcher
LAUNCH = Path(__file__).resolve().parents[1] / "scripts" / "launch"


def _launch(args: list[str], cwd: Path, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    """scripts/launch as a user starts it: no venv on PATH, another working folder."""
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", str(cwd)),
           "ROS_DOMAIN_ID": os.environ["ROS_DOMAIN_ID"], "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    return subprocess.run([str(LAUNCH), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=60)


def _refusal(result: subprocess.CompletedProcess) -> str:
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    return lines[0]


BINARY = bytes([0xB4, 0x00, 0xFF, 0x13]) * 64


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--speed-kmh", "nan"], "--speed-kmh: must be a finite number > 0, got nan"),
        (["--speed-kmh", "inf"], "--speed-kmh: must be a finite number > 0, got inf"),
        (["--speed-kmh", "201"], "--speed-kmh: planner.set_speed_kmh must be within [0, 200], got 201.0"),
        (["--speed-kmh", "-5"], "--speed-kmh: must be a finite number > 0"),
        (["--wall-timeout-s", "-1"], "--wall-timeout-s: must be a finite number > 0, got -1.0"),
        (["--params", "/missing/params.yaml"],
         "--params: /missing/params.yaml: field '<file>': cannot be read"),
        (["--params", "{tmp}/binary.yaml"], "field '<file>': is not UTF-8 text (byte 0xb4 at offset 0)"),
        (["--params", "{tmp}/not_params.yaml"], "--params: {tmp}/not_params.yaml: field 'tracker': must be"),
        (["--out", "/proc/x"], "--out /proc/x: cannot be created"),
        (["--out", "{tmp}/not_params.yaml"], "--out {tmp}/not_params.yaml: is a file, not a folder"),
        (["--scenario", "{tmp}/binary.yaml"], "--scenario: {tmp}/binary.yaml: field '<file>': is not UTF-8"),
        (["--scenario", "nowhere"], "--scenario: "),
        (["--controller", "pid"], "--controller: 'pid' is not a registered controller (registered: cc, mpc)"),
        (["--controller", "../mpc"], "--controller: '../mpc' is not a registered controller"),
        (["--set", "wheels.mode:=front"], "--set wheels.mode:=front: no node 'wheels' in the graph"),
        (["--set", "chassis.steering_mod:=front"], "node 'chassis' has no parameter 'steering_mod'"),
        (["--set", "chassis.steering_mode:=sideways"], "chassis.steering_mode must be one of ['front', "),
        # The tracker follows the chassis' mode: one it cannot track is refused before the start.
        (["--set", "chassis.steering_mode:=crab"],
         "chassis.steering_mode 'crab' cannot be tracked by controller 'mpc': steering mode 'crab' cannot"),
        (["--set", "tracker.mpc.rear_steering:=free"],
         "chassis.steering_mode 'front' cannot be tracked by controller 'mpc': mpc.rear_steering 'free'"),
        (["--set", "tracker.steering_mode:=four_wheel"], "node 'tracker' has no parameter 'steering_mode'"),
        (["--set", "tracker.cc.integral_gain:=1"], "tracker.cc.integral_gain is a float, got 1 (write 1.0)"),
        (["--set", "tracker.cc.integral_gain:=-1.0"],
         "tracker.cc.integral_gain must be within [0, 100], got -1.0"),
        (["--plant", "my plant"], "--plant: 'my plant' is not a registered plant (registered: fdwev, single"),
        (["--plant-vehicle", "{tmp}/heavy/vehicle.yaml"],
         "field 'vehicle.mass_kg': 1e+07 is outside the plausible range [100, 10000]"),
        (["--plant-vehicle", "{tmp}/short/vehicle.yaml"],
         "field 'vehicle.cg_to_front_axle_m': 0.0005 is outside the plausible range [0.2, 4]"),
        # A node's own vehicle file (the chassis') is checked before the start too.
        (["--set", "chassis.vehicle_file:={tmp}/heavy/vehicle.yaml"],
         "{tmp}/heavy/vehicle.yaml: field 'vehicle.mass_kg': 1e+07 is outside"),
    ],
)
def test_bad_argument_is_refused_up_front_with_one_line(
    args: list[str], expected: str, tmp_path: Path
) -> None:
    (tmp_path / "binary.yaml").write_bytes(BINARY)
    (tmp_path / "not_params.yaml").write_text("tracker: 5\n")
    for name, fields in (("heavy", {"mass_kg": 1e7}), ("short", {"cg_to_front_axle_m": 0.0005,
                                                                 "cg_to_rear_axle_m": 0.0005})):
        (tmp_path / name).mkdir()
        changed_vehicle_file(tmp_path / name, "vehicle", **fields)
    args = [a.format(tmp=tmp_path) for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "run")]
    line = _refusal(_launch(args, tmp_path))
    assert line.startswith("fdwev-launch: ") and expected.format(tmp=tmp_path) in line
    # Nothing was started, nor left behind (whatever the run's name: the controller and speed).
    assert not list((tmp_path / "run").glob("*.logs")) and not list((tmp_path / "run").glob("*.params.yaml"))


def test_an_installed_plugin_controller_is_accepted(tmp_path: Path) -> None:
    (tmp_path / "site").mkdir()
    plugin = write_plugin_distribution(tmp_path / "site")
    # A later check fails on purpose, so the run does not start: --controller passed its check.
    line = _refusal(_launch(["--controller", "pure_pursuit", "--set", "x.y:=1"], tmp_path, plugin))
    assert "--set x.y:=1: no node 'x'" in line
    line = _refusal(_launch(["--controller", "pid"], tmp_path, plugin))
    assert "(registered: cc, fails_to_build, mpc, pure_pursuit)" in line


def _largest_rear_steering_angle_rad(bag: Path) -> float:
    """Largest |rear wheel angle| the chassis commanded (0 in ``front`` steering mode)."""
    from rosbags.rosbag2 import Reader

    from fdwev_msgs_py.bag_types import fdwev_typestore

    store = fdwev_typestore()
    largest = 0.0
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == "/chassis/wheel_cmd"]
        for connection, _t, raw in reader.messages(connections=connections):
            angles = store.deserialize_cdr(raw, connection.msgtype).steering_angle_rad
            largest = max(largest, abs(float(angles[2])), abs(float(angles[3])))
    return largest


def test_a_run_takes_set_parameters_and_gives_only_the_sim_the_plant_vehicle(tmp_path: Path) -> None:
    (tmp_path / "heavier").mkdir()
    plant_file = changed_vehicle_file(tmp_path / "heavier", "vehicle", mass_kg=1700.0)
    out = tmp_path / "run"
    result = _launch(["--scenario", "short", "--controller", "cc", "--out", str(out),
                      "--set", "chassis.steering_mode:=four_wheel", "--set", "tracker.cc.integral_gain:=1.0",
                      "--plant-vehicle", str(plant_file)], tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    params = {node: section["ros__parameters"]
              for node, section in yaml.safe_load((out / "cc_30kmh.params.yaml").read_text()).items()}
    assert params["chassis"]["steering_mode"] == "four_wheel"
    assert params["tracker"]["cc.integral_gain"] == 1.0
    assert params["sim"]["vehicle_file"] == str(plant_file)
    assert not any(section.get("vehicle_file") for node, section in params.items() if node != "sim")
    assert _largest_rear_steering_angle_rad(out / "cc_30kmh") > 1e-4  # the chassis steers four wheels


def test_a_run_name_that_is_no_file_name_is_refused_before_anything_is_made(tmp_path: Path) -> None:
    from fdwev_tools.launch import GraphRun

    with pytest.raises(ValueError, match="is no file name"):
        GraphRun("short", "../cc", 30.0, tmp_path / "run")
    assert not (tmp_path / "run").exists() and list(tmp_path.iterdir()) == []
