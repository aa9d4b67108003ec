"""The chassis node as a process: a bad parameter at start stops it with the reason."""

from __future__ import annotations


def test_invalid_mode_at_start_exits_with_the_reason(node_process) -> None:
    proc = node_process("fdwev_control.chassis_node", ["-p", "steering_mode:=diagonal"])
    assert proc.process.wait(timeout=30) == 2
    assert "steering_mode must be one of ['front', 'four_wheel', 'crab'], got 'diagonal'" in proc.output()


def test_missing_vehicle_file_at_start_exits_naming_the_file(node_process, tmp_path) -> None:
    missing = tmp_path / "no_such_vehicle.yaml"
    proc = node_process("fdwev_control.chassis_node", ["-p", f"vehicle_file:={missing}"])
    assert proc.process.wait(timeout=30) == 2
    assert "no_such_vehicle.yaml" in proc.output() and "cannot be read" in proc.output()
