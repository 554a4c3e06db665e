"""What produced a result besides its settings: the code, the numeric packages and the machine.

A study or paper run is bit-reproducible on one machine with one set of packages. On another CPU or with other
package versions the last bits differ, and the contact dynamics and the training amplify them into a few points
of accuracy and an insertion or two per cell (``docs/FINDINGS.md``), so every report records its environment.
"""

from __future__ import annotations

import platform
from importlib import metadata
from typing import Any

from learning.model_file import code_version

#: Distributions whose version can change the numbers of a run.
NUMERIC_PACKAGES = ("mujoco", "numpy", "numba", "llvmlite", "scipy", "scikit-learn", "scikit-fuzzy")
#: SIMD features numpy reports that pick different kernels (and so different roundings).
_SIMD_FEATURES = ("SSE42", "AVX", "AVX2", "FMA3", "AVX512F", "AVX512_SKX")


def environment() -> dict[str, Any]:
    """``{"liveline", "python", "packages": {name: version or None}, "machine", "cpu", "simd"}`` of this process."""
    packages: dict[str, str | None] = {}
    for name in NUMERIC_PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    return {
        "liveline": code_version(),
        "python": platform.python_version(),
        "packages": packages,
        "machine": platform.machine(),
        "cpu": _cpu_model(),
        "simd": _simd_features(),
    }


def _cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else what :mod:`platform` knows)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for text in cpuinfo:
                if text.startswith("model name"):
                    return text.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _simd_features() -> list[str]:
    """The SIMD features of :data:`_SIMD_FEATURES` numpy found on this CPU (empty if numpy does not say)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__  # numpy's own table; not public API
    except ImportError:
        return []
    return [name for name in _SIMD_FEATURES if __cpu_features__.get(name)]
