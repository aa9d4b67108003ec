"""``scripts/bench_mpc --baseline-src DIR`` replays the same inputs through another checkout's
tracker in alternating processes; a tree without the tracker is refused before any work.
``--breakdown`` accounts for the tick stage by stage."""

from __future__ import annotations

from pathlib import Path

import pytest

from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.linear_closed_loop import simulate
from fdwev_control.mpc_controller import MpcConfig, MpcTracker
from fdwev_tools.bench import mpc as bench


def test_a_baseline_src_without_the_tracker_is_refused_with_exit_2(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--baseline-src", str(tmp_path), "--tick-only"])
    assert exit_info.value.code == 2
    assert f"--baseline-src: {tmp_path} has no fdwev_control/mpc_controller.py" in capsys.readouterr().err


def test_the_same_tree_as_baseline_gives_identical_commands_side_by_side(capsys) -> None:
    vehicle = load_vehicle_params()
    path, _ = bench.s_curve_path(50.0 / 3.6, periods=1)
    recorder = bench.Recorder(MpcTracker(vehicle, MpcConfig()))
    simulate(recorder, path, vehicle, 50.0 / 3.6, duration_s=1.0, initial_offset_m=0.3)
    own_src = Path(bench.__file__).resolve().parents[2]
    delays = {"sensing_delay_s": 0.0, "actuator_delay_s": 0.0}
    bench.compare_with_baseline(recorder.inputs, own_src, 1, delays)
    printed = capsys.readouterr().out
    assert "this checkout:" in printed and f"baseline {own_src}:" in printed
    assert "largest |command difference| 0.0e+00 rad" in printed


def test_the_tick_breakdown_names_every_stage_and_a_non_negative_rest(capsys) -> None:
    vehicle = load_vehicle_params()
    path, _ = bench.s_curve_path(50.0 / 3.6, periods=1)
    config = MpcConfig(sensing_delay_s=0.065, actuator_delay_s=0.05)
    recorder = bench.Recorder(MpcTracker(vehicle, config))
    simulate(recorder, path, vehicle, 50.0 / 3.6, duration_s=1.0, initial_offset_m=0.3)
    bench.print_tick_breakdown(recorder.inputs, config, 1)
    lines = capsys.readouterr().out.splitlines()
    shares = {line[:46].strip(): float(line.split()[-2]) for line in lines[1:]}
    assert set(shares) == {"tick", *bench.BREAKDOWN_STAGES, "rest"}
    assert shares["tick"] == 100.0
    assert shares["rest"] >= 0.0 and shares["QP build (model, prediction, condensing)"] > 0.0
