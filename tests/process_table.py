"""The host's process table from /proc, for tests of the launcher's processes."""

from __future__ import annotations

from pathlib import Path


def process_stat(pid: int) -> tuple[int, str, str] | None:
    """(parent pid, command name, state) of process ``pid``, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    name = text[text.index("(") + 1:text.rindex(")")]
    state, ppid = text[text.rindex(")") + 2:].split()[:2]
    return int(ppid), name, state


def running(pid: int) -> bool:
    """Whether process ``pid`` still runs (not gone, not a zombie: init reaps those when it can)."""
    stat = process_stat(pid)
    return stat is not None and stat[2] != "Z"


def parents() -> dict[int, tuple[int, str, str]]:
    """Every live process: pid -> (parent pid, command name, state)."""
    table = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (stat := process_stat(int(entry.name))) is not None:
            table[int(entry.name)] = stat
    return table
