"""Optimisation commands: ``optimize``, ``sweep``, ``verify``, ``pareto``, ``verify-front``."""

from __future__ import annotations

from halftruck.cli import flags
from halftruck.cli.inputs import (check_optimisation_size, finished_or_run, in_mode, log,
                                  model_id, point_problem, realizations,
                                  refuse_realizations_off_random_roads, require_fmu,
                                  simulations, study_params, with_speed)
from halftruck.core.errors import UsageError
from halftruck.model.road_spec import ROAD_SPEC_HELP

RESUME = "every finished simulation is checkpointed: run the same command again to resume"
RESTART = "verification keeps no checkpoint: run it again to start over"


def register(sub) -> None:
    from halftruck.model.realizations import OPTIMIZE_REALIZATIONS
    from halftruck.optim.ga import OPERATORS, GASettings
    from halftruck.optim.nsga import ALGORITHMS, ParetoSettings
    from halftruck.optim.objectives import OBJECTIVES
    from halftruck.optim.problem import POINT_SUSPENSIONS

    ga_flags = flags.parent()
    flags.add_settings_flags(ga_flags.add_argument_group(
        "GA settings (defaults: the study's Table 2)"), GASettings,
        {"operators": sorted(OPERATORS)})
    problem_flags = flags.parent()
    g = problem_flags.add_argument_group("problem and simulations")
    flags.add_executor(g)
    g.add_argument("--bounds", type=flags.file_path("--bounds"), metavar="TOML",
                   help="bounds overrides: [linear]/[nonlinear]/[air] tables of name = "
                        "[low, high] (SI)")
    flags.add_params(g, help="fixed FMU parameters (vehicle, mode) as for simulate", pairs=False)
    flags.add_speed(g)
    flags.add_record(g)
    flags.add_realizations(g, OPTIMIZE_REALIZATIONS, " every design is simulated on (the same "
                           "seeds for all: common random numbers; the optimum is then judged "
                           "on fresh ones)", own_twin=True)
    g.add_argument("--road-friendly", action="store_true",
                   help="add Directive 96/53/EC Annex II's conditions (body frequency <= 2 Hz, "
                   "damping > 20 %%, dampers removed <= 50 %% of it) as constraints, from the "
                   "model linearised about its static equilibrium")

    point_flags = flags.parent()  # one problem: suspension, road, static limit
    point_flags.add_argument("--suspension", required=True, choices=list(POINT_SUSPENSIONS),
                             help="linear or nonlinear steel springs (k1..k4), or levelled air "
                                  "springs (air: area, volume, reservoir and pipe per axle, "
                                  "the dampers; Annex II's conditions always on)")
    point_flags.add_argument("--road", required=True, metavar="ROAD",
                             help=f"road: {ROAD_SPEC_HELP}")
    point_flags.add_argument("--s", type=flags.finite("--s"),
                             help="allowed static deflection [m], > 0 (steel springs: "
                                  "required; air springs, levelled, have none: optional, it "
                                  "then limits their equivalent static deflection W / "
                                  "k_static)")
    flags.add_mode(point_flags)

    o = sub.add_parser("optimize", parents=[point_flags, ga_flags, problem_flags],
                       help="GA road-damage optimisation",
                       description="Minimise the FMU's road damage over the suspension for one "
                       "road and static-deflection limit s (levelled air springs take none: "
                       "their pressure, travel and Annex II bound them). Writes DIR/result.json "
                       "and "
                       "DIR/convergence.png; checkpoints at most every 2 s and at a stop, and "
                       "resumes when the same command is run again.")
    flags.add_out(o)
    o.set_defaults(run=cmd_optimize, interrupted=RESUME)

    w = sub.add_parser("sweep", parents=[ga_flags, problem_flags],
                       help="optimise a grid of s (study tables)",
                       description="Optimise every suspension x road x s point (default: the "
                       "study's grid) and write DIR/sweep.json, tables, Figs. 4/8 and "
                       "DIR/report.md. Finished points are never recomputed.")
    w.add_argument("--suspension", default="linear,nonlinear", help="comma list")
    w.add_argument("--road", default="sine,bump",
                   help=f"comma list of roads: {ROAD_SPEC_HELP} (default sine,bump)")
    w.add_argument("--s", default="0.05:0.23:0.02", help="START:STOP:STEP or comma list [m]")
    flags.add_mode(w, both=True)
    flags.add_out(w)
    w.set_defaults(run=cmd_sweep, interrupted="finished points and every finished simulation "
                   "of the current one are kept: run the same command again to resume")

    de_flags = flags.parent()
    de = de_flags.add_argument_group("differential evolution")
    flags.add_executor(de)
    de.add_argument("--seed", type=int, default=1, help="seed of the DE, in [0, 2^32) (1)")
    de.add_argument("--popsize", type=int, default=15, help="DE population per variable (15)")
    de.add_argument("--maxiter", type=int, default=60, help="DE generations (60)")
    f = sub.add_parser("verify", parents=[de_flags],
                       help="gap of a finished sweep to differential evolution",
                       description="For each point of a finished sweep in DIR, run scipy's "
                       "differential_evolution on the same problem with a larger budget and "
                       "add the GA's gap to the tables and report.")
    f.add_argument("dir", type=flags.folder_path("DIR"), metavar="DIR")
    f.set_defaults(run=cmd_verify, interrupted=RESTART)

    pareto_flags = flags.parent()
    flags.add_settings_flags(pareto_flags.add_argument_group("front settings"), ParetoSettings,
                             {"algorithm": list(ALGORITHMS)})
    pf = sub.add_parser("pareto", parents=[point_flags, pareto_flags, problem_flags],
                        help="Pareto front of 2-3 objectives (NSGA-II/III)",
                        description="Constrained multi-objective optimisation of the "
                        "suspension (same constraints as optimize) with pymoo's NSGA-II (2 "
                        "objectives) or NSGA-III (3). Writes DIR/front.json, DIR/front.csv, "
                        "pairwise front plots, DIR/hypervolume.png and DIR/report.md (knee "
                        "design, the single-objective road-damage optimum of the same problem "
                        "from DIR/single_objective, trade-offs in numbers, Annex II verdicts); "
                        "checkpoints at most every 2 s and at a stop, and resumes when the same "
                        "command is run again.")
    pf.add_argument("--objectives", default="road_damage,ride_rms_w", metavar="LIST",
                    help="2 or 3 of: " + ", ".join(OBJECTIVES)
                    + " (default road_damage,ride_rms_w)")
    flags.add_out(pf)
    pf.set_defaults(run=cmd_pareto, interrupted=RESUME)

    vf = sub.add_parser("verify-front", parents=[de_flags],
                        help="check a front by the epsilon-constraint method",
                        description="At several levels along the front in DIR, minimise its "
                        "first objective with differential evolution (+ COBYLA) with the other "
                        "objectives bounded by a front design's values; every point found must "
                        "lie within 1 %% of the front. Writes DIR/verify_front.json and a "
                        "section of DIR/report.md. Exit status 1 when the front fails.")
    vf.add_argument("dir", type=flags.folder_path("DIR"), metavar="DIR")
    vf.add_argument("--levels", type=int, default=8, help="levels along the front, 5-10 (8)")
    vf.set_defaults(run=cmd_verify_front, interrupted=RESTART)


