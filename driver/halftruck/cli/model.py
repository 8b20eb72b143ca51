"""Commands on the model itself: ``validate``, ``simulate``, ``spectral``, ``vehicle``."""

from __future__ import annotations

import os

from halftruck_phys.parameters import ROAD_DURATION

from halftruck.cli import flags
from halftruck.cli.inputs import (design_params, explicit_params, in_mode, realizations,
                                  refuse_contradictions, refuse_realizations_off_random_roads,
                                  require_fmu, with_speed)
from halftruck.core.errors import UsageError
from halftruck.model.road_spec import ROAD_SPEC_HELP

#: spectral's speed [km/h] when neither --speed nor V is given.
DEFAULT_SPECTRAL_KMH = 80.0


def register(sub, design) -> None:
    v = sub.add_parser("validate", help="FMU vs independent reference report",
                       description="Run the validation cases (linear/nonlinear x sine/bump, "
                       "random road, preloaded, ISO 8608 class C, tyre lift-off on class E, "
                       "measured profile; every index incl. ISO 2631-1 weighted comfort, DLC, "
                       "road stress and lift-off) on the FMU and the scipy reference, and a "
                       "linear design over 80 km of ISO road against its exact spectral "
                       "figures; write "
                       "DIR/report.md, one PNG per case and DIR/metrics.json. Exit status 1 "
                       "when a case fails.")
    flags.add_out(v)
    flags.add_fmu(v)
    v.add_argument("--case", action="append", metavar="NAME",
                   help="run only this case (repeatable)")
    v.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="processes the FMU-vs-reference cases run on (default: CPU count)")
    v.set_defaults(run=cmd_validate)

    s = sub.add_parser("simulate", help="one run: CSV of outputs, indices JSON, plot",
                       description="Simulate the FMU once and write DIR/outputs.csv, "
                       "DIR/indices.json and DIR/simulation.png.")
    flags.add_out(s)
    flags.add_fmu(s)
    s.add_argument("--road", metavar="ROAD", help=f"road: {ROAD_SPEC_HELP} (default: sine)")
    flags.add_speed(s)
    s.add_argument("--duration", type=flags.positive("--duration"), default=None,
                   help="analysed time after the lead-in [s], the whole run at most 86400 "
                   "(default: " + ", ".join(f"{d:g} for {r}" for r, d in ROAD_DURATION.items()
                                            if r not in ("iso", "random"))
                   + "; on a random road the planned record, see --length)")
    flags.add_record(s)
    s.add_argument("--interval", type=flags.positive("--interval"), default=None,
                   help="output (communication) interval [s] (default 0.001; 0.01 on a "
                   "random road, whose planned runs last minutes)")
    flags.add_params(s)
    flags.add_mode(s)
    flags.add_realizations(s, what=" (the series and plot are of the first)")
    flags.add_max_simulated(s)
    s.set_defaults(run=cmd_simulate)

    sp = sub.add_parser("spectral", parents=[design],
                        help="exact stationary figures of a linear design on ISO 8608 roads",
                        description="For a linear suspension (k2 = k4 = 0) on ISO 8608 roads: "
                        "the exact stationary DLC, road-stress factor, road damage, r.m.s. and "
                        "ISO 2631-1 weighted acceleration and suspension travel, from the "
                        "model's transfer matrix and the road PSD (no simulation; "
                        "milliseconds per point). Prints a table; with --out also writes "
                        "DIR/spectral.json.")
    sp.add_argument("--road", default="iso:C",
                    help="comma list of ISO 8608 roads iso:A..iso:H (default iso:C)")
    sp.add_argument("--speed", default=None,
                    help=f"speeds [km/h]: START:STOP:STEP or a comma list (default: V when "
                    f"given as a parameter, else {DEFAULT_SPECTRAL_KMH:g})")
    sp.add_argument("--vehicle", metavar="NAME|FILE", default="study",
                    help="the vehicle: study (the parameter table's half truck, default), a "
                    "catalogue vehicle (rigid2, rigid3, artic5) or a TOML file "
                    "(docs/vehicles.md); for another than study, --set and --params take only "
                    "the road's fields, V and load, and the table has one DLC per axle")
    sp.add_argument("--variant", choices=("steel", "air"), default="steel",
                    help="the vehicle's suspension variant (default steel)")
    flags.add_out(sp, required=False, help="also write DIR/spectral.json")
    sp.set_defaults(run=cmd_spectral)

    ve = sub.add_parser("vehicle", help="a vehicle's description, static axle loads and modes",
                        description="Print a vehicle of the catalogue (study, rigid2, rigid3, "
                        "artic5) or of a TOML file (docs/vehicles.md): its units, hitches and "
                        "axles, and for each suspension variant (steel, air) laden and unladen "
                        "its static axle and hitch loads and the modes of its linearised "
                        "equations. --json prints the same in SI units.")
    ve.add_argument("vehicle", metavar="NAME|FILE",
                    help="a catalogue name (study, rigid2, rigid3, artic5) or a TOML file")
    ve.add_argument("--variant", choices=("steel", "air"), default=None,
                    help="only this suspension variant (default: every one it has)")
    ve.add_argument("--json", action="store_true", help="print JSON (SI units) instead")
    ve.set_defaults(run=cmd_vehicle)


