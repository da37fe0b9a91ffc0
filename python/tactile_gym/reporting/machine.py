"""What machine a report was made on: one place for the CPU model lookup every report uses."""

from __future__ import annotations

import platform
from pathlib import Path

__all__ = ["cpu_model", "describe_cpuinfo"]

#: Widest vector extension first: ONNX Runtime's convolutions are several times faster with
#: AVX-512 than with AVX2, so timings are only comparable between CPUs of the same level.
_SIMD_LEVELS = (("avx512f", "AVX-512"), ("avx2", "AVX2"), ("avx", "AVX"), ("sse4_2", "SSE4.2"))


def describe_cpuinfo(text: str) -> str | None:
    """``NAME (family F model M, SIMD)`` from the first processor of a /proc/cpuinfo text."""
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            if fields:
                break
            continue
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    name = fields.get("model name")
    if not name:
        return None
    flags = set(fields.get("flags", "").split())
    simd = next((label for flag, label in _SIMD_LEVELS if flag in flags), None)
    details = []
    if fields.get("cpu family") and fields.get("model"):
        details.append(f"family {fields['cpu family']} model {fields['model']}")
    if simd:
        details.append(simd)
    return f"{name} ({', '.join(details)})" if details else name


def cpu_model() -> str:
    """The CPU's model name, x86 family / model and widest SIMD level from /proc/cpuinfo, else
    what `platform` knows."""
    try:
        described = describe_cpuinfo(Path("/proc/cpuinfo").read_text())
    except OSError:
        described = None
    return described or platform.processor() or platform.machine() or "unknown CPU"
