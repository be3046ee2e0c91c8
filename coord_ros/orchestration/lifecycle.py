"""Configuring and activating the graph of a run together, once it is matched; setting its
mode on robots started without one, and leaving them unconfigured at its end."""
import time

from coord_ros.orchestration.graph import mode_values, ROBOT_KINDS


#: what a start-up timeout's problem line ends with
LONGER = ('a slow machine: give them longer, coord bringup --startup-timeout S or ros2 launch '
          '... startup_timeout:=S')
#: the same for robots started elsewhere (``coord run``): most likely not started at all
NOT_STARTED = ('start each with coord robot ID SCENARIO (the same domain, namespace and '
               'discovery), or give them longer: coord run --startup-timeout S')


def activate_graph(supervisor, specs, lockstep, waiting, deadline, log=None, every=5.0,
                   sim_time=False):
    """Bring every node of ``specs`` up through its lifecycle, together: wait for their
    lifecycle services, configure them all, wait until the graph (and the recorder) is
    matched, then (free-running) give every node the same ``time_origin`` and activate the
    monitor and followers, then the vehicles. Nothing moves before its activation, so the
    first recorded state of every vehicle is its initial state.

    ``waiting()`` sleeps a little and returns True to give up (a child died, a signal);
    ``log(line)``, if given, is told every ``every`` seconds which nodes are not on the graph
    yet (robots started elsewhere, by ``coord robot``); ``sim_time``: a free-running run on
    a simulator's ``/clock`` (:func:`set_mode`). Returns a problem (one line) or None."""
    def until(condition, what, said=None):
        while not condition():
            if waiting():
                return 'stopped during start-up'
            if time.monotonic() > deadline:
                return f'{what} within the start-up timeout'
            if said is not None and time.monotonic() - said[0] >= every:
                said[0] = time.monotonic()
                missing = supervisor.services_missing(specs)
                log(f'waiting for {len(missing)} of {len(specs)} nodes to come on the graph: '
                    f'{", ".join(missing[:6])}{" ..." if len(missing) > 6 else ""}')
        return None
    problem = until(lambda: supervisor.services_up(specs),
                    'the nodes did not offer their lifecycle services',
                    None if log is None else [time.monotonic()])
    if problem:
        missing = supervisor.services_missing(specs)
        return problem + (f' ({len(missing)} of {len(specs)} missing: '
                          f'{", ".join(missing[:4])}{" ..." if len(missing) > 4 else ""}; '
                          f'{LONGER if log is None else NOT_STARTED})' if missing else '')
    problem = set_mode(supervisor, specs, lockstep, sim_time)
    if problem:
        return problem
    failed = supervisor.transition(specs, 'configure')
    if failed:
        return refused('configure', failed, supervisor.refusals(failed))
    problem = until(lambda: supervisor.ready(specs), 'the graph was not matched')
    if problem:
        waits = supervisor.unmatched(specs)
        return problem + f' ({"; ".join(waits[:4] + [LONGER])})'
    if not lockstep:                       # one t = 0 for references and the monitor
        failed = supervisor.set_parameter(specs, 'time_origin', time.time())
        if failed:
            return f'time_origin refused by {", ".join(failed)}'
    for group in ([s for s in specs if s.kind != 'vehicle'],
                  [s for s in specs if s.kind == 'vehicle']):
        failed = supervisor.transition(group, 'activate')
        if failed:
            return f'activate failed on {", ".join(failed)} (its log says why)'
    supervisor.drop_clients()
    return None


def refused(transition, failed, why):
    """The one line that says which nodes refused ``transition``, grouped by the reason
    each logged (``why``: ``{fqn: its error}``; a node whose reason did not come is told
    to look in its log)."""
    groups = {}
    for fqn in failed:
        reason = why.get(fqn, '').removeprefix(f'{transition} failed: ')
        groups.setdefault(reason, []).append(fqn)
    parts = [f'{", ".join(nodes)}: {reason}' if reason else
             f'{", ".join(nodes)} (its log says why)' for reason, nodes in groups.items()]
    return f'{transition} failed on {"; ".join(parts)}; the others stay unconfigured'


