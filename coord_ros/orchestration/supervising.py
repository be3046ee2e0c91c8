"""The loop of a run (activate, run until done, a problem or a signal), collecting what the
supervisor measured, and leaving the process (the executor it spins on:
:func:`coord_ros.nodes.executor.make_executor`)."""
import signal
import time

from coord_ros.orchestration.lifecycle import activate_graph, wait_active
from coord_ros.stopping import exit_now

#: once a node is found gone, how long [s] the others that went with it (a host cut off, a
#: switch down) are given to cross the silence too, so that the run names all of them
TOGETHER = 1.0


def supervise(supervisor, specs, lockstep, result, stop, check, log, startup_timeout,
              autostart=True, external=False, sim_time=False):
    """Activate the graph (:func:`activate_graph`), run it until the supervisor is done, a
    check fails or a signal arrives (``stop``, a :class:`~coord_ros.stopping.Stopping` that
    only notes), and stop collecting. ``check()``
    adds to ``result.problems`` (a child that died). ``autostart`` False: the nodes are
    brought up by someone else and the run starts once all are active (:func:`wait_active`).
    ``external``: the robots were started elsewhere (``coord robot``): who is not on the
    graph yet is said every few seconds. ``sim_time``: free-running on a simulator's
    ``/clock`` (the launch file's ``use_sim_time:=``).
    Shared by ``coord bringup`` and the launch file's manager (:mod:`coord_ros.nodes.manager`)."""
    start = time.monotonic()

    def waiting():
        time.sleep(0.02)
        check()
        return bool(result.problems) or stop.stopped
    if autostart:
        problem = activate_graph(supervisor, specs, lockstep, waiting, start + startup_timeout,
                                 log if external else None, sim_time=sim_time)
    else:
        problem = wait_active(supervisor, specs, waiting, log)
    if problem and stop.stopped and not result.problems:
        log(problem)                     # asked to stop: an interrupted run, not a failure
    elif problem:
        result.problems.append(problem)
    t0 = time.monotonic()
    if not result.problems and not stop.stopped:
        supervisor.start()
        supervisor.watch(specs)
        log(f'graph up and active after {t0 - start:.1f} s; running')
    vanished = []
    while not result.problems and not stop.stopped and not supervisor.done():
        time.sleep(0.005)
        supervisor.tick()
        check()
        if not result.problems:          # a node gone, whoever started it (ros2 launch too)
            vanished = supervisor.gone()
            result.problems.extend(vanished)
    if vanished:
        end = time.monotonic() + TOGETHER
        while time.monotonic() < end and not stop.stopped:
            time.sleep(0.02)
            result.problems.extend(supervisor.gone())
    # lock-step: timed from the moment every node answered tick 0 (until then discovery
    # is still matching readers and tick 0 is re-sent; that time is reported apart)
    if lockstep and supervisor.first_done is not None:
        result.handshake = supervisor.first_done - t0
        t0 = supervisor.first_done
    result.wall_time = time.monotonic() - t0
    if stop.stopped:
        log(f'{signal.Signals(stop.signum).name}: stopping')
    supervisor.stop()
    time.sleep(0.3)                     # let the last messages arrive


def collect(supervisor, result):
    """Close the recorder and copy what the supervisor measured into ``result``."""
    supervisor.close()
    result.steps = supervisor.steps
    result.worst = supervisor.worst()
    result.largest = supervisor.largest()
    result.statuses = supervisor.per_step_statuses()
    result.computed = supervisor.statuses()
    result.recorded = supervisor.recorded()
    result.repeats = supervisor.repeats
    result.progress = dict(supervisor.progress)


def leave(code):
    """End this process with ``code`` once the run is over, the bag closed and the summary out,
    without destroying its nodes: Fast DDS 2.14 can block destroying one, holding the GIL,
    on a shared-memory port lock that a process which has ended left held (seen with
    py-spy at the end of a lock-step run of 16 robot processes: ``rcl_subscription_fini`` in
    ``SharedMemManager::Port::regenerate_port``), and then no timeout in Python can end
    the process. Peers see it leave the graph when its DDS lease runs out (about 15 s of
    ``/coord/supervisor`` in ``ros2 node list``)."""
    exit_now(code)
