"""``hosm sweep SCENARIO``: grids and Monte Carlo draws over a scenario, run offline.

Every run is the scenario of :func:`hosm_ros.offline.simulate` with its ``--set``s; the
specification is parsed, drawn and checked against the schemas before any run
(:mod:`hosm_ros.sweep.spec`), the runs go in chunks to local processes or a Dask cluster
(:mod:`hosm_ros.sweep.runner`), and the figures of merit of every run go to one table
(:mod:`hosm_ros.sweep.table`) and a figure (:mod:`hosm_ros.sweep.figures`). The worst-case
table is printed, and where the table and figure went.

Exit codes: 0 done (whether or not the runs converged: the table says); 1 a bad
specification, scenario, scheduler or file; 2 a usage error.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hosm_ros.cli.errors import CliError, fail
from hosm_ros.cli.launch import scenario_completer

VERB = 'sweep'

EPILOG = """\
specification (TARGET is NODE:PARAM, or NODE:PARAM[i] for entry i of a vector such as
initial_state or reference; NODE may be "plant" or "controller" for the scenario's nodes):
  --grid TARGET=LO:HI:N      N values from LO to HI (both included); TARGET=V1,V2,... a list
                             (numbers or names: plant:integrator=rk4,euler)
  --grid TARGET,TARGET=...   one axis for several targets (motor_plant:dt,controller:dt=...)
  --vary TARGET=uniform:LO:HI | normal:MEAN:STD | loguniform:LO:HI, with -n N and --seed S;
                             an integer (the noise seed) draws with integers:LO:HI
  P% is the scenario's value changed by P percent (-20% is 0.8 times it); a STD of P% is
  P/100 of it. Grids and draws combine: every grid point gets the same N draws.
  Any parameter of the plant's model, disturbances, simulation settings, initial state and
  duration, and of the controller's law, channels and dt varies; runs that differ in dt, an
  integrator, a choice or an integer other than the seed are batched apart. A supervised
  scenario (motor_switching) runs one run at a time, as its lockstep run over ROS; its
  targets name its nodes (khan:lam, pid:kp, supervisor:schedule_times[0], supervisor:envelope).

a run alone: every row's "set" column holds its --set arguments at full precision:
  hosm launch SCENARIO <set>       (over ROS; or offline.simulate with those overrides)

beyond one machine (Dask): start a scheduler and workers where hosm_ros is installed,
  dask scheduler                   (prints tcp://HOST:8786)
  dask worker tcp://HOST:8786 --nworkers 2 --nthreads 1
  hosm sweep SCENARIO ... --scheduler tcp://HOST:8786

examples:
  hosm sweep motor_position --grid controller:lam=0.25:0.6:15 --grid controller:k=0.2:1.0:9 --figure map.png
  hosm sweep motor_position --vary plant:b3=uniform:-20%:+20% --vary plant:load_torque=normal:0:5 -n 1000 --seed 1
"""


def add_parser(verbs: argparse._SubParsersAction) -> None:
    p = verbs.add_parser(VERB, help='grids and Monte Carlo runs of a scenario offline, a table of their figures',
                         description='Run a scenario offline over a grid of parameter values and/or Monte Carlo '
                                     'draws; write the figures of merit of every run to one table.',
                         epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    arg = p.add_argument('scenario', help='scenario name (hosm launch --list) or path of a scenario file')
    arg.completer = scenario_completer
    p.add_argument('--grid', action='append', default=[], metavar='TARGET=LO:HI:N',
                   help='a grid axis: N values from LO to HI, or V1,V2,... (repeatable)')
    p.add_argument('--vary', action='append', default=[], metavar='TARGET=LAW:A:B',
                   help='a Monte Carlo parameter: uniform:LO:HI, normal:MEAN:STD, loguniform:LO:HI (repeatable)')
    p.add_argument('-n', type=int, dest='draws', metavar='N', help='Monte Carlo draws (with --vary)')
    p.add_argument('--seed', type=int, default=0, help='seed of the draws (default 0)')
    p.add_argument('--set', action='append', default=[], metavar='NODE:NAME=VALUE',
                   help='a fixed parameter override, as hosm launch --set (repeatable)')
    p.add_argument('--duration', type=float, help='sim time of each run (default: the scenario\'s)')
    p.add_argument('--out', type=Path, metavar='FILE', help='the table: .parquet (default SCENARIO_sweep.parquet) '
                   'or .csv')
    p.add_argument('--figure', type=Path, metavar='FILE', help='the map (2-D grid), curve (1-D) or histograms '
                   '(Monte Carlo), e.g. map.png')
    p.add_argument('--metric', metavar='NAME', help='the figure of merit of the map or curve: iae (the first '
                   'channel\'s), h2.settling_time, stopping_distance, ... (default: the first channel\'s iae)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='run the chunks on an existing Dask cluster, '
                   'e.g. tcp://HOST:8786 (default: local processes)')
    p.add_argument('--workers', type=int, metavar='N', help='local worker processes (default: the cores)')
    p.add_argument('--chunk', type=int, metavar='N', help='runs per chunk (one batch; default 500)')
    p.set_defaults(func=main)


def _scenario(name: str):
    from hosm_ros import offline
    from hosm_ros import scenario as scenario_mod
    from hosm_ros.cli.launch import find_scenario
    folder = offline.params_dir()
    try:
        path = find_scenario(name, folder)
        return scenario_mod.load(path, folder), path
    except CliError as exc:
        fail(VERB, exc.message)
    except scenario_mod.ScenarioError as exc:
        fail(VERB, str(exc))


def _worker_name(name: str, path: Path) -> str:
    """How the workers find the scenario: a suite scenario by name (a cluster's workers have
    their own installed copy), a scenario file by its absolute path."""
    looks_like_path = Path(name).suffix in ('.yaml', '.yml') or len(Path(name).parts) > 1
    return str(path.resolve()) if looks_like_path else name


def _check_numbers(args: argparse.Namespace) -> None:
    for option, value in (('--workers', args.workers), ('--chunk', args.chunk)):
        if value is not None and value < 1:
            fail(VERB, f'{option} must be at least 1, not {value}')


def _check_scheduler(address: str | None) -> None:
    """Refuse a scheduler address Dask cannot use, or a missing Dask, before any run."""
    if address is None:
        return
    try:
        from distributed.comm import registry
        from distributed.comm.addressing import parse_address
    except ImportError:
        fail(VERB, '--scheduler needs dask.distributed: pip install dask distributed (see requirements.txt)')
    try:
        scheme, location = parse_address(address)
        registry.get_backend(scheme)
    except ValueError as exc:
        fail(VERB, f'--scheduler {address}: {exc}')
    if not location:
        fail(VERB, f'--scheduler {address}: no host, e.g. tcp://HOST:8786')


def main(args: argparse.Namespace) -> int:
    from hosm_ros.cli.progress import Progress
    from hosm_ros.scenario import ScenarioError
    from plant_sim.model import ModelError
    from plant_sim.schema import SchemaError
    from hosm_ros.sweep import figures, figures_of_merit, runner, spec, table
    _check_numbers(args)
    _check_scheduler(args.scheduler)
    scn, path = _scenario(args.scenario)
    out = args.out or Path(f'{scn.name}_sweep.parquet')
    try:
        table.check_path(out)
        if args.figure is not None and args.figure.suffix.lower() not in ('.png', '.svg', '.pdf'):
            fail(VERB, f'--figure {args.figure}: a figure is .png, .svg or .pdf')
        plan = spec.plan(scn, args.grid, args.vary, args.set, args.draws, args.seed, args.duration)
        known = [f'{name}.{f}' for name in plan.tracked for f in figures_of_merit.CHANNEL_FIGURES]
        known += ['stopping_distance', 'stopping_time'] * (figures_of_merit.DISTANCE_STATE in plan.state_names)
        column = figures.metric_column(args.metric, plan.tracked, known)
    except (spec.SpecError, table.TableError, figures.FigureError) as exc:
        fail(VERB, str(exc))
    pieces = len(runner.chunks(plan, scn.name, None, args.chunk or runner.CHUNK))
    where = f'the Dask cluster at {args.scheduler}' if args.scheduler else \
        f'{min(args.workers or runner.default_workers(), pieces)} local process(es)'
    alone = '' if plan.batched else ' (a supervised scenario: one simulate a run, not batched)'
    print(f'hosm sweep {scn.name}: {len(plan.runs)} runs on {where}{alone}', flush=True)
    transfer = runner.Transfer()
    start = time.perf_counter()
    with Progress(f'sweep {scn.name}', unit='run') as progress:
        try:
            rows = runner.run(plan, _worker_name(args.scenario, path), chunk=args.chunk or runner.CHUNK,
                              workers=args.workers, scheduler=args.scheduler, progress=progress, transfer=transfer)
        except OSError as exc:
            if args.scheduler is None:
                raise
            fail(VERB, f'cannot reach the Dask scheduler {args.scheduler}: {exc}')
        except (ScenarioError, SchemaError, ModelError) as exc:   # what a batch refuses that the checks missed
            fail(VERB, f'the runs failed: {exc}')
    elapsed = time.perf_counter() - start
    options = {'grid': args.grid, 'vary': args.vary, 'set': args.set, 'duration': args.duration}
    written = table.write(table.to_arrow(plan, rows, options), out)
    print(table.format_worst(rows, plan.tracked))
    print(f'{len(rows)} runs in {elapsed:.1f} s ({elapsed / max(1, len(rows)) * 1e3:.0f} ms a run); table: {written}')
    if args.scheduler:
        print(f'transfer: {transfer.describe()}')
    if args.figure is not None:
        print(f'figure: {figures.sweep_figure(plan, rows, plan.tracked, column, args.figure)}')
    return 0
