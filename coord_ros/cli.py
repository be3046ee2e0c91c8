"""The ``coord`` command line: ``check``, ``sim``, ``plot``, ``bringup``, ``robot``, ``run``,
``params``, ``sweep``.

Exit codes (README: the table): 0 success (``check``: feasible), 1 infeasible (``check``), a
run with non-optimal steps, a missed goal or a deadlock (``sim``) or a node that died
(``bringup``), 2 bad input (a clear message, no traceback; output paths are checked before any
work), 130 stopped by SIGINT and 143 by SIGTERM, a terminal's or sent to this process alone
(what was done written, marked interrupted: :mod:`coord_ros.stopping`), 141 a closed output
pipe (quietly).
"""
import argparse
import json
from pathlib import Path
import signal
import sys

import numpy as np

from coord_ros import __version__
from coord_ros.core.errors import CoordError
from coord_ros.core.recording import ALL_ROWS_MAX, ROW_MODES
from coord_ros.nodes.kinds import EXECUTORS
from coord_ros.stopping import Stopping

EXIT_OK, EXIT_INFEASIBLE, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


#: What every SCENARIO argument takes (paths.load: a file, a shipped name or package path).
SCENARIO_HELP = ('scenario YAML file, or a shipped scenario by name (e.g. swap_twenty, '
                 'three_unicycles_leader_follower) or package path (config/scenarios/...)')


