"""Studies of one design: ``road-friendly``, ``speeds``, ``sensitivity``, and ``semiactive``
(the controlled truck against the best passive one)."""

from __future__ import annotations

from halftruck.cli import flags
from halftruck.cli.inputs import (design_params, explicit_params, log, model_id, realizations,
                                  refuse_contradictions, refuse_realizations_off_random_roads,
                                  refuse_study_sets, refuse_suspension_conflicts,
                                  simulations, with_speed)
from halftruck.core.errors import UsageError
from halftruck.model.road_spec import ROAD_SPEC_HELP

#: What the Annex II test sets itself: its 80-mm step, at its creep speed.
ROAD_FRIENDLY_SETS = {**{n: "the test drives off its own 80-mm step: drop it" for n in
                         ("road", "road_file", "iso_class")},
                      "V": "the test creeps at 5 km/h: drop it"}
#: What the semi-active study sets itself: its ISO road and its speeds.
SEMIACTIVE_SETS = {**{n: "use --road iso:X instead" for n in ("road", "road_file", "iso_class")},
                   "V": "use --design-speed and --speeds instead"}


#: What the suspension comparison sets itself: its roads, speeds, loads and designs.
COMPARE_SETS = {**{n: "use --road instead" for n in ("road", "road_file", "iso_class")},
                "V": "use --speed instead", "load": "the comparison runs both loads",
                **{n: "use --design KIND=RESULT (an optimize result) instead"
                   for n in ("k1", "k2", "k3", "k4", "c_sf", "c_sr", "spring_f", "spring_r")},
                **{f"{n}_{axle}": "use --design air=RESULT (an optimize result) instead"
                   for n in ("air_area", "air_volume", "air_reservoir", "air_pipe_diameter")
                   for axle in "fr"}}


def add_roads_and_speeds(parser, speeds: str, roads: str = "iso:B,iso:C,iso:D") -> None:
    """--road (a comma list) and --speed (a grid) of a study over roads and speeds."""
    parser.add_argument("--road", default=roads,
                        help=f"comma list of roads: {ROAD_SPEC_HELP} (default {roads})")
    parser.add_argument("--speed", default=speeds,
                        help=f"speeds [km/h]: START:STOP:STEP or a comma list (default "
                             f"{speeds})")


