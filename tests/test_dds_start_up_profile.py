"""The launcher's Fast DDS start-up profile (fdwev_tools.dds_discovery): named for the graph's
processes where it applies, never over a user's own profile, and loaded by Fast DDS without error."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from fdwev_tools.dds_discovery import (
    PROFILE_VARIABLES,
    START_UP_PROFILE,
    start_up_profile_environment,
    start_up_profile_problem,
)

_NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
_NO_PROFILE = {k: v for k, v in os.environ.items() if k not in PROFILE_VARIABLES}


def test_the_profile_is_named_for_fast_dds_when_the_user_has_none(tmp_path: Path) -> None:
    for rmw in (None, "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp"):
        env = {"RMW_IMPLEMENTATION": rmw} if rmw else {}
        out = start_up_profile_environment(env, tmp_path)
        assert all(out[variable] == str(START_UP_PROFILE) for variable in PROFILE_VARIABLES)


@pytest.mark.parametrize("variable", PROFILE_VARIABLES)
def test_a_users_profile_variable_wins(tmp_path: Path, variable: str) -> None:
    env = {variable: "/somewhere/mine.xml"}
    assert start_up_profile_environment(env, tmp_path) == env
    assert variable in (start_up_profile_problem(env, tmp_path) or "")


@pytest.mark.parametrize("name", ["DEFAULT_FASTRTPS_PROFILES.xml", "DEFAULT_FASTDDS_PROFILES.xml"])
def test_a_users_default_profile_file_in_the_working_folder_wins(tmp_path: Path, name: str) -> None:
    (tmp_path / name).write_text("<profiles/>")
    assert start_up_profile_environment({}, tmp_path) == {}
    assert name in (start_up_profile_problem({}, tmp_path) or "")


def test_another_rmw_gets_no_fast_dds_profile(tmp_path: Path) -> None:
    env = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert start_up_profile_environment(env, tmp_path) == env
    assert "rmw_cyclonedds_cpp" in (start_up_profile_problem(env, tmp_path) or "")


def test_the_profile_changes_only_the_initial_announcements() -> None:
    root = ET.parse(START_UP_PROFILE).getroot()
    participants = root.findall("p:participant", _NS)
    assert len(participants) == 1 and participants[0].get("is_default_profile") == "true"
    leaves = [element.tag.split("}")[1] for element in participants[0].iter() if len(element) == 0]
    assert leaves == ["count", "sec", "nanosec"]
    announcements = participants[0].find("p:rtps/p:builtin/p:discovery_config/p:initialAnnouncements", _NS)
    assert announcements is not None
    count = int(announcements.findtext("p:count", namespaces=_NS))
    period_s = int(announcements.findtext("p:period/p:sec", namespaces=_NS)) + int(
        announcements.findtext("p:period/p:nanosec", namespaces=_NS)) * 1e-9
    assert count * period_s > 0.5  # longer than Fast DDS's default burst (5 at 100 ms)


_ONE_NODE = """
import rclpy
from rclpy.node import Node
rclpy.init()
node = Node("profile_probe")
node.destroy_node()
rclpy.shutdown()
print("node made")
"""


def _make_a_node(profile: Path) -> subprocess.CompletedProcess[str]:
    env = {**_NO_PROFILE, **{variable: str(profile) for variable in PROFILE_VARIABLES}}
    return subprocess.run([sys.executable, "-c", _ONE_NODE], stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, env=env, timeout=60, check=False)


@pytest.mark.ros
def test_fast_dds_loads_the_profile_without_an_error() -> None:
    proc = _make_a_node(START_UP_PROFILE)
    assert proc.returncode == 0 and "node made" in proc.stdout, proc.stdout
    assert "XMLPARSER" not in proc.stdout and "rror" not in proc.stdout, proc.stdout


@pytest.mark.ros
def test_fast_dds_reports_a_profile_it_cannot_read(tmp_path: Path) -> None:
    """The check above can fail: Fast DDS names a profile it cannot parse in its output."""
    broken = tmp_path / "broken.xml"
    broken.write_text(START_UP_PROFILE.read_text().replace("</count>", "</cuont>"))
    proc = _make_a_node(broken)
    assert "XMLPARSER" in proc.stdout and str(broken) in proc.stdout, proc.stdout
