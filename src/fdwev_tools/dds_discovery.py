"""Start-up discovery of a graph of one process per node (issue 16).

A Fast DDS participant announces itself five times in its first 0.5 s, then every 3 s (Fast DDS's
defaults), and a participant that discovers a new one does not answer it at once. The launcher
and its node processes create their participants over a few seconds, each after its own
imports, so a participant created after another's first 0.5 s met it only at that one's next
periodic announcement: the sim's start gate waited up to 3 s for nodes that had long been up.

The launcher therefore runs itself and its node processes with the Fast DDS profile
``config/fastdds_start_up.xml``, whose participants keep announcing at 100 ms for their first 6 s.
Nothing else changes (transports, QoS, the periodic announcement, the lease). A user's own
profile wins: the launcher sets none when one is set (the profile variables, or Fast DDS's
default profile file in the working folder) or when the RMW is not Fast DDS. Plain environment
logic: no ROS import.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from fdwev_common.vehicle_params import CONFIG_DIR

START_UP_PROFILE = CONFIG_DIR / "fastdds_start_up.xml"
#: The variables that name a Fast DDS profile file: 2.x's (Jazzy), and 3.x's.
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: The files Fast DDS loads from the working folder when no variable names one.
DEFAULT_PROFILE_FILES = ("DEFAULT_FASTRTPS_PROFILES.xml", "DEFAULT_FASTDDS_PROFILES.xml")
#: Jazzy's default RMW, which an unset RMW_IMPLEMENTATION means, and its other Fast DDS RMW.
FAST_DDS_RMWS = ("rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")


def start_up_profile_problem(env: Mapping[str, str], cwd: Path) -> str | None:
    """Why the start-up profile is not used with ``env`` in ``cwd``, or None when it is."""
    rmw = env.get("RMW_IMPLEMENTATION") or FAST_DDS_RMWS[0]
    if rmw not in FAST_DDS_RMWS:
        return f"the RMW is {rmw}, not Fast DDS"
    for variable in PROFILE_VARIABLES:
        if env.get(variable):
            return f"{variable} names the user's profile ({env[variable]})"
    for name in DEFAULT_PROFILE_FILES:
        if (cwd / name).is_file():
            return f"the working folder has the user's profile {name}"
    return None


def start_up_profile_environment(env: Mapping[str, str], cwd: Path) -> dict[str, str]:
    """``env`` with the start-up profile named, where it applies (module docstring)."""
    out = dict(env)
    if start_up_profile_problem(env, cwd) is None:
        for variable in PROFILE_VARIABLES:
            out[variable] = str(START_UP_PROFILE)
    return out


def use_start_up_profile() -> None:
    """Name the start-up profile in this process's environment, where it applies: for the
    participants this process creates from now on (Fast DDS reads the file at its first one) and
    for the processes it starts."""
    os.environ.update(start_up_profile_environment(os.environ, Path.cwd()))