def register(sub, design) -> None:
    from halftruck.optim.objectives import OBJECTIVES
    from halftruck.studies.semiactive import SemiActiveSettings

    sa = sub.add_parser("semiactive", help="semi-active dampers (optimised sky-hook/ground-hook "
                        "gains) against the best passive design and the active limit",
                        description="Find the best linear passive design of static deflection "
                        "limit --s on the ISO road at --design-speed (the exact stationary "
                        "optimum), give its springs semi-active dampers within the passive "
                        "problem's damper bounds (behind the valve's lag damper_lag, 15 ms by "
                        "default), optimise the four gains of the hybrid law with the GA from "
                        "each of --seeds, freely and with the passive r.m.s. travel as a limit, "
                        "and judge the trucks on the same fresh ISO realisations at every "
                        "--speeds (road stress, road damage, DLC, a_w, travel, lift-off, damper "
                        "force with 95 % intervals and paired changes), at every --lags, and "
                        "over the map --map-roads x --map-speeds x --map-loads (re-optimising "
                        "up to --reoptimize corners where the gain is lost); run Annex II with "
                        "the dampers stuck at c_min and c_max; and place the trucks against the "
                        "active limit (the LQR optimum at their travel and force, Hrovat 1997). "
                        "Each claim is held against its published figure. Writes "
                        "DIR/semiactive.json, DIR/report.md, DIR/active_limit.png and the GAs' "
                        "runs in DIR/ga (resumable).")
    sg = sa.add_argument_group("study")
    flags.add_settings_flags(sg, SemiActiveSettings, {})
    bg = sa.add_argument_group("the truck (parameters over the FMU's defaults)")
    flags.add_params(bg)
    flags.add_mode(bg)
    flags.add_executor(bg)
    flags.add_out(sa)
    sa.set_defaults(run=cmd_semiactive,
                    interrupted="the GA's checkpoint in DIR/ga is kept: run it again to resume")

    cs = sub.add_parser("compare-suspensions", help="the best linear and cubic steel springs "
                        "against the best air suspension, laden and unladen",
                        description="Optimise (or take from --design) the linear steel, the "
                        "cubic steel and the air suspension at ISO C, 80 km/h, laden; judge all "
                        "three on every --road and --speed, laden and unladen, on fresh "
                        "realisations (road-stress factor, the study's road damage, DLC, a_w, "
                        "travel, lift-off with 95 % intervals, exact figures for the linear "
                        "design) and by the Annex II test at both loads; hold the air/steel DLC "
                        "ratio against OECD DIVINE's 'about half'. Writes DIR/comparison.json, "
                        "DIR/comparison.png and DIR/report.md (the GA runs in DIR/design_*).")
    add_roads_and_speeds(cs, "60,80,100")
    cs.add_argument("--design", action="append", default=[], metavar="KIND=RESULT",
                    help="take the linear, nonlinear or air design from an optimize "
                         "result.json instead of optimising it (repeatable)")
    cs.add_argument("--s", type=flags.positive("--s"), default=None,
                    help="static-deflection limit of the steel designs optimised here [m] "
                         "(default 0.15; the air design, levelled, has none)")
    flags.add_realizations(cs)
    cg = cs.add_argument_group("the truck (parameters over the FMU's defaults)")
    flags.add_params(cg)
    flags.add_executor(cg)
    flags.add_out(cs)
    cs.set_defaults(run=cmd_compare_suspensions,
                    interrupted="the GA runs in DIR/design_* are checkpointed: run it again to "
                                "resume them")

    from halftruck.records.sensitivity import (DEFAULT_OUTPUTS, METHODS,
                                               SENSITIVITY_REALIZATIONS)

    r = sub.add_parser("road-friendly", parents=[design],
                       help="EU road-friendly suspension test (Directive 96/53/EC Annex II)",
                       description="Run the Annex II test in simulation at full load "
                       "(preloaded mode): free oscillation of the body above the rear (driving) "
                       "axle after driving off an 80 mm step at 5 km/h, a pull-down to 1.5x the "
                       "axle load and release, and an 80 mm lift and drop, each with the "
                       "dampers fitted and removed. Writes DIR/road_friendly.json and "
                       "DIR/road_friendly.png and prints the verdict (exit status 0 either way).")
    flags.add_out(r)
    r.set_defaults(run=cmd_road_friendly)

    q = sub.add_parser("speeds", parents=[design],
                       help="a design on roads x speeds: damage, road stress, DLC, comfort",
                       description="Simulate the design on each road at each speed and write "
                       "DIR/speeds.json, DIR/speeds.csv, DIR/speeds.png and DIR/report.md "
                       "(road damage, fourth-power road-stress factor, DLC, ISO 2631-1 "
                       "weighted comfort against speed).")
    add_roads_and_speeds(q, "20:100:10")
    flags.add_record(q)
    q.add_argument("--duration", type=flags.positive("--duration"), default=None,
                   help="analysed time of every run after its lead-in [s], instead of a "
                        "common --length (default on the sine, bump or a profile: 500 m)")
    flags.add_realizations(q)
    flags.add_max_simulated(q)
    flags.add_out(q)
    q.set_defaults(run=cmd_speeds,
                   interrupted="a speed study keeps no checkpoint: run it again to start over")

    gs = sub.add_parser("sensitivity", parents=[design],
                        help="global sensitivity (Sobol, Morris) of road damage, DLC, comfort",
                        description="Sobol indices (first and total order, bootstrap 95 % "
                        "intervals, checked at N and 2N) and Morris elementary effects of the "
                        "outputs to the suspension, vehicle and road factors, over ranges from "
                        "--ranges or the documented defaults (springs and dampers x0.5..1.5, an "
                        "air axle's bellows, reservoir and pipe x0.8..1.2, "
                        "sprung mass and speed x0.75..1.25, tyre stiffness x0.7..1.3, ISO class "
                        "+-1). Writes DIR/sensitivity.json, DIR/sensitivity.png and "
                        "DIR/report.md.")
    gs.add_argument("--road", default="iso:C", metavar="ROAD",
                    help=f"road: {ROAD_SPEC_HELP} (default iso:C)")
    flags.add_speed(gs, help="design speed [km/h] (default: the parameter V, 50 km/h)")
    gs.add_argument("--ranges", type=flags.file_path("--ranges"), metavar="TOML",
                    help="[ranges] table of name = [low, high] (SI; iso_class as a real class "
                    "number 1-8): exactly these factors vary")
    gs.add_argument("--outputs", default=",".join(DEFAULT_OUTPUTS), metavar="LIST",
                    help="comma list of: " + ", ".join(OBJECTIVES)
                    + f" (default {','.join(DEFAULT_OUTPUTS)})")
    gs.add_argument("--method", default=",".join(METHODS), metavar="LIST",
                    help="sobol, morris or both (default sobol,morris)")
    gs.add_argument("--n", type=int, default=256,
                    help="Sobol base sample N, a power of 2: 2N(D+2) runs (default 256)")
    gs.add_argument("--trajectories", type=int, default=20, help="Morris trajectories (20)")
    gs.add_argument("--length", type=flags.positive("--length"), default=500.0,
                    help="every run's record lasts the time of this much road at the design "
                    "speed [m], after its lead-in (default 500: the noise share in the report "
                    "says what it leaves)")
    flags.add_record(gs, length=False)
    gs.add_argument("--seed", type=int, default=1, help="seed of the samples (1)")
    flags.add_realizations(gs, SENSITIVITY_REALIZATIONS, " every sample is simulated on (the "
                           "same seeds for all; the design itself on the default of speeds)")
    flags.add_max_simulated(gs)
    flags.add_out(gs)
    gs.set_defaults(run=cmd_sensitivity, interrupted="a sensitivity study keeps no "
                    "checkpoint: run it again to start over")