def cmd_validate(args) -> int:
    from halftruck.storage.output_folder import OutputFolder
    from halftruck.studies.validate import run_validation, select_cases

    cases, spectral, pooled = select_cases(args.case)
    flags.check_workers(args.workers)
    require_fmu(args.fmu)
    folder = OutputFolder(args.out, "validate")
    folder.check()
    with folder:
        report = run_validation(args.fmu, args.out, cases, spectral_cases=spectral,
                                pooled_cases=pooled, workers=args.workers)
    skipped = report["not_run"]
    print(f"{'PASS' if report['passed'] else 'FAIL'}: {args.out / 'report.md'}"
          + (f" ({len(skipped)} case(s) not run: {skipped[0]['reason']})" if skipped else ""))
    return 0 if report["passed"] else 1


def cmd_simulate(args) -> int:
    from halftruck_phys.parameters import defaults

    from halftruck.core.workload import Workload, check_workload
    from halftruck.model.realizations import is_random
    from halftruck.model.road_spec import parse_road
    from halftruck.storage.output_folder import OutputFolder

    explicit = explicit_params(args)
    spec = parse_road(args.road) if args.road else None
    refuse_contradictions(explicit, [spec] if spec else [], speeds_kmh=args.speed)
    params = in_mode(args.mode, with_speed(explicit, args.speed), explicit)
    k = realizations(args.realizations)
    random_road = (spec.kind in ("iso", "random") if spec is not None
                   else is_random({**defaults(), **params}))
    refuse_realizations_off_random_roads(args, [{**params, **(spec.params if spec else {})}])
    interval = args.interval or (1e-2 if random_road else 1e-3)
    # The flags are checked: only now the FMU runner (numba) and the report (matplotlib),
    # 0.7 s of imports a refused command line does not pay.
    from halftruck.reports.simulation import summary_text, write_simulation
    from halftruck.studies.simulate import plan_simulation, simulate

    params, road, duration, plan = plan_simulation(
        params, spec, args.duration, interval, lead_in=args.lead_in, length=args.length,
        realizations_count=k, twin=not args.plain)
    runs = k if is_random({**defaults(), **params}) else 1
    check_workload(Workload(runs, runs * duration), "this simulation", args.max_simulated,
                   "fewer --realizations or a shorter --duration or --length")
    folder = OutputFolder(args.out, "simulate")
    folder.check()
    require_fmu(args.fmu)
    result = simulate(args.fmu, params, road, duration, interval, k, plan)
    with folder:
        write_simulation(args.out, result)
    print(summary_text(result, args.out))
    return 0


def cmd_spectral(args) -> int:
    from halftruck.model.road_spec import check_distinct, labelled, parse_roads, parse_speeds
    from halftruck.storage.output_folder import OutputFolder

    if args.vehicle != "study":
        return _vehicle_spectral(args)
    if args.variant != "steel":
        raise UsageError("--variant air: the study vehicle's springs are the parameter "
                         "table's (spring_f, spring_r = 1 for air)")
    params = design_params(args)
    explicit = explicit_params(args)
    roads = parse_roads(args.road)
    if args.speed is None:  # the speed of V given as a parameter, else 80 km/h
        speeds = [params["V"] * 3.6] if "V" in explicit else [DEFAULT_SPECTRAL_KMH]
    else:
        speeds = parse_speeds(args.speed)
    refuse_contradictions(explicit, roads, args.speed, [] if args.speed is None else speeds)
    check_distinct(roads, params)
    roads = labelled(roads, params)
    for road in roads:
        if road.kind != "iso":
            raise UsageError(f"--road {road.text}: exact spectral figures need an ISO 8608 "
                             f"road (iso:A .. iso:H)")
    folder = OutputFolder(args.out, "spectral") if args.out is not None else None
    if folder is not None:
        folder.check()
    # The flags are checked: only now scipy (1.5 s of imports a refused command line skips).
    from halftruck.model.spectral import spectral_study
    from halftruck.reports.spectral import SHOWN, write_spectral

    points = spectral_study(params, roads, speeds)
    width = max(7, *(len(road.text) for road in roads))
    print(f"{'road':{width}s} km/h " + " ".join(f"{n:>13s}" for n in SHOWN))
    for road, v, figures in points:
        print(f"{road.text:{width}s} {v:4g} " + " ".join(f"{figures.figures[n]:13.6g}"
                                                        for n in SHOWN))
        for note in figures.notes:
            print(f"        note: {note}")
    if folder is not None:
        with folder:
            write_spectral(args.out, points)
        print(f"-> {args.out / 'spectral.json'}")
    return 0


