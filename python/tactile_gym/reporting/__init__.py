"""What every report and training record shares: provenance (machine, git commit, package
versions, input hashes, the command line), markdown tables and number formatting.

One implementation each, so a report header or a number format is changed in one place.
"""

from __future__ import annotations

from . import provenance
from .machine import cpu_model, describe_cpuinfo
from .markdown import produced_by, table
from .numbers import fixed, signed_pct
from .provenance import (
    MachineInfo,
    command_line,
    git_commit,
    machine_info,
    package_versions,
    run_header,
    sha256_file,
    utc_now,
)

__all__ = [
    "MachineInfo",
    "command_line",
    "cpu_model",
    "describe_cpuinfo",
    "fixed",
    "git_commit",
    "machine_info",
    "package_versions",
    "produced_by",
    "provenance",
    "run_header",
    "sha256_file",
    "signed_pct",
    "table",
    "utc_now",
]
