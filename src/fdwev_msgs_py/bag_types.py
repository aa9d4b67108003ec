"""fdwev_msgs for rosbags: a typestore that knows the project's .msg files.

Bags recorded by the project decode without a ROS graph (and without the built interface package)
because the very .msg files the interfaces are generated from are registered here.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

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


def make_fdwev_typestore() -> Typestore:
    """A new ROS 2 Jazzy typestore with every fdwev_msgs type registered (yours to extend)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for name, text in fdwev_message_definitions().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


@lru_cache(maxsize=1)
def fdwev_typestore() -> Typestore:
    """The shared, read-only use typestore with every fdwev_msgs type registered."""
    return make_fdwev_typestore()