def cmd_vehicle(args) -> int:
    import json

    from halftruck.model.vehicles import resolve_vehicle, summary, summary_text

    record = summary(resolve_vehicle(args.vehicle),
                     variants=[args.variant] if args.variant else None)
    print(json.dumps(record.to_dict(), indent=1) if args.json else summary_text(record))
    return 0


#: The parameters a catalogue vehicle's spectral figures take from --set / --params: the road,
#: the speed and the load case (its suspension is its file's).
VEHICLE_SPECTRAL_PARAMS = ("iso_class", "road_gd_n0", "road_waviness", "road_n_min",
                           "road_n_max", "V", "load")


def _vehicle_spectral(args) -> int:
    from halftruck_phys.parameters import defaults
    from halftruck_phys.vehicle import VehicleError, variant

    from halftruck.model.road_spec import parse_roads, parse_speeds
    from halftruck.model.vehicle_spectral import vehicle_spectral_figures
    from halftruck.model.vehicles import VehicleInputError, linearised, resolve_vehicle
    from halftruck.storage.files import write_json
    from halftruck.storage.output_folder import OutputFolder

    if args.setup or args.result:
        raise UsageError(f"--{'setup' if args.setup else 'result'}: --vehicle {args.vehicle} "
                         f"takes its design from its vehicle file")
    explicit = explicit_params(args)
    other = sorted(set(explicit) - set(VEHICLE_SPECTRAL_PARAMS))
    if other:
        raise UsageError(f"--set {other[0]}: --vehicle {args.vehicle} takes its suspension "
                         f"from its vehicle file; --set and --params take only "
                         f"{', '.join(VEHICLE_SPECTRAL_PARAMS)}")
    try:
        vehicle = variant(resolve_vehicle(args.vehicle), args.variant)
    except VehicleError as e:
        raise VehicleInputError(str(e)) from None
    load = float(explicit.get("load", 1.0))
    linearised(vehicle, load)  # its statics, refused in one line when it has none
    roads = parse_roads(args.road)
    for road in roads:
        if road.kind != "iso":
            raise UsageError(f"--road {road.text}: exact spectral figures need an ISO 8608 "
                             f"road (iso:A .. iso:H)")
    if args.speed is None:
        speeds = [explicit["V"] * 3.6] if "V" in explicit else [DEFAULT_SPECTRAL_KMH]
    else:
        speeds = parse_speeds(args.speed)
    folder = OutputFolder(args.out, "spectral") if args.out is not None else None
    if folder is not None:
        folder.check()
    points = []
    for road in roads:
        p = {**defaults(), **explicit, **road.params}
        for kmh in speeds:
            try:
                points.append((road.text, kmh, vehicle_spectral_figures(vehicle, p, kmh / 3.6,
                                                                        load)))
            except ValueError as e:
                raise VehicleInputError(f"--vehicle {args.vehicle}: {e}") from None
    names = [a.name for a in vehicle.axles]
    width = max(7, *(len(r) for r in (road.text for road in roads)))
    print(f"{vehicle.name} ({args.variant}, load {load:g}): DLC per axle, seat a_w [m/s2]")
    print(f"{'road':{width}s} km/h " + " ".join(f"{n:>10s}" for n in names) + "       a_w")
    for text, kmh, r in points:
        print(f"{text:{width}s} {kmh:4g} " + " ".join(f"{d:10.4f}" for d in r.dlc)
              + f" {r.ride_rms_w:9.4f}")
        worst = max(r.pull_fraction)
        if worst > 1e-4:
            axle = names[r.pull_fraction.index(worst)]
            print(f"        note: a linear tyre of axle {axle} would pull on the road "
                  f"{100 * worst:.3g} % of the time: a real tyre lifts off then")
    if folder is not None:
        with folder:
            write_json(args.out / "spectral.json",
                       {"vehicle": vehicle.name, "variant": args.variant, "load": load,
                        "points": [{"road": t, "speed_kmh": k, **r.to_dict()}
                                   for t, k, r in points]})
        print(f"-> {args.out / 'spectral.json'}")
    return 0