def cmd_road_friendly(args) -> int:
    from halftruck.reports.road_friendly import write_road_friendly
    from halftruck.standards.road_friendly import road_friendly_test
    from halftruck.storage.output_folder import OutputFolder

    if args.mode == "paper":
        raise UsageError("--mode paper: the Annex II test is defined at maximum load under "
                         "gravity, so it always runs in preloaded mode")
    params = design_params(args)
    refuse_study_sets(explicit_params(args), ROAD_FRIENDLY_SETS, "the Annex II test")
    flags.check_workers(args.workers)
    model = model_id(args.fmu)
    folder = OutputFolder(args.out, "road-friendly")
    folder.check()
    with simulations(args, most=6) as executor:
        result = road_friendly_test(executor, params, traces=True)
    result.model = model
    with folder:
        write_road_friendly(args.out, result)
    print(f"Directive 96/53/EC Annex II: {result.summary()} -> {args.out}")
    return 0


def cmd_speeds(args) -> int:
    from halftruck.model.road_spec import check_distinct, labelled, parse_roads, parse_speeds
    from halftruck.storage.output_folder import OutputFolder
    from halftruck.core.workload import check_workload

    params = design_params(args)
    roads, speeds = parse_roads(args.road), parse_speeds(args.speed)
    check_distinct(roads, params)
    refuse_contradictions(explicit_params(args), roads, args.speed, speeds)
    roads = labelled(roads, params)
    refuse_realizations_off_random_roads(args, [{**params, **r.params} for r in roads])
    k = realizations(args.realizations)
    # The flags are checked: only now the study's libraries (scipy, the FMU runner), about
    # 2 s of imports a refused command line skips.
    from halftruck.reports.speeds import write_speeds
    from halftruck.studies.speeds import run_speed_study, speed_plans, speeds_workload

    plans = speed_plans(params, roads, speeds, length=args.length, duration=args.duration,
                        lead_in=args.lead_in, realizations_per_point=k, twin=not args.plain)
    size = check_workload(speeds_workload(params, roads, speeds, plans, k), "this speed study",
                          args.max_simulated, "fewer speeds, roads or --realizations, or a "
                          "shorter --length or --duration")
    flags.check_workers(args.workers)
    folder = OutputFolder(args.out, "speeds")
    folder.check()
    model_id(args.fmu)
    log(f"speeds: {size.text()}")  # once every input is checked: the study starts
    with simulations(args) as executor:
        study = run_speed_study(executor, params, roads, speeds, length=args.length,
                                duration=args.duration, lead_in=args.lead_in,
                                realizations_per_point=k, log=log, plans=plans)
    with folder:
        write_speeds(args.out, study)
    from halftruck.reports.speeds import plan_warnings

    for line in plan_warnings(study):
        print(f"warning: {line}")
    failed = sum(p.indices is None for p in study.points)
    print(f"{len(study.points)} points ({failed} failed) in {study.wall_time_s:.1f} s -> "
          f"{args.out / 'report.md'}")
    return 0


