"""Commands on the FMU as an artefact: ``build-fmu``, ``export`` (``--ssp``), ``check-host``,
and ``cosim``, which runs an SSP file in the project's Python master."""

from __future__ import annotations

from halftruck.cli import flags
from halftruck.core.errors import UsageError
from halftruck.fmu import DEFAULT_FMU
from halftruck.fmu.build import add_build_flags
from halftruck.cli.inputs import require_fmu


def register(sub) -> None:
    b = sub.add_parser("build-fmu", help="build HalfTruck.fmu (and Road.fmu, Controller.fmu, "
                       "the catalogue vehicles' Rigid2.fmu, Rigid3.fmu, Artic5.fmu) from the "
                       "installed package",
                       description="Build the FMI 2.0 co-simulation FMUs from the sources the "
                       "package ships (physics, slaves, status shim; pythonfmu and a C compiler "
                       "for the shim), so an installed wheel needs no checkout: the truck, its "
                       "road as a signal source, its semi-active damper controller and one FMU "
                       "per catalogue vehicle (docs/vehicles.md).")
    add_build_flags(b)
    b.set_defaults(run=cmd_build_fmu)

    e = sub.add_parser("export", help="build the FMU for another machine, with HOSTING.md",
                       description="Build HalfTruck.fmu from the installed package into DIR, "
                       "check it in a C host and a Python host without packages on this "
                       "machine, and write DIR/HOSTING.md (what a host needs, the check's "
                       "results, every failure message with its fix) with the host check "
                       "itself (DIR/check_host.py, DIR/fmi2_master.c) for the target machine. "
                       "With --ssp, also DIR/HalfTruck.ssp: the truck driven by Road.fmu (and "
                       "Controller.fmu) in SSP 1.0 for the study's Table 4 set-up, checked "
                       "against the SSP schema and run in the Python master, the C master and "
                       "libcosim beside HalfTruck.fmu alone.")
    flags.add_out(e)
    add_system_flags(e.add_argument_group("co-simulated system (--ssp)"))
    e.add_argument("--ssp", action="store_true",
                   help="also write DIR/HalfTruck.ssp and run it in each co-simulation host")
    e.set_defaults(run=cmd_export)

    co = sub.add_parser("cosim", help="run an SSP file in the project's Python master",
                        description="Co-simulate SSP (an SSP 1.0 file such as the HalfTruck.ssp "
                        "of export --ssp) in the project's Python master on fmpy: fixed "
                        "communication step, Jacobi or Gauss-Seidel, with or without input "
                        "derivatives, every parameter binding of the SSD applied. Writes "
                        "DIR/outputs.csv (the truck's outputs at every communication point) and "
                        "DIR/indices.json (its indices, and beside them HalfTruck.fmu alone on "
                        "the same set-up: the coupling error).")
    co.add_argument("ssp", type=flags.file_path("SSP"), metavar="SSP", help="the .ssp file")
    flags.add_out(co)
    co.add_argument("--step", type=flags.positive("--step"), default=1e-3, metavar="S",
                    help="communication step [s] (default 0.001)")
    co.add_argument("--stop", type=flags.positive("--stop"), metavar="S",
                    help="stop time [s] (default: the SSD's DefaultExperiment)")
    co.add_argument("--method", choices=("jacobi", "gauss-seidel"), default="jacobi",
                    help="Jacobi (every element steps from the values at the communication "
                    "point) or Gauss-Seidel (one after another, the truck first)")
    co.add_argument("--derivatives", action="store_true",
                    help="pass the road's output derivatives to the truck's inputs "
                    "(fmi2SetRealInputDerivatives, order 1)")
    co.set_defaults(run=cmd_cosim)

    c = sub.add_parser("check-host", help="do the FMUs run in a C host and a bare Python here?",
                       description="Run a 10-s simulation of each FMU in a C FMI master "
                       "(compiled with cc; in this environment and in a clean one) and in a "
                       "Python host without packages; print each result. Exit status 1 when "
                       "one fails.")
    c.add_argument("fmu", type=flags.file_path("FMU"), nargs="*", metavar="FMU",
                   help=f"the .fmu files (default {DEFAULT_FMU} and the Road.fmu and "
                   f"Controller.fmu beside it, those that are there)")
    c.set_defaults(run=cmd_check_host)


def cmd_build_fmu(args) -> int:
    from halftruck.fmu.build import build_if_changed, selected_components

    print(build_if_changed(args.out, shim=not args.no_shim, if_changed=args.if_changed,
                           components=selected_components(args.component)))
    return 0