def _parser():
    parser = argparse.ArgumentParser(
        prog='coord', description='Feasibility and coordination of mobile vehicles under '
        'mixed equality and inequality constraints.')
    parser.add_argument('--version', action='version', version=f'coord_ros {__version__}')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    p = sub.add_parser('check', help='decide feasibility at the initial state')
    p.add_argument('scenario', help=SCENARIO_HELP)
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.add_argument('--method', choices=('exact', 'algorithm1'), default='exact',
                   help="'exact' LP over the whole null space (default) or the paper's "
                   'Algorithm 1')
    p.add_argument('--time', type=float, default=0.0, help='time t [s] (default 0)')
    p.add_argument('--active-tol', type=float, default=None,
                   help='active-set tolerance (default 1e-6)')
    p.add_argument('--no-limits', action='store_true',
                   help="the paper's test alone: ignore the vehicles' input limits (default: "
                   'decide within them and say when only they forbid a motion)')

    p = sub.add_parser('sim', help='run the offline simulator')
    p.add_argument('scenario', help=SCENARIO_HELP)
    p.add_argument('--out', required=True, help='run directory to write (a new one, or '
                   'with --overwrite)')
    p.add_argument('--overwrite', action='store_true',
                   help='replace what an existing --out folder holds')
    p.add_argument('--duration', type=float, default=None, help='override duration [s]')
    p.add_argument('--dt', type=float, default=None, help='override the period dt [s]')
    p.add_argument('--mode', choices=('barrier', 'nagumo'), default=None,
                   help='override the inequality mode')
    p.add_argument('--solver', default=None, help='override the QP solver (by name)')
    p.add_argument('--distributed', action='store_true',
                   help='run the distributed filter: every vehicle its own QP (undirected '
                        'tasks of inequalities; README: Large fleets)')
    p.add_argument('--commands', default=None, metavar='CSV|BAG',
                   help='replay recorded planner commands into the vehicles with nominal: '
                   'topic (a CSV t,vehicle,linear_x,linear_y,angular_z, t from the start, or '
                   "a bag's nominal_cmd_vel topics): what the filter would have made of them")
    p.add_argument('--command-timeout', type=float, default=0.5, metavar='S',
                   help='a command older than this [s] counts as zero, as nominal_timeout '
                   'on ROS (default 0.5)')
    p.add_argument('--record-rows', default='auto', choices=ROW_MODES,
                   help="how the constraint rows are recorded: 'all' every row at every "
                   "step; 'families' each pair family (between: all) as its closest pair, "
                   "largest violation and active rows per step and each pair's closest "
                   "approach over the run, the other rows in full; 'none' no row per step "
                   "(the summary still covers every step); 'auto' (default): 'all' up to "
                   f'{ALL_ROWS_MAX} rows, else families (README: Recording a fleet)')
    p.add_argument('--record-every', type=int, default=1, metavar='K',
                   help='record every K-th step and the last (default 1); the summary still '
                   'covers every step')
    p.add_argument('--format', default='auto', choices=('auto', 'csv', 'npz'),
                   help="timeseries.csv or timeseries.npz (numpy's binary columns, read by "
                   "coord plot and coord_ros.timeseries.read_run); 'auto' "
                   '(default): the CSV when every row is recorded')
    p.add_argument('--summary-pairs', action='store_true',
                   help='summary.json gets an entry per pair of each pair family besides the '
                   "family's own (default: only when every row is recorded)")
    p.add_argument('--no-progress', action='store_true', help='no progress bar')

    p = sub.add_parser('bringup', help='start the scenario as a ROS 2 graph on this host: '
                       'every robot (coord robot) and the operator (coord run) in one command')
    p.add_argument('scenario', help=SCENARIO_HELP)
    _operator_arguments(p)
    p.add_argument('--composed', action='store_true',
                   help='all nodes in this process, one executor (see --executor)')
    p.add_argument('--drop', type=float, default=0.0, metavar='P',
                   help='fault injection: drop this fraction of leader states at each follower')
    p.add_argument('--delay', type=float, default=0.0, metavar='S',
                   help='fault injection: delay leader states by S seconds')
    p.add_argument('--jitter', type=float, default=0.0, metavar='S',
                   help='fault injection: extra random delay up to S seconds')
    p.add_argument('--executor', choices=EXECUTORS, default=EXECUTORS[0],
                   help='executor of every node process, of --composed and of this process: '
                   "lean (coord_ros's), or rclpy's single, events (experimental) or multi")
    p.add_argument('--startup-timeout', type=float, default=None, metavar='S',
                   help='seconds for every node to come up, configure and match (default 30, '
                   'plus 2 a robot process: a node process takes about 0.5 s of CPU to start)')

    p = sub.add_parser('robot', help="start one robot's nodes (on its own computer), waiting "
                       'for coord run to start the task')
    p.add_argument('robot', metavar='ID', help='the vehicle id of this robot in the scenario')
    p.add_argument('scenario', help=SCENARIO_HELP)
    p.add_argument('--namespace', default='', metavar='NS', help="the run's namespace (as "
                   "coord run's --namespace)")
    _network_arguments(p)
    p.add_argument('--distributed', action='store_true',
                   help='an undirected task: this robot runs its own controller node (the '
                   "scenario's controller.distributed does the same)")
    p.add_argument('--listen-radius', type=float, default=0.0, metavar='M',
                   help='distributed, or a tree with pairs off its edges: hear only the '
                   'partners that can come within M metres (default 0: every partner)')
    p.add_argument('--rate', type=float, default=None, help='node rate [Hz] (default 1/dt)')
    p.add_argument('--executor', choices=EXECUTORS, default=EXECUTORS[0],
                   help="executor of the robot's nodes: lean (coord_ros's), or rclpy's single, "
                   'events (experimental) or multi')
    g = p.add_argument_group('a real base (instead of the simulated vehicle)')
    g.add_argument('--base', action='store_true',
                   help="drive this robot's own base: its odometry in, cmd_vel out "
                   '(base_adapter, in the place of the simulated vehicle; runs free only)')
    g.add_argument('--base-odom', default='/odom', metavar='TOPIC',
                   help="the base driver's nav_msgs/Odometry topic (default /odom)")
    g.add_argument('--base-cmd-vel', default='/cmd_vel', metavar='TOPIC',
                   help="the base driver's command topic (default /cmd_vel)")
    g.add_argument('--base-twist', action='store_true',
                   help='command the base with a plain geometry_msgs/Twist (default '
                   "TwistStamped, Jazzy's convention)")
    g.add_argument('--odom-origin', default='', metavar='X,Y,HEADING',
                   help="the map pose of the base's odometry frame (default: the robot "
                   'stands at its initial state when it starts)')

    p = sub.add_parser('run', help="the operator's side: start, watch, record and stop a task "
                       'on robots started with coord robot')
    p.add_argument('scenario', help=SCENARIO_HELP)
    _operator_arguments(p)
    p.add_argument('--executor', choices=EXECUTORS, default=EXECUTORS[0],
                   help="executor of this process's nodes (the monitor, an undirected task's "
                   'coordinator, the supervisor)')
    p.add_argument('--startup-timeout', type=float, default=60.0, metavar='S',
                   help='seconds for every robot to be on the graph, configure and match '
                   '(default 60); who is missing is said every 5 s')

    p = sub.add_parser('discovery-server', help="run Fast DDS's discovery server (for "
                       '--discovery server:HOST:PORT) until Ctrl-C')
    p.add_argument('--listen', default='0.0.0.0', metavar='ADDR',
                   help='the address to listen on (default: every interface)')
    p.add_argument('--port', type=int, default=11811, help='UDP port (default 11811)')

    p = sub.add_parser('sweep', help='simulate sampled initial states in parallel')
    p.add_argument('scenario', help=SCENARIO_HELP)
    p.add_argument('--samples', type=int, required=True, help='number of samples')
    p.add_argument('--vary', action='append', required=True, metavar='VEHICLE.STATE=LOW:HIGH',
                   help='an initial-state entry to sample uniformly (repeatable)')
    p.add_argument('--jobs', type=int, default=1, help='worker processes (default 1)')
    p.add_argument('--out', required=True, help='directory for sweep.csv and the plot (a new '
                   'one, or with --overwrite)')
    p.add_argument('--overwrite', action='store_true',
                   help='replace what an existing --out folder holds')
    p.add_argument('--duration', type=float, default=None, help='simulated seconds per sample')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--dask', default=None, metavar='ADDRESS',
                   help='run on the Dask cluster with this scheduler address')
    p.add_argument('--no-progress', action='store_true')

    p = sub.add_parser('params', help='write a ros__parameters file for running nodes by hand')
    p.add_argument('scenario', help=SCENARIO_HELP)
    p.add_argument('--out', required=True, help='parameter file to write (a new one, or with '
                   '--overwrite)')
    p.add_argument('--overwrite', action='store_true', help='replace an existing --out file')
    p.add_argument('--lockstep', action='store_true')

    p = sub.add_parser('plot', help='draw the figures of a run directory or a rosbag2 bag')
    p.add_argument('run', help='run directory written by coord sim, or a bag folder')
    p.add_argument('--out', required=True, help='directory for the PNG figures (a new one, '
                   'or with --overwrite, which removes its earlier figures)')
    p.add_argument('--overwrite', action='store_true',
                   help='replace the figures an existing --out folder holds')
    p.add_argument('--scenario', default=None, help='scenario (a file or a shipped name) of a '
                   'bag recorded by ros2 bag record (bags of coord bringup --record and the '
                   "launch file's record:= carry theirs)")
    p.add_argument('--animate', action='store_true',
                   help='also write the run as an animation: animation.mp4 where ffmpeg is '
                   'installed, else animation.gif (the vehicles coloured by model in discs of '
                   'half their separation, with the obstacles)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def _network_arguments(p):
    from coord_ros.orchestration.processes import DISCOVERY_HELP
    p.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID for every node')
    p.add_argument('--discovery', default='localhost', metavar='HOW', help=DISCOVERY_HELP)
    p.add_argument('--network', action='store_const', const='subnet', dest='discovery',
                   help='the same as --discovery subnet')


def _operator_arguments(p):
    """The arguments of whoever starts a run (``coord run``, ``coord bringup``): its mode,
    length, recording and the controllers' choices, which the robots follow."""
    p.add_argument('--duration', type=float, default=None, help='run length [s] (default: '
                   "the scenario's); in lock-step, simulated seconds")
    p.add_argument('--record', default=None, metavar='DIR',
                   help='record every coord topic into a rosbag2 bag (MCAP) at DIR')
    p.add_argument('--summary', default=None, metavar='FILE',
                   help='write the run summary as JSON to FILE: every constraint row, the '
                   "followers' status counts, goals, problems (default with --record: "
                   'DIR/summary.json); an existing FILE only with --overwrite')
    p.add_argument('--overwrite', action='store_true', help='replace an existing --summary '
                   'file (a --record bag always takes a new folder)')
    p.add_argument('--lockstep', action='store_true', help='deterministic: a /clock that '
                   'advances only when every vehicle and follower has reported')
    _network_arguments(p)
    p.add_argument('--namespace', default='', metavar='NS',
                   help='put every node and topic of the run under NS (two runs in one domain '
                   'do not see each other)')
    p.add_argument('--distributed', action='store_true',
                   help='no coordinator: every vehicle its own controller node (the '
                   "scenario's controller.distributed does the same; README: Large fleets)")
    p.add_argument('--listen-radius', type=float, default=0.0, metavar='M',
                   help='distributed, or a tree with pairs off its edges: each controller '
                   'needs only the partners that can come within M metres (at least its '
                   "rows' reach; default 0: every partner)")
    p.add_argument('--rate', type=float, default=None, help='node rate [Hz] (default 1/dt)')
    p.add_argument('--commands', default=None, metavar='CSV|BAG',
                   help='with --lockstep: play recorded planner commands to the vehicles with '
                   'nominal: topic, one per tick (as coord sim --commands replays them)')
    p.add_argument('--command-timeout', type=float, default=0.5, metavar='S',
                   help='a played command older than this [s] counts as zero (default 0.5)')


#: main() called by the ``coord`` command itself (not by a test or a script with its argv)
_FROM_COMMAND_LINE = False
#: SIGINT/SIGTERM to this process during a command (:mod:`coord_ros.stopping`)
STOP = Stopping()
#: a closed pipe (``coord check X | head -1``): end quietly, as a shell tool killed by SIGPIPE
EXIT_BROKEN_PIPE = 141


def main(argv=None):
    global _FROM_COMMAND_LINE, STOP
    _FROM_COMMAND_LINE = argv is None
    args = _parser().parse_args(argv)
    STOP = Stopping()
    try:
        with STOP:
            commands = {'check': cmd_check, 'sim': cmd_sim, 'plot': cmd_plot,
                        'bringup': cmd_bringup, 'params': cmd_params, 'sweep': cmd_sweep,
                        'robot': cmd_robot, 'run': cmd_run,
                        'discovery-server': cmd_discovery_server}
            _check_outputs(args)
            return commands[args.command](args)
    except CoordError as exc:
        print(f'coord: error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print('coord: interrupted', file=sys.stderr)
        return STOP.code(EXIT_INTERRUPTED)
    except BrokenPipeError:
        # the reader went away: nothing more to say; keep Python from reporting the flush
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def _check_outputs(args):
    """Refuse an unusable output path before any work (:func:`coord_ros.outputs.check_output`);
    ``bringup --record`` and ``run --record`` name a new folder
    (:func:`coord_ros.outputs.check_new_bag`)."""
    from coord_ros.outputs import check_file, check_fresh_dir, check_new_bag
    kind = {'sim': 'dir', 'sweep': 'dir', 'plot': 'dir', 'params': 'file'}.get(args.command)
    if args.command in ('bringup', 'run'):
        if args.record:
            check_new_bag('--record', args.record)
        if args.summary:
            check_file('--summary', args.summary, args.overwrite)
    elif kind == 'file' and getattr(args, 'out', None) is not None:
        check_file('--out', args.out, getattr(args, 'overwrite', False))
    elif kind is not None and getattr(args, 'out', None) is not None:
        check_fresh_dir('--out', args.out, getattr(args, 'overwrite', False))


# check ---------------------------------------------------------------------------------------
def _load(text):
    """The scenario ``text`` names; a placed initial state is said on stderr.

    What the scenario made lives as long as the command, so it is moved out of the cyclic
    garbage collector's generations (``gc.freeze``): the collector's full passes during a
    run otherwise walk a fleet's half a million constraints each time (measured over a
    20 s run of a thousand vehicles: 0.56 s in the collector, 0.13 s frozen)."""
    import gc
    from coord_ros.core.placement import describe
    from coord_ros.paths import load
    was = gc.isenabled()
    gc.disable()                # (not one pass over them before they are frozen either)
    try:
        scenario = load(text)
        gc.freeze()
    finally:
        if was:
            gc.enable()
    if scenario.placement is not None:
        print(f'coord: note: {describe(scenario.placement)}', file=sys.stderr)
    return scenario


def check_scenario(scenario, t=0.0, method='exact', active_tol=None, limits=True):
    """The ``coord check`` report as a dict (also the ``--json`` output).

    The controller of the scenario's graph decides (:mod:`coord_ros.core.controller`): one
    block for an undirected graph (``'all vehicles'``), one per vehicle for a tree; each
    block's ``Kbar`` and null space are placed into the stacked state's variables.
    """
    from coord_ros.core.active_set import ACTIVE_TOL
    from coord_ros.core.controller import check_task
    from coord_ros.core.placement import as_dict
    task = scenario.task
    tol = ACTIVE_TOL if active_tol is None else active_tol
    P = task.initial_state()
    results = check_task(task, P, t, method, tol, limits, scenario.options, scenario.gains)
    column = {name: k for k, name in enumerate(task.variables)}
    kbar = np.zeros(task.n_states)
    kappa = sum(np.asarray(r.null_space).shape[1] for r in results.values())
    with_basis = kappa * task.n_states <= NULL_SPACE_MAX
    basis = [] if with_basis else None
    for r in results.values():
        cols = [column[v] for v in r.variables]
        kbar[cols] = r.particular_solution
        for vec in (np.asarray(r.null_space).T if with_basis else ()):
            full = np.zeros(task.n_states)
            full[cols] = vec
            basis.append(full.tolist())
    feasible = all(r.feasible for r in results.values())
    report = {'scenario': scenario.name, 'graph': task.graph, 'method': method, 'time': t,
              'limits': bool(limits), 'variables': list(task.variables),
              'state': [float(x) for x in P], 'feasible': feasible,
              'particular_solution': kbar.tolist(), 'null_space': basis,
              'null_space_dimension': int(kappa),
              'active': [a for r in results.values() for a in r.active],
              'conflict': [c for r in results.values() for c in r.conflict],
              'singularities': [s for r in results.values() for s in r.singularities],
              'feasible_without_limits': (
                  None if feasible or not limits else
                  all(r.feasible or r.feasible_without_limits for r in results.values())),
              'vehicles': {name: r.to_dict(with_basis) for name, r in results.items()},
              'families': active_families(task, [a for r in results.values()
                                                 for a in r.active]),
              'placement': as_dict(scenario.placement)}
    if len(results) == 1 and 'all vehicles' in results:      # one block: its figures on top
        d = report['vehicles']['all vehicles']
        keys = ('reason', 'rank', 'n_equations', 'equalities_consistent', 'margin', 'witness')
        report.update({k: d[k] for k in keys})
    else:
        report['reason'] = '; '.join(f'{vid}: {r.reason}' for vid, r in results.items())
    return report


#: ``coord check --json`` carries the null-space basis up to this many numbers (its
#: dimension always): a thousand vehicles' basis is six million.
NULL_SPACE_MAX = 100_000
#: ``coord check`` prints the state and the active rows by name up to this many, and
#: summarises them by family beyond.
PRINT_MAX = 30


def active_families(task, active):
    """Per family of rows with an ``active`` row (a ``between: all`` or ``vehicle: all``
    line, else one constraint): how many rows it has and how many are active,
    ``{name: {'rows': n, 'active': k}}``."""
    wanted = set(active)
    if not wanted:                      # no family to name: no pass over every constraint
        return {}
    rows, hit = {}, {}
    for c in task.constraints:
        name = c.family or c.name
        rows[name] = rows.get(name, 0) + c.n_rows
        k = sum(row in wanted for row in c.row_names)
        if k:
            hit[name] = hit.get(name, 0) + k
    return {name: {'rows': rows[name], 'active': k} for name, k in hit.items()}


def _print_check(report):
    verdict = 'FEASIBLE' if report['feasible'] else 'INFEASIBLE'
    limits = ('within the input limits' if report.get('limits')
              else "without input limits (the paper's test)")
    print(f"{report['scenario']}: {verdict} at t = {report['time']:g} "
          f"({report['graph']} graph, method {report['method']}, {limits})")
    if len(report['variables']) <= PRINT_MAX:
        state = ', '.join(f'{n}={v:.4g}' for n, v in zip(report['variables'],
                                                         report['state']))
        print(f'  state P = [{state}]')
    else:
        print(f"  state P: {len(report['variables'])} values (--json gives them)")
    blocks = report['vehicles'].items()
    for name, r in blocks:
        print(f'  {name}:')
        print(f"    equality rows: {r['n_equations']}, rank {r['rank']}, "
              f"{'consistent' if r['equalities_consistent'] else 'INCONSISTENT'}; "
              f"null space dimension {r['null_space_dimension']}")
        if len(r['active']) <= PRINT_MAX:
            print(f"    active inequalities: {', '.join(r['active']) or 'none'}")
        else:
            fams = report.get('families', {})
            parts = [f"{k}: {v['active']} of {v['rows']} rows" for k, v in
                     sorted(fams.items(), key=lambda kv: -kv[1]['active']) if v['active']]
            print(f"    active inequalities: {len(r['active'])} ({'; '.join(parts)})")
        if r.get('conflict'):
            print(f"    conflict: {', '.join(r['conflict'])}")
        for s in r.get('singularities', []):
            print(f'    singular: {s}')
        print(f"    {r['reason']}")


def cmd_check(args):
    if args.active_tol is not None and not args.active_tol >= 0:
        raise CoordError(f'--active-tol must be >= 0, got {args.active_tol}')
    scenario = _load(args.scenario)
    report = check_scenario(scenario, args.time, args.method, args.active_tol,
                            not args.no_limits)
    if args.json:
        print(json.dumps(report))
    else:
        _print_check(report)
    return EXIT_OK if report['feasible'] else EXIT_INFEASIBLE


# sim -----------------------------------------------------------------------------------------
def _as_run(scenario, dt=None, duration=None, changes=None):
    """The scenario as a run runs it: its ``dt`` and ``duration`` (None: the file's) and the
    controller options ``changes``, in its options and in ``raw``, which the run directory's
    or the bag's ``scenario.yaml`` keeps (the file's own text when nothing changed)."""
    import dataclasses
    changes = changes or {}
    if changes:
        scenario = dataclasses.replace(scenario,
                                       options=dataclasses.replace(scenario.options, **changes))
    dt = scenario.dt if dt is None else float(dt)
    duration = scenario.duration if duration is None else float(duration)
    for name, value in (('--dt', dt), ('--duration', duration)):
        if not np.isfinite(value) or value < 0 or (name == '--dt' and value == 0):
            raise CoordError(f'{name} must be a positive number, got {value:g}')
    raw = dict(scenario.raw, dt=dt, duration=duration)
    if changes:
        raw['controller'] = dict(raw.get('controller') or {}, **changes)
    if raw == scenario.raw:                 # the file's own text is what the run keeps
        raw = scenario.raw
    return dataclasses.replace(scenario, dt=dt, duration=duration, raw=raw)


def cmd_sim(args):
    from coord_ros.bars import bar as progress_bar
    from coord_ros.core.simulation import Simulator
    from coord_ros.timeseries import write_run
    scenario = _load(args.scenario)
    changes = {}
    if args.mode:
        changes['mode'] = args.mode
    if args.solver:
        from coord_ros.core.qp import available
        if args.solver not in available():
            raise CoordError(f'unknown solver {args.solver!r} (available here: '
                             f'{", ".join(available())})')
        changes['solver'] = args.solver
    if args.distributed:
        from coord_ros.core.distributed import check_distributable
        check_distributable(scenario.task)
        changes['distributed'] = True
    scenario = _as_run(scenario, args.dt, args.duration, changes)
    dt, duration = scenario.dt, scenario.duration
    n_steps = int(round(duration / dt))
    commands = None
    if args.commands:
        from coord_ros.bag import read_commands
        if not (np.isfinite(args.command_timeout) and args.command_timeout > 0):
            raise CoordError(f'--command-timeout must be > 0 seconds, got '
                             f'{args.command_timeout}')
        if scenario.task.graph != 'undirected':
            raise CoordError('--commands: a leader-follower tree takes no commands (its '
                             'followers pursue their leaders)')
        commands = read_commands(args.commands, scenario.task)
    if args.record_every < 1:
        raise CoordError(f'--record-every must be a whole number >= 1, got {args.record_every}')
    sim = Simulator(scenario.task, scenario.options, scenario.dt, scenario.gains,
                    scenario.substeps, commands, args.command_timeout, rows=args.record_rows,
                    every=args.record_every)
    with progress_bar(args.no_progress, total=n_steps + 1, unit='step',
                      desc=scenario.name) as bar:
        rec = sim.run(n_steps, progress=lambda k: bar.update(1))
    with STOP.holding():
        if STOP.stopped and 'simulator' in rec.reasons:
            rec.reasons['simulator'] += f' ({signal.Signals(STOP.signum).name})'
        with progress_bar(args.no_progress, total=100, unit='%', desc='writing',
                          leave=False) as bar:
            def written(fraction):
                bar.update(int(100 * fraction) - bar.n)
            summary = write_run(args.out, rec, scenario, args.format,
                                True if args.summary_pairs else None, written)
    simulated = max(summary['steps'] - 1, 0) * scenario.dt
    print(f"{scenario.name}: {summary['steps']} steps ({simulated:.4g} s simulated) in "
          f"{rec.wall_time:.2f} s wall time, {summary['feasible_steps']} feasible, max "
          f"violation {summary['max_violation']:.3g} -> {args.out}")
    for status, w in summary['status_residuals'].items():
        print(f"  {status}: {w['steps']} steps; on them and the next the largest equality "
              f"residual {w['max_equality_residual']:.3g}, inequality violation "
              f"{w['max_inequality_violation']:.3g} (row units; README: Statuses)")
    for vid, reason in summary['reasons'].items():
        print(f'  {vid}: {reason}')
    from coord_ros.core.progress import goal_line, run_failed_to_arrive
    line = goal_line(summary.get('goals'), summary['deadlocks'])
    if line:
        print(line)
    from coord_ros.core.deadlock import unturned
    from coord_ros.core.models.planar import UNKNOWN
    left = unturned(scenario.task, scenario.options.deadlock)
    if left:
        print(f'  deadlock resolution cannot turn {", ".join(left)}: {UNKNOWN}; they are '
              'detected only')
    if STOP.stopped or 'interrupted' in summary['reasons'].get('simulator', ''):
        return STOP.code(EXIT_INTERRUPTED)
    arrived = not run_failed_to_arrive(summary.get('goals'), summary['deadlocks'])
    return EXIT_OK if summary['feasible_steps'] == summary['steps'] and arrived \
        else EXIT_INFEASIBLE


# bringup, robot, run ------------------------------------------------------------------------
def _ros_common(args, scenario):
    """What every command that starts nodes checks before anything starts."""
    from coord_ros.bringup import require_ros
    from coord_ros.orchestration.graph import check_listen_radius, check_supported, run_namespace
    from coord_ros.orchestration.processes import discovery_environment
    check_supported(scenario)
    require_ros()
    run_namespace(args.namespace)                     # refused before anything starts
    discovery_environment(args.discovery)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise CoordError(f'--domain-id must be within 0..232, got {args.domain_id}')
    if args.rate is not None and not (np.isfinite(args.rate) and args.rate > 0):
        raise CoordError(f'--rate must be > 0 Hz, got {args.rate}')
    if args.distributed:
        from coord_ros.core.distributed import check_distributable
        check_distributable(scenario.task)
    check_listen_radius(scenario, args.listen_radius, True if args.distributed else None)


def cmd_bringup(args):
    if not 0.0 <= args.drop <= 1.0 or args.delay < 0 or args.jitter < 0:
        raise CoordError('--drop must lie in [0, 1]; --delay and --jitter must be >= 0')
    if (args.drop or args.delay or args.jitter) and args.lockstep:
        raise CoordError('fault injection applies to free-running runs, not --lockstep')
    return _operate(args, external=False, composed=args.composed,
                    faults={'drop': args.drop, 'delay': args.delay, 'jitter': args.jitter})


def cmd_run(args):
    return _operate(args, external=True)


def _operate(args, external, composed=False, faults=None):
    """``coord bringup`` (the robots started here) and ``coord run`` (robots started on
    their own computers by ``coord robot``): the operator's side of a run."""
    scenario = _load(args.scenario)
    from coord_ros.bringup import run
    from coord_ros.orchestration.summary import summary_lines, write_summary
    from coord_ros.orchestration.supervising import leave
    _ros_common(args, scenario)
    if args.startup_timeout is not None and not (np.isfinite(args.startup_timeout)
                                                 and args.startup_timeout > 0):
        raise CoordError(f'--startup-timeout must be > 0 seconds, got {args.startup_timeout}')
    # what the bag's scenario.yaml keeps: the duration and the filter this run used
    scenario = _as_run(scenario, None, args.duration,
                       {'distributed': True} if args.distributed else None)
    commands = None
    if args.commands:
        from coord_ros.bag import read_commands
        if not args.lockstep:
            raise CoordError('--commands plays recorded commands tick by tick: it needs '
                             '--lockstep (free-running, a planner or a bag player publishes '
                             'nominal_cmd_vel)')
        if not (np.isfinite(args.command_timeout) and args.command_timeout > 0):
            raise CoordError(f'--command-timeout must be > 0 seconds, got '
                             f'{args.command_timeout}')
        commands = read_commands(args.commands, scenario.task)

    def report(result, nodes):
        for line in summary_lines(scenario, result):
            print(line)
        summary = write_summary(scenario, result, args.record, args.summary)
        if summary:
            print(f'  summary of every row: {summary}')
        if _FROM_COMMAND_LINE:
            leave(result.exit_code)
    result = run(scenario, args.scenario, duration=scenario.duration, record=args.record,
                 lockstep=args.lockstep, domain_id=args.domain_id, composed=composed,
                 discovery=args.discovery, rate_hz=args.rate, executor_kind=args.executor,
                 faults=faults, report=report, namespace=args.namespace,
                 distributed=True if args.distributed else None,
                 listen_radius=args.listen_radius, commands=commands,
                 command_timeout=args.command_timeout, startup_timeout=args.startup_timeout,
                 external=external)
    return result.exit_code


def cmd_robot(args):
    """One robot's nodes in this process (``robot_node``), unconfigured until whoever starts
    the run (``coord run``, ``ros2 lifecycle set``) sets its mode, configures and activates
    them; they go back to unconfigured at the run's end and wait for the next."""
    import os
    import tempfile
    scenario = _load(args.scenario)
    from coord_ros.bringup import discovery_range
    from coord_ros.orchestration.graph import robot_spec, write_params
    from coord_ros.orchestration.processes import ros_environment
    _ros_common(args, scenario)
    spec = robot_spec(scenario, args.scenario, args.robot, args.rate, args.namespace,
                      True if args.distributed else None, args.listen_radius,
                      _real_base(args))
    env = ros_environment(args.domain_id, args.discovery)
    os.environ['ROS_DOMAIN_ID'] = env.get('ROS_DOMAIN_ID', os.environ.get('ROS_DOMAIN_ID', '0'))
    from coord_ros.nodes.robot import main as robot_main
    with tempfile.TemporaryDirectory(prefix='coord_robot_') as tmp:
        params = write_params(spec.nodes, Path(tmp) / 'params.yaml')
        base = ('' if not args.base else f' (a real base: odometry {args.base_odom}, '
                f'commands {args.base_cmd_vel})')
        print(f'coord robot: {args.robot} of {scenario.name}: '
              f'{", ".join(n.fqn for n in spec.nodes)}{base}, domain '
              f'{os.environ["ROS_DOMAIN_ID"]}'
              f', discovery {args.discovery}; unconfigured until coord run '
              'starts a task (Ctrl-C ends)', flush=True)
        with discovery_range(env):
            code = robot_main([*spec.arguments(args.executor), '--params-file', str(params)])
    if _FROM_COMMAND_LINE:
        # its nodes are gone and nothing is left to write: end as the node executables do,
        # without the interpreter's teardown (half a second of CPU, and a middleware that
        # is slow to let go must not hold the process)
        from coord_ros.stopping import exit_now
        exit_now(code)
    return code


def _real_base(args):
    """``coord robot``'s :class:`~coord_ros.orchestration.graph.RealBase` (None without
    ``--base``)."""
    from coord_ros.orchestration.graph import RealBase
    return RealBase.chosen(args.base, args.base_odom, args.base_cmd_vel, not args.base_twist,
                           args.odom_origin,
                           lambda n: '--base-twist' if n == 'base_stamped'
                           else f'--{n.replace("_", "-")}')


def cmd_discovery_server(args):
    """Replace this process with the discovery server (its output, its signals)."""
    import os
    from coord_ros.orchestration.discovery_server import server_command
    if not 0 < args.port < 65536:
        raise CoordError(f'--port must be within 1..65535, got {args.port}')
    argv, env = server_command(args.listen, args.port)
    sys.stdout.flush()
    os.execve(argv[0], argv, env)


def cmd_sweep(args):
    from coord_ros.bars import bar as progress_bar
    from coord_ros.sweep import parse_range, sweep, write_sweep
    scenario = _load(args.scenario)
    ranges = [parse_range(v) for v in args.vary]
    if args.samples < 1 or args.jobs < 1:
        raise CoordError('--samples and --jobs must be at least 1')
    with progress_bar(args.no_progress, total=args.samples, unit='sample',
                      desc=scenario.name) as bar:
        rows = sweep(scenario.raw, ranges, args.samples, args.jobs, args.seed,
                     args.duration, args.dask, progress=lambda: bar.update(1))
    with STOP.holding():
        summary = write_sweep(args.out, ranges, rows, scenario.raw)
    print(f"{scenario.name}: {summary['viable']} of {summary['samples']} samples viable "
          f"({summary['start_ok']} started inside the constraints) -> {args.out}"
          + (f' (interrupted after {len(rows)} of {args.samples} samples)'
             if rows.interrupted else ''))
    return STOP.code(EXIT_INTERRUPTED) if rows.interrupted else STOP.code(EXIT_OK)


def cmd_params(args):
    from coord_ros.orchestration.graph import node_specs, write_params
    scenario = _load(args.scenario)
    # for ros2 run by hand: every node starts itself (autostart); coord bringup and the
    # launch file start them unconfigured and activate them together instead
    write_params(node_specs(scenario, args.scenario, args.lockstep, autostart=True,
                            portable=True), args.out)
    print(args.out)
    return EXIT_OK


# plot ----------------------------------------------------------------------------------------
def cmd_plot(args):
    from coord_ros.plotting import plot_run
    from coord_ros.timeseries import read_run, TIMESERIES, TIMESERIES_NPZ
    from coord_ros.bag import is_bag, read_bag
    run_dir = Path(args.run)
    if not run_dir.exists():
        raise CoordError(f'{run_dir}: no such run directory or bag')
    if is_bag(run_dir):
        run = read_bag(run_dir, args.scenario)
    elif (run_dir / TIMESERIES).is_file() or (run_dir / TIMESERIES_NPZ).is_file():
        run = read_run(run_dir)
    else:
        raise CoordError(f'{run_dir}: neither a run directory (no {TIMESERIES} or '
                         f'{TIMESERIES_NPZ}; write one with coord sim SCENARIO --out DIR) nor a '
                         'rosbag2 bag (no metadata.yaml)')
    if args.overwrite:       # the folder holds only this run's figures afterwards
        for old in Path(args.out).glob('*.png'):
            old.unlink()
    from coord_ros.bars import bar as progress_bar
    with progress_bar(args.no_progress or not args.animate, unit='frame',
                      desc='animation', leave=False) as bar:
        def drawn(done, total):
            bar.total = total
            bar.update(done - bar.n)
        paths = plot_run(run, args.out, animate=args.animate, progress=drawn)
    for p in paths:
        print(p)
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