def cmd_sensitivity(args) -> int:
    from halftruck.model.road_spec import parse_road
    from halftruck.optim.objectives import OBJECTIVES
    from halftruck.reports.sensitivity import write_sensitivity
    from halftruck.storage.output_folder import OutputFolder
    from halftruck.core.workload import check_workload
    from halftruck.studies.sensitivity import (METHODS, plan_sensitivity, run_sensitivity,
                                               sensitivity_workload)

    spec = parse_road(args.road)
    refuse_contradictions(explicit_params(args), [spec], speeds_kmh=args.speed)
    params = with_speed(design_params(args), args.speed)
    params.update(spec.params)
    outputs = flags.split(args.outputs, tuple(OBJECTIVES), "--outputs")
    methods = flags.split(args.method, METHODS, "--method")
    ranges, duration, lead_s = plan_sensitivity(params, spec, ranges_file=args.ranges,
                                                length=args.length, n=args.n,
                                                trajectories=args.trajectories, seed=args.seed,
                                                lead_in=args.lead_in)
    size = check_workload(sensitivity_workload(params, ranges, methods, args.n,
                                               args.trajectories, duration + lead_s,
                                               realizations(args.realizations)),
                          "this sensitivity study", args.max_simulated,
                          "a smaller --n, fewer --trajectories, factors or --realizations, or "
                          "a shorter --length")
    flags.check_workers(args.workers)
    model_id(args.fmu)
    folder = OutputFolder(args.out, "sensitivity")
    folder.check()
    log(f"sensitivity: {size.text()}")  # once every input is checked: the study starts
    with simulations(args) as executor:
        result = run_sensitivity(executor, params, ranges=ranges, outputs=outputs,
                                 methods=methods, n=args.n, trajectories=args.trajectories,
                                 duration=duration, seed=args.seed,
                                 realizations_per_sample=realizations(args.realizations),
                                 log=log, lead_s=lead_s)
    with folder:
        write_sensitivity(args.out, result)
    for out in outputs:
        print(f"{out}: {' > '.join(result.ranking[out])}")
    print(f"-> {args.out / 'report.md'}")
    return 0


