"""Configuring and activating the graph of a run together, once it is matched."""
import time


#: what a start-up timeout's problem line ends with
LONGER = ('a slow machine: give them longer, coord bringup --startup-timeout S or ros2 launch '
          '... startup_timeout:=S')


def activate_graph(supervisor, specs, lockstep, waiting, deadline):
    """Bring every node of ``specs`` up through its lifecycle, together: wait for their
    lifecycle services, configure them all, wait until the graph (and the recorder) is
    matched, then (free-running) give every node the same ``time_origin`` and activate the
    monitor and followers, then the vehicles. Nothing moves before its activation, so the
    first recorded state of every vehicle is its initial state.

    ``waiting()`` sleeps a little and returns True to give up (a child died, a signal);
    returns a problem (one line) or None."""
    def until(condition, what):
        while not condition():
            if waiting():
                return 'stopped during start-up'
            if time.monotonic() > deadline:
                return f'{what} within the start-up timeout'
        return None
    problem = until(lambda: supervisor.services_up(specs),
                    'the nodes did not offer their lifecycle services')
    if problem:
        missing = supervisor.services_missing(specs)
        return problem + (f' ({len(missing)} of {len(specs)} missing: '
                          f'{", ".join(missing[:4])}{" ..." if len(missing) > 4 else ""}; '
                          f'{LONGER})' if missing else '')
    failed = supervisor.transition(specs, 'configure')
    if failed:
        return (f'configure failed on {", ".join(failed)} (its log says why; '
                'the others stay unconfigured)')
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
