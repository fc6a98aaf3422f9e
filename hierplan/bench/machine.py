"""The machine the benchmark ran on, for the header of ``docs/benchmarks.md``.

The paper's times (Sec. V) were measured on its own machine (Python + Box2D + MATLAB, 2015);
ours are printed beside them with this description. The reference timings that make figures
comparable across machines are :mod:`hierplan.bench.calibration`'s.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from importlib.metadata import version

        drake = version("drake")
    except Exception:  # noqa: BLE001 - only for the header
        drake = "?"
    return (
        f"{cpu}, {os.cpu_count()} cores; {platform.system()} {platform.release()}; "
        f"Python {platform.python_version()}; Drake {drake}"
    )