def cmd_optimize(args) -> int:
    from halftruck.optim.ga import GASettings
    from halftruck.reports.optimization import summary_line
    from halftruck.studies.optimize import optimize, run_folder

    settings = flags.settings_from(args, GASettings)
    problem = point_problem(args)
    check_optimisation_size([problem], settings.population, settings.generations,
                            settings.refine_evaluations if settings.refine else 0,
                            "this optimisation")
    result = finished_or_run(run_folder(args.out, problem, settings, model_id(args.fmu)), args,
                             lambda ex: optimize(problem, ex, settings, out_dir=args.out, log=log))
    print(summary_line(result, args.out / "result.json"))
    return 0


def cmd_sweep(args) -> int:
    from halftruck.core.modes import MODES, mode_of
    from halftruck.model.road_spec import parse_roads
    from halftruck.optim.bounds import read_bounds
    from halftruck.optim.ga import GASettings
    from halftruck.optim.problem import SUSPENSIONS
    from halftruck.studies.sweep import check_sweep_folder, parse_s_grid, run_sweep, sweep_problems

    settings = flags.settings_from(args, GASettings)
    suspensions = flags.split(args.suspension, SUSPENSIONS, "--suspension")
    roads = [r.text for r in parse_roads(args.road)]
    s_values = parse_s_grid(args.s)
    explicit = study_params(args, suspensions)
    params = with_speed(explicit, args.speed)
    bounds = read_bounds(args.bounds) if args.bounds else {}
    if args.mode is None:  # both, unless --params fixes gravity
        modes = (mode_of(explicit),) if "gravity" in explicit else MODES
    else:
        modes = MODES if args.mode == "both" else (args.mode,)
    problems = [p for mode in modes for p in sweep_problems(
        suspensions, roads, s_values, bounds, in_mode(mode, params, explicit),
        args.road_friendly, realizations(args.realizations), lead_in=args.lead_in,
        length=args.length, twin=not args.plain)]
    refuse_realizations_off_random_roads(args, [p.base_params for p in problems])
    check_optimisation_size(problems, settings.population, settings.generations,
                            settings.refine_evaluations if settings.refine else 0,
                            "this sweep")
    check_sweep_folder(args.out, problems, settings, model_id(args.fmu))
    with simulations(args) as executor:
        run_sweep(args.out, executor, problems, settings, log=log)
    print(f"sweep done: {args.out / 'report.md'}")
    return 0