def add_system_flags(group) -> None:
    """The co-simulated system's set-up: road, speed, controller, stop time."""
    from halftruck.model.road_spec import ROAD_SPEC_HELP

    group.add_argument("--road", metavar="ROAD",
                       help=f"the road FMU's road: {ROAD_SPEC_HELP} (default: bump)")
    flags.add_speed(group)
    group.add_argument("--controller", metavar="NAME=VALUE,...",
                       help="add Controller.fmu with these gains, e.g. G_gnd_f=5000,G_gnd_r=5000 "
                       "(G_sky_f, G_sky_r, G_gnd_f, G_gnd_r, c_min, c_max [N s/m]); without it "
                       "the truck keeps its passive dampers")
    group.add_argument("--stop", type=flags.positive("--stop"), metavar="S",
                       help="the SSD's stop time [s] (default: the road's duration, 5 s for the "
                       "bump, 10 s otherwise)")
    flags.add_params(group, help="the truck's parameters in the SSP (over the study's Table 4; "
                                 "e.g. air springs: spring_f = 1), a TOML file")


def system_from(args):
    """The :class:`~halftruck.cosim.system.System` and stop time of the system flags."""
    from halftruck_phys.components import CONTROLLER_PARAMETERS

    from halftruck.cli.inputs import with_speed
    from halftruck.cosim.export import SSP_STEP
    from halftruck.cosim.master import CosimSettings
    from halftruck.cosim.system import truck_system
    from halftruck.model.param_files import parse_pairs
    from halftruck.model.road_spec import parse_road

    from halftruck.cli.inputs import explicit_params, refuse_contradictions

    spec = parse_road(args.road or "bump")
    explicit = explicit_params(args)
    refuse_contradictions(explicit, [spec], speeds_kmh=args.speed)
    truck = with_speed({**explicit, **spec.params}, args.speed)
    controller = None
    if args.controller is not None:
        pairs = [p.strip() for p in args.controller.split(",")]
        if not any(pairs) or not all(pairs):
            raise UsageError(f"--controller {args.controller!r}: expected NAME=VALUE pairs "
                             f"separated by commas, none of them empty")
        names = [p.partition("=")[0].strip() for p in pairs]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise UsageError(f"--controller gives {twice[0]} twice; give each gain once")
        controller = parse_pairs(pairs, "--controller", CONTROLLER_PARAMETERS)
    system, stop = truck_system(truck, controller=controller), args.stop or spec.duration
    CosimSettings(stop=stop, step=SSP_STEP).check()  # before any build or run
    return system, stop


def cmd_export(args) -> int:
    from halftruck.fmu import host_check
    from halftruck.fmu.export import export
    from halftruck.reports.hosting import write_hosting
    from halftruck.storage.output_folder import OutputFolder

    system = stop = None
    if args.ssp:
        system, stop = system_from(args)  # a bad road or gain is refused before any build
    else:
        given = [f for f, v in (("--road", args.road), ("--speed", args.speed),
                                ("--controller", args.controller), ("--stop", args.stop),
                                ("--params", args.params), ("--set", args.pairs),
                                ("--load", args.load))
                 if v is not None]
        if given:
            raise UsageError(f"{given[0]} describes the co-simulated system, which only "
                             f"--ssp writes: add --ssp or drop {given[0]}")
    with OutputFolder(args.out, "export"):
        facts = export(args.out)
        if system is not None:
            from halftruck.cosim.export import export_ssp

            facts["ssp"] = export_ssp(args.out, system, stop)
        write_hosting(args.out, facts)
    print(host_check.format_report(facts["checks"]))
    ok = host_check.all_passed(facts["checks"])
    if system is not None:
        from halftruck.cosim.export import format_ssp_report

        print(format_ssp_report(facts["ssp"]))
        ok = ok and not facts["ssp"]["schema_problems"] and all(
            row["ok"] for row in facts["ssp"]["hosts"])
    print(f"wrote {args.out / 'HalfTruck.fmu'} ({facts['size_bytes'] / 1024:.0f} KiB), "
          f"{args.out / 'HOSTING.md'}, check_host.py, fmi2_master.c"
          + (", HalfTruck.ssp" if system is not None else ""))
    return 0 if ok else 1


def cmd_cosim(args) -> int:
    from halftruck.reports.cosim import summary_text, write_cosim
    from halftruck.storage.output_folder import OutputFolder
    from halftruck.studies.cosim import cosimulate

    folder = OutputFolder(args.out, "cosim")
    folder.check()
    result = cosimulate(args.ssp, step=args.step, stop=args.stop, method=args.method,
                        derivatives=args.derivatives)
    with folder:
        write_cosim(args.out, result)
    print(summary_text(result, args.out))
    return 0


def cmd_check_host(args) -> int:
    from halftruck.fmu import host_check

    from halftruck.fmu.build import COMPONENTS, component_path

    fmus = args.fmu or [p for p in (component_path(DEFAULT_FMU, c) for c in COMPONENTS)
                        if p == DEFAULT_FMU or p.is_file()]
    for fmu in fmus:
        require_fmu(fmu)
    ok = True
    for fmu in fmus:
        results = host_check.check_host(fmu)
        print(f"{fmu}:")
        print(host_check.format_report(results))
        ok = ok and host_check.all_passed(results)
    return 0 if ok else 1
