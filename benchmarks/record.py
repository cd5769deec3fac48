"""The benchmark scripts' tables for the docs: each script prints its figures and,
with ``--docs``, also writes them as ``benchmarks/results/<name>.md``, headed by
the machine they were measured on, which ``docs/performance.md`` includes. A
figure on the docs page is then always the output of a script, never typed in."""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def machine() -> str:
    """The machine and the software a figure was measured with, in one line."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        kib = next(
            int(line.split()[1])
            for line in Path("/proc/meminfo").read_text().splitlines()
            if line.startswith("MemTotal")
        )
        memory = f", {kib / 2**20:.0f} GiB"
    except (OSError, StopIteration):
        memory = ""
    versions = []
    for module in ("numpy", "mujoco", "cv2"):
        if module in sys.modules:
            versions.append(f"{module} {sys.modules[module].__version__}")
    # the renderer only where something rendered
    gl = f"; MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}" if "mujoco" in sys.modules else ""
    return (
        f"{cpu}, {os.cpu_count()} cores{memory}; Python {platform.python_version()}"
        f"{', ' + ', '.join(versions) if versions else ''}{gl}"
    )


def table(header: list[str], rows: list[list[object]]) -> list[str]:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]


def write(name: str, command: str, lines: list[str]) -> Path:
    """``benchmarks/results/<name>.md``: the command, the machine and the date, then
    ``lines`` (Markdown)."""
    RESULTS.mkdir(exist_ok=True)
    head = [f"`{command}` on {machine()}, {time.strftime('%Y-%m-%d')}:", ""]
    path = RESULTS / f"{name}.md"
    path.write_text("\n".join(head + lines) + "\n")
    print(f"wrote {path}")
    return path
