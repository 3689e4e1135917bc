"""Where a result came from: the source revision, the machine and the date, stored beside it."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = ("benchmarks/results", "figures", "*.md")
"""What results and notes are written to, left out of the ``-dirty`` check."""


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def provenance() -> dict[str, Any]:
    """``commit`` (this checkout's short hash, ``-dirty`` when a tracked file outside ``OUTPUTS``
    differs from it; None outside git), ``machine`` (processor, CPU count, Python) and ``date``
    (UTC, ISO 8601)."""
    try:
        head = _git("rev-parse", "--short", "HEAD")
        changed = _git("status", "--porcelain", "--untracked-files=no", "--", ".", *(f":(exclude){p}" for p in OUTPUTS))
        commit = head + ("-dirty" if changed else "")
    except (OSError, subprocess.CalledProcessError):
        commit = None
    cpu = platform.processor() or platform.machine()
    return {
        "commit": commit,
        "machine": f"{cpu}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