def set_mode(supervisor, specs, lockstep, sim_time=False):
    """Set the run's mode (:func:`~coord_ros.orchestration.graph.mode_values`) on the
    robots' nodes of ``specs``, which read it at configure: a robot started on its own
    computer (``coord robot``) takes no mode. One that a run before left configured (an
    operator that was killed) is taken back to unconfigured first. Returns a problem (one
    line) or None."""
    robots = [s for s in specs if s.kind in ROBOT_KINDS]
    if not robots:
        return None
    for label, failed in _unconfigure(supervisor, robots, supervisor.states(robots),
                                      stop_at_failure=True):
        return (f'{", ".join(failed)}: left configured by a run before, and {label} '
                'failed (restart its robot)')
    for name, value in mode_values(lockstep, sim_time).items():
        failed = supervisor.set_parameter(robots, name, value)
        if failed:
            return f'{name} refused by {", ".join(failed)} (its log says why)'
    return None


def _unconfigure(supervisor, nodes, states, deadline=None, stop_at_failure=False):
    """Take ``nodes`` back to unconfigured by their lifecycle ``states`` (``{fqn: label}``):
    deactivate the active ones, then clean up the active and inactive; ``[(transition,
    names that failed it)]`` for each transition some failed (``stop_at_failure``: the
    first only, the next not tried). Each transition waits until ``deadline`` (monotonic;
    at least 0.5 s), or 30 s without one."""
    out = []
    for label, start in (('deactivate', ('active',)), ('cleanup', ('active', 'inactive'))):
        due = [s for s in nodes if states.get(s.fqn) in start]
        if not due:
            continue
        timeout = 30.0 if deadline is None else max(deadline - time.monotonic(), 0.5)
        failed = supervisor.transition(due, label, timeout)
        if failed:
            out.append((label, failed))
            if stop_at_failure:
                break
    return out


def release_robots(supervisor, specs, timeout=3.0):
    """At the end of a run: take the robots' nodes of ``specs`` back to unconfigured
    (deactivate, which stops each vehicle, then cleanup), leaving their processes for the
    next run; the names of those that did not answer within ``timeout`` (stopped), and of
    those found gone during the run, which are not asked; nor is a robot whose services were
    never seen (not started)."""
    gone = supervisor.vanished()
    robots = [s for s in specs if s.kind in ROBOT_KINDS and s.fqn in supervisor.seen
              and s.fqn not in gone]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and supervisor.services_missing(robots):
        time.sleep(0.02)
    left = set(supervisor.services_missing(robots))
    up = [s for s in robots if s.fqn not in left]
    states = supervisor.states(up, max(deadline - time.monotonic(), 0.5))
    for _, failed in _unconfigure(supervisor, up, states, deadline):
        left.update(failed)
    left.update(s.fqn for s in up if s.fqn not in states)
    return sorted(left | {s.fqn for s in specs if s.fqn in gone})


def wait_active(supervisor, specs, waiting, log, every=10.0):
    """Without autostart: wait, however long it takes, until every node of ``specs`` reports
    itself active (``ros2 lifecycle set <node> configure``, then ``activate``, by hand or by
    a lifecycle manager of the user's), saying every ``every`` seconds which are not yet.
    ``waiting()`` as for :func:`activate_graph`; returns a problem (one line) or None."""
    said = time.monotonic()
    while True:
        pending = [s.fqn for s in specs if supervisor.lifecycle_states.get(s.fqn) != 'active']
        if not pending:
            return None
        if waiting():
            return 'stopped during start-up'
        if time.monotonic() - said >= every:
            said = time.monotonic()
            log(f'waiting for {len(pending)} of {len(specs)} nodes to be activated (ros2 '
                f'lifecycle set NODE configure, then activate): {", ".join(pending[:6])}'
                f'{" ..." if len(pending) > 6 else ""}')
