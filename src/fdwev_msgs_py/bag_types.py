"""fdwev_msgs for rosbags: a typestore that knows the project's .msg files.

Bags recorded by the project decode without a ROS graph (and without the built interface package)
because the very .msg files the interfaces are generated from are registered here.

A bag recorded before a type gained fields (SteeringCommand's ``rear_wheel_angle_rad`` and
``steering_mode``) carries its own definition of the type (MCAP embeds it);
:func:`typestore_for_bag` decodes such a connection by that definition, so its messages come
back with the fields they were recorded with (no rear angle, no mode) instead of failing.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path

# get_typestore imports the Jazzy store's module at its first call; imported here with the rest,
# so that the launcher's fork server (fdwev_tools.fork_server) does it once for the recorder.
import rosbags.typesys.stores.ros2_jazzy  # noqa: F401
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

#: The .msg files of the fdwev_msgs interface package.
MSG_DIR = Path(__file__).resolve().parent / "interfaces" / "msg"
PACKAGE = "fdwev_msgs"


def fdwev_message_definitions() -> dict[str, str]:
    """{'fdwev_msgs/msg/Name': msg text} for every .msg file of the package."""
    files = sorted(MSG_DIR.glob("*.msg"))
    if not files:
        raise FileNotFoundError(f"no .msg files in {MSG_DIR}")
    return {f"{PACKAGE}/msg/{f.stem}": f.read_text(encoding="utf-8") for f in files}


def _package_types() -> dict:
    types: dict = {}
    for name, text in fdwev_message_definitions().items():
        types.update(get_types_from_msg(text, name))
    return types


def make_fdwev_typestore() -> Typestore:
    """A new ROS 2 Jazzy typestore with every fdwev_msgs type registered (yours to extend)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(_package_types())
    return store


@lru_cache(maxsize=1)
def fdwev_typestore() -> Typestore:
    """The shared, read-only use typestore with every fdwev_msgs type registered."""
    return make_fdwev_typestore()


def typestore_for_bag(definitions: Iterable[tuple[str, str]]) -> Typestore:
    """The typestore that decodes a bag's topics, given as (message type, the .msg definition the
    bag embeds for it): the shared one, unless the bag's own definition of an fdwev_msgs type
    differs from the package's (an older bag, module docstring); then a new store with the bag's
    definitions of those types."""
    package = _package_types()
    recorded: dict = {}
    for msgtype, definition in definitions:
        if not msgtype.startswith(f"{PACKAGE}/") or not definition:
            continue
        types = get_types_from_msg(definition, msgtype)
        if types[msgtype] != package.get(msgtype):
            recorded.update({k: v for k, v in types.items() if k.startswith(f"{PACKAGE}/")})
    if not recorded:
        return fdwev_typestore()
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register({**package, **recorded})
    return store
