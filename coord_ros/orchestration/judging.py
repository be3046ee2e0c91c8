"""The result of a run and why it is not a success: relaxed steps, rows past their
tolerance, an open deadlock, goals not reached, a node gone; the exit code."""
from dataclasses import dataclass, field


@dataclass
class RunResult:
    """What a bring-up run measured."""

    exit_code: int
    steps: int = 0
    wall_time: float = 0.0
    worst: dict = field(default_factory=dict)
    statuses: dict = field(default_factory=dict)      # per step of the run
    computed: dict = field(default_factory=dict)      # the followers' own counts
    problems: list = field(default_factory=list)
    recorded: dict = field(default_factory=dict)
    handshake: float = None            # lock-step: seconds until tick 0 was answered
    repeats: int = 0
    judged: bool = False               # finish() has added judge()'s problems
    progress: dict = field(default_factory=dict)      # the coordinator's goals and deadlocks
    largest: dict = field(default_factory=dict)       # per row, its largest value
    signal: int = None                 # the signal that stopped the run, if one did


def finish(scenario, result, lockstep, signum):
    """The exit code: 1 with problems (:func:`judge`; a run that ended by itself with no
    step the monitor evaluated is one), 128 + signal when stopped, else 0."""
    if signum is None and not result.judged:
        if result.steps:
            result.problems.extend(judge(scenario, result, lockstep))
        elif not result.problems:
            result.problems.append('no step was evaluated: the monitor reported no '
                                   'constraint values during the run')
        result.judged = True
    result.signal = None if signum is None else int(signum)
    if result.problems:
        result.exit_code = 1
    elif signum is not None:
        result.exit_code = 128 + int(signum)      # 130 for SIGINT, 143 for SIGTERM
    return result


#: The largest violation a row may show before a run counts as failed [row units]: lock-step
#: runs are the offline simulation (round-off), free-running ones are sampled on a shared
#: machine (README: measured within 0.01; tests hold them to 0.05).
LOCKSTEP_TOL = {'inequality': 1e-9, 'equality': 1e-6}


FREE_RUNNING_TOL = {'inequality': 0.05, 'equality': 0.05}


def judge(scenario, result, lockstep):
    """Why a finished run is not a success (an exit code of 1): steps that were relaxed,
    degraded or failed, and rows beyond their documented tolerance."""
    problems = []
    for vid in sorted(set(result.statuses) | set(result.computed)):
        counts = dict(result.statuses.get(vid, {}))
        for k, v in result.computed.get(vid, {}).items():      # a short relaxed spell too
            counts[k] = max(counts.get(k, 0), v)
        bad = {k: v for k, v in counts.items()
               if k in ('relaxed', 'degraded', 'failed') and v > 0}
        if bad:
            problems.append(f'{vid}: ' + ', '.join(f'{v} {k} steps' for k, v in bad.items()))
    tol = LOCKSTEP_TOL if lockstep else FREE_RUNNING_TOL
    for c in scenario.task.constraints:
        for name in c.row_names:
            worst = result.worst.get(name, 0.0)
            if worst == worst and worst > tol[c.kind]:          # NaN: not evaluated
                problems.append(f'{name} ({c.type_name}) reached {worst:.3g} {c.units}, beyond '
                                f'the {"lock-step" if lockstep else "free-running"} '
                                f'tolerance {tol[c.kind]:g}')
    progress = result.progress
    if progress.get('deadlocks_open', '0') != '0':
        problems.append(f"deadlock unresolved at the end: {progress['deadlock_vehicles']} "
                        f"held since t = {float(progress['deadlock_start']):.2f} s by "
                        f"{progress['deadlock_rows']}")
    if progress and progress.get('goals_reached') != progress.get('goals_total'):
        problems.append(f"goals: {progress['goals_reached']} of {progress['goals_total']} "
                        'reached at the end')
    return problems
