"""``ironbird export-fmu``: the FMI 2.0 / 3.0 co-simulation export on the command line.

Wiring (in ``ironbird.cli.build_parser``, after the other subcommands)::

    from ironbird.fmu.cli import register
    register(sub)

``register`` adds the subcommand and sets ``func``; errors are ``InputError`` (printed by
``ironbird.cli.main`` as ``ironbird: error: ...``, exit code 2).
"""

from __future__ import annotations


def cmd_export_fmu(args) -> int:
    from ironbird.fmu.exporter import FAULT_INPUTS, export_fmu, fmu_metadata
    from ironbird.params import load_params

    params = load_params(args.params, args.set or ())
    path = export_fmu(
        params,
        args.level,
        args.fault or (),
        args.step,
        args.out,
        rod_position_m=args.rod_position,
        fmi_version=args.fmi,
        windows=args.windows,
        scheduled=args.scheduled,
    )
    meta = fmu_metadata(path)
    if args.json:
        from ironbird.results import json_text

        print(
            json_text(
                {
                    k: meta[k]
                    for k in (
                        "guid",
                        "level",
                        "version",
                        "faults",
                        "communication_step_s",
                        "steps_per_communication_step",
                        "requires_glibc",
                        "fmi_version",
                        "binaries",
                    )
                }
                | {"fmu": str(path)}
            )
        )
        return 0
    faults = ", ".join(f"{k}={v:g}" for k, v in meta["start_values"].items() if k in FAULT_INPUTS and v)
    print(
        f"wrote {path}: FMI {meta['fmi_version']} "
        + " and ".join(
            {"CoSimulation": "co-simulation", "ScheduledExecution": "scheduled execution"}[i]
            for i in meta.get("interfaces", ["CoSimulation"])
        )
        + f", level {meta['level']} ({meta['version']}), "
        f"{meta['steps_per_communication_step']} steps of 1/{meta['step_rate_hz']:g} s per "
        f"{meta['communication_step_s']:g} s communication step"
        + (f", fault start values {faults}" if faults else "")
    )
    print(
        f"  binary: {meta['binaries']['linux']} (Linux x86_64, "
        f"{meta['native']['target_cpu']}, glibc >= {meta['requires_glibc']}); "
        + ("instantiationToken " if meta["fmi_version"] == "3.0" else "guid ")
        + meta["guid"]
    )
    if "windows" in meta["binaries"]:
        print(
            f"  binary: {meta['binaries']['windows']} (Windows x86_64, MinGW-w64, imports "
            + ", ".join(meta["windows_imports"])
            + ")"
        )
    else:
        print(
            "  no Windows binary ("
            + ("--no-windows" if args.windows is False else "x86_64-w64-mingw32-gcc not found")
            + ")"
        )
    return 0


def register(subparsers) -> None:
    """Add ``export-fmu`` to the ``ironbird`` subcommands."""
    from ironbird.core.catalog import FAULTS
    from ironbird.fmu.exporter import DEFAULT_STEP_S, FAULT_INPUTS

    s = subparsers.add_parser(
        "export-fmu",
        help="export the real-time model as an FMI 2.0 or 3.0 co-simulation FMU",
        description="Build an FMI 2.0 or 3.0 co-simulation FMU of one actuator (Linux x86_64 "
        "shared library, and a Windows x86_64 DLL when MinGW-w64 is installed): the compiled step "
        "with the parameter set, level and fault start values baked in.  Needs a C compiler "
        "(cc/gcc) and FMPy's FMI headers; the Windows DLL needs x86_64-w64-mingw32-gcc.",
    )
    s.add_argument(
        "--fmi",
        type=int,
        choices=(2, 3),
        default=2,
        help="FMI version: 2 (FMI 2.0, Real variables; the default) or 3 (FMI 3.0: Float64, Int32 "
        "and Boolean variables, the same names and value references)",
    )
    s.add_argument(
        "--scheduled",
        action="store_true",
        help="FMI 3.0 only: also offer Scheduled Execution, a periodic input clock frame_clock of the "
        "communication step (500 Hz by default) whose partition runs the step's kernel steps",
    )
    win = s.add_mutually_exclusive_group()
    win.add_argument(
        "--windows",
        dest="windows",
        action="store_const",
        const=True,
        default=None,
        help="require the Windows x86_64 DLL (binaries/win64 or binaries/x86_64-windows); "
        "default: built when x86_64-w64-mingw32-gcc is on PATH",
    )
    win.add_argument(
        "--no-windows", dest="windows", action="store_const", const=False, help="Linux binary only"
    )
    s.add_argument("--params", metavar="FILE", help="parameter set (default: reference)")
    s.add_argument(
        "--set", action="append", metavar="GROUP.KEY=VALUE", help="override one parameter (repeatable)"
    )
    s.add_argument(
        "--level",
        default="full",
        help="fidelity level (default full); V15-V22 hold their fault input's start "
        "value (see `ironbird levels`)",
    )
    s.add_argument(
        "--fault",
        action="append",
        metavar="NAME=SEVERITY",
        help="start value of a fault input (repeatable): NAME is an input "
        f"({', '.join(FAULT_INPUTS)}) or a fault code "
        f"({', '.join(f.code for f in FAULTS)}); MBDO = switch 1..6, "
        "MTBCKL=1, REBCKL=1",
    )
    s.add_argument(
        "--step",
        type=float,
        default=DEFAULT_STEP_S,
        metavar="SECONDS",
        help="communication step, a whole multiple of the model step 1/12000 s (default 0.002 s = 24 steps)",
    )
    s.add_argument(
        "--rod-position",
        type=float,
        default=0.0,
        metavar="M",
        help="initial rod position [m] (default 0: at rest, surface in equilibrium)",
    )
    s.add_argument("--out", required=True, metavar="NAME.fmu", help="the FMU file to write")
    s.add_argument("--json", action="store_true", help="print a JSON summary")
    s.set_defaults(func=cmd_export_fmu)
