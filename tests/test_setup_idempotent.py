"""scripts/setup run again with nothing changed changes nothing (and only checks stamps)."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"


def _snapshot() -> dict[str, float]:
    """Modification times of the stamps and of the installed interface package."""
    files = [*VENV.glob(".fdwev-*.sha256"), *VENV.glob("lib/python3*/site-packages/fdwev_msgs/msg/*.py")]
    return {str(f): f.stat().st_mtime for f in files}


def _run_setup() -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "scripts" / "setup")], capture_output=True, text=True, timeout=900, env={**os.environ}
    )


def test_second_setup_run_rebuilds_nothing() -> None:
    first = _run_setup()  # brings the venv up to date, whatever the state
    assert first.returncode == 0, first.stderr
    before = _snapshot()
    assert before, "setup has not run: no stamps in .venv"
    started = time.monotonic()
    result = _run_setup()
    elapsed = time.monotonic() - started
    assert result.returncode == 0, result.stderr
    assert "installing" not in result.stdout and "building" not in result.stdout, result.stdout
    assert _snapshot() == before
    # Its duration is a figure for the notes, not a pass/fail criterion of a shared machine.
    print(f"second setup run: {elapsed:.2f} s")
