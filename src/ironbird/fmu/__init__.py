"""FMI 2.0 / 3.0 co-simulation export of the real-time model (Linux and Windows x86_64).

``export_fmu(params, level, faults, step_s, out_path) -> Path`` builds an FMU whose shared library
is the compiled step kernel (``ironbird.core.drivers.export`` -> LLVM IR -> object, linked with the
FMI wrapper ``fmi2_wrapper.c`` / ``fmi3_wrapper.c``; a Windows DLL with MinGW-w64);
``ironbird.fmu.cli.register`` adds ``ironbird export-fmu``; ``ironbird.fmu.bench`` measures doStep
from C hosts (Linux, Wine) and from FMPy.  See ``docs/fmu.md``.
"""

from ironbird.fmu.exporter import DEFAULT_STEP_S, export_fmu, fmu_metadata, parse_faults

__all__ = ["DEFAULT_STEP_S", "export_fmu", "fmu_metadata", "parse_faults"]