def cmd_semiactive(args) -> int:
    from halftruck_phys.parameters import PARAM_BY_NAME, lag_problems

    from halftruck.cli.inputs import in_mode
    from halftruck.reports.semiactive import summary_text, write_semiactive
    from halftruck.storage.output_folder import OutputFolder
    from halftruck.studies.semiactive import SemiActiveSettings, semiactive

    from halftruck.optim.semiactive_problem import GAINS

    settings = flags.settings_from(args, SemiActiveSettings)
    sets = {**SEMIACTIVE_SETS,
            "damping": "it runs the passive (0) and the semi-active (2) dampers itself",
            **{n: "the GA optimises it" for n in GAINS},
            **{n: "it takes the exact passive optimum's (give --s, --road, --design-speed)"
               for n in ("k1", "k2", "k3", "k4", "c_sf", "c_sr")},
            **{n: "the semi-active dampers span the passive problem's damper bounds"
               for n in ("c_min", "c_max")}}
    explicit = refuse_study_sets(explicit_params(args), sets, "semiactive")
    # Its passive design is a linear steel one: an air spring's parameters would go unread.
    refuse_suspension_conflicts(explicit, ["linear"], "semiactive")
    base = in_mode(args.mode, explicit, explicit)
    # The controlled truck's own conditions (its base runs passive: in_mode cannot see them).
    step = base.get("solver_step", PARAM_BY_NAME["solver_step"].default)
    problems = lag_problems(base.get("damper_lag", PARAM_BY_NAME["damper_lag"].default), step)
    for ms in settings.lag_list():  # the lag curve's valves: the same rule, before any run
        problems += [f"--lags {ms:g} ms: {p}" for p in lag_problems(ms / 1000.0, step)]
    if problems:
        raise UsageError(problems[0])
    flags.check_workers(args.workers)
    model_id(args.fmu)
    folder = OutputFolder(args.out, "semiactive")
    folder.check()
    with folder:
        with simulations(args) as executor:
            result = semiactive(executor, settings, base, out_dir=args.out, log=log)
        write_semiactive(args.out, result)
    print(summary_text(result, args.out))
    return 0


def cmd_compare_suspensions(args) -> int:
    from halftruck.model.road_spec import check_distinct, labelled, parse_roads, parse_speeds
    from halftruck.reports.comparison import write_comparison
    from halftruck.storage.output_folder import OutputFolder
    from halftruck.studies.compare import (DEFAULT_S, KINDS, check_plans, compare_suspensions,
                                           design_from_result, find_design)

    if getattr(args, "load", None) is not None:
        raise UsageError("--load: the comparison runs both loads (laden and unladen)")
    explicit = refuse_study_sets(explicit_params(args), COMPARE_SETS, "the comparison")
    base = {**explicit, "gravity": True}
    roads, speeds = parse_roads(args.road), parse_speeds(args.speed)
    check_distinct(roads, base)
    roads = labelled(roads, base)
    given = {}
    for item in args.design:
        kind, sep, path = item.partition("=")
        if not sep or kind not in KINDS or not path:
            raise UsageError(f"--design {item!r} must be KIND=RESULT with KIND one of "
                             f"{', '.join(KINDS)}")
        if kind in given:
            raise UsageError(f"--design {kind} is given twice")
        given[kind] = design_from_result(kind, flags.file_path("--design")(path), base)
    s = DEFAULT_S if args.s is None else args.s
    if args.s is not None and all(k in given for k in ("linear", "nonlinear")):
        raise UsageError("--s limits the steel designs optimised here, and both come from "
                         "--design: drop it")
    k = realizations(args.realizations)
    if given:
        check_plans(base, given, roads, speeds, k)
    flags.check_workers(args.workers)
    folder = OutputFolder(args.out, "compare-suspensions")
    folder.check()
    model_id(args.fmu)
    with folder, simulations(args) as executor:
        found = {kind: find_design(kind, executor, base, s, out_dir=args.out, log=log)
                 for kind in KINDS if kind not in given}
        check_plans(base, found, roads, speeds, k)  # the given ones were checked above
        designs = {kind: given.get(kind) or found[kind] for kind in KINDS}
        cmp = compare_suspensions(executor, designs, base, roads, speeds, k, log=log)
        write_comparison(args.out, cmp)
    print(f"compared {', '.join(designs)} on {len(roads)} roads x {len(speeds)} speeds, "
          f"laden and unladen, in {cmp.wall_time_s:.0f} s -> {args.out / 'report.md'}")
    return 0