def cmd_verify(args) -> int:
    from halftruck.storage.files import check_output_dir
    from halftruck.studies.verify import check_de, load_sweep, verify_sweep

    check_de(args.seed, args.popsize, args.maxiter)
    flags.check_workers(args.workers)
    load_sweep(args.dir)
    check_output_dir(args.dir, "DIR")
    require_fmu(args.fmu)
    with simulations(args) as executor:
        verify_sweep(args.dir, executor, log=log, seed=args.seed, popsize=args.popsize,
                     maxiter=args.maxiter)
    print(f"verified: {args.dir / 'report.md'}")
    return 0


def cmd_pareto(args) -> int:
    from halftruck.optim.nsga import ParetoSettings
    from halftruck.optim.pareto_problem import ParetoProblem
    from halftruck.studies.pareto import front_folder, pareto_front

    settings = flags.settings_from(args, ParetoSettings)
    base = point_problem(args)
    check_optimisation_size([base], settings.population, settings.generations, 0,
                            "this front")
    problem = ParetoProblem(base, args.objectives)
    why = base.static_infeasibility()
    if why is not None:  # before the output folder is made: nothing is written
        raise UsageError(f"--s {args.s:g}: {why}" if args.s is not None else why)
    result = finished_or_run(front_folder(args.out, problem, settings, model_id(args.fmu)), args,
                             lambda ex: pareto_front(problem, ex, settings, out_dir=args.out,
                                                     log=log))
    knee = ""
    if result.knee is not None:
        values = result.front[result.knee].objectives
        knee = "; knee " + ", ".join(f"{k} {v:.4g}" for k, v in values.items())
    print(f"{result.message}{knee} -> {args.out / 'report.md'}")
    return 0


def cmd_verify_front(args) -> int:
    from halftruck.storage.files import check_output_dir
    from halftruck.studies.front_verify import check_levels, load_front, verify_front
    from halftruck.studies.verify import check_de

    check_de(args.seed, args.popsize, args.maxiter)
    flags.check_workers(args.workers)
    check_levels(args.levels)
    load_front(args.dir)
    check_output_dir(args.dir, "DIR")
    require_fmu(args.fmu)
    with simulations(args) as executor:
        out = verify_front(args.dir, executor, levels=args.levels, seed=args.seed,
                           popsize=args.popsize, maxiter=args.maxiter, log=log)
    largest = out["largest_epsilon_pct"]
    print(f"{'PASS' if out['passed'] else 'FAIL'}: largest epsilon to the front "
          + (f"{largest:+.3f} %" if largest is not None else "n/a")
          + f" (tolerance {out['tolerance_pct']:g} %) -> {args.dir / 'report.md'}")
    return 0 if out["passed"] else 1
