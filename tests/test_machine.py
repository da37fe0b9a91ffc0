"""The CPU description every report's provenance line uses (tactile_gym.reporting)."""

from __future__ import annotations

from tactile_gym.reporting import cpu_model, describe_cpuinfo

XEON = """processor\t: 0
vendor_id\t: GenuineIntel
cpu family\t: 6
model\t\t: 106
model name\t: Intel(R) Xeon(R) Processor
flags\t\t: fpu sse4_2 avx avx2 avx512f avx512bw

processor\t: 1
model name\t: Something else
"""


def test_describes_family_model_and_widest_simd() -> None:
    assert describe_cpuinfo(XEON) == "Intel(R) Xeon(R) Processor (family 6 model 106, AVX-512)"
    epyc = (
        "cpu family\t: 23\nmodel\t\t: 1\nmodel name\t: AMD EPYC\nflags\t\t: sse4_2 avx fma avx2\n"
    )
    assert describe_cpuinfo(epyc) == "AMD EPYC (family 23 model 1, AVX2)"


def test_missing_fields() -> None:
    assert describe_cpuinfo("model name\t: Plain CPU\n") == "Plain CPU"
    assert describe_cpuinfo("processor\t: 0\n") is None
    assert cpu_model()  # whatever this machine is, never empty
