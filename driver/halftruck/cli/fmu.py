"""Commands on the FMU as an artefact: ``build-fmu``, ``export``, ``check-host``."""

from __future__ import annotations

from pathlib import Path

from halftruck.cli import flags
from halftruck.fmu import DEFAULT_FMU
from halftruck.fmu.build import add_build_flags
from halftruck.cli.inputs import require_fmu


def register(sub) -> None:
    b = sub.add_parser("build-fmu", help="build HalfTruck.fmu from the installed package",
                       description="Build the FMI 2.0 co-simulation FMU from the sources the "
                       "package ships (physics, slave, status shim; pythonfmu and a C compiler "
                       "for the shim), so an installed wheel needs no checkout.")
    add_build_flags(b)
    b.set_defaults(run=cmd_build_fmu)

    e = sub.add_parser("export", help="build the FMU for another machine, with HOSTING.md",
                       description="Build HalfTruck.fmu from the installed package into DIR, "
                       "check it in a C host and a Python host without packages on this "
                       "machine, and write DIR/HOSTING.md (what a host needs, the check's "
                       "results, every failure message with its fix) with the host check "
                       "itself (DIR/check_host.py, DIR/fmi2_master.c) for the target machine.")
    flags.add_out(e)
    e.set_defaults(run=cmd_export)

    c = sub.add_parser("check-host", help="does the FMU run in a C host and a bare Python here?",
                       description="Run a 10-s simulation of FMU in a C FMI master (compiled "
                       "with cc; in this environment and in a clean one) and in a Python host "
                       "without packages; print each result. Exit status 1 when one fails.")
    c.add_argument("fmu", type=Path, nargs="?", default=DEFAULT_FMU, metavar="FMU",
                   help=f"the .fmu file (default {DEFAULT_FMU})")
    c.set_defaults(run=cmd_check_host)


def cmd_build_fmu(args) -> int:
    from halftruck.fmu.build import build_if_changed

    print(build_if_changed(args.out, shim=not args.no_shim, if_changed=args.if_changed))
    return 0


def cmd_export(args) -> int:
    from halftruck.fmu import host_check
    from halftruck.fmu.export import export
    from halftruck.reports.hosting import write_hosting
    from halftruck.storage.output_folder import OutputFolder

    with OutputFolder(args.out, "export"):
        facts = export(args.out)
        write_hosting(args.out, facts)
    print(host_check.format_report(facts["checks"]))
    print(f"wrote {args.out / 'HalfTruck.fmu'} ({facts['size_bytes'] / 1024:.0f} KiB), "
          f"{args.out / 'HOSTING.md'}, check_host.py, fmi2_master.c")
    return 0 if host_check.all_passed(facts["checks"]) else 1


def cmd_check_host(args) -> int:
    from halftruck.fmu import host_check

    require_fmu(args.fmu)
    results = host_check.check_host(args.fmu)
    print(host_check.format_report(results))
    return 0 if host_check.all_passed(results) else 1
