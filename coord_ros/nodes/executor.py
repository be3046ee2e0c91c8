"""A single-threaded executor that keeps its wait set between iterations.

rclpy's ``SingleThreadedExecutor`` (7.1, Jazzy) rebuilds its wait set in Python on every
iteration (every subscription, timer, service and guard condition of every node, each entered
as a context manager), wraps every callback in a ``Task`` coroutine and triggers its own guard
condition twice per callback, which forces a further rebuild. With the seven nodes of a
composed three-unicycle graph that was about half of a lock-step run's time (BENCHMARKS.md).

``LeanExecutor`` collects the entities once, holds their handles for as long as they are
collected (so a node destroyed meanwhile is freed only when the collection is dropped), and
collects again only when rclpy says something changed: a node added or removed, or an entity
created or destroyed (rclpy then calls :meth:`wake`). Each iteration re-adds the handles to
one reused ``rcl`` wait set, waits, and calls every ready callback directly, in node order:
timers, subscriptions, services, clients, guard conditions, waitables. Callbacks run one at a
time in the spinning thread, so callback groups need no bookkeeping; coroutine callbacks (of
subscriptions, timers and services) and tasks from :meth:`create_task` run as rclpy ``Task``
objects. An exception in a callback
propagates out of :meth:`spin_once`, as in rclpy.

A subscription with a deep queue (more than :data:`DRAIN_DEPTH` messages, as the
supervisor's ``/diagnostics``) is drained in one iteration, every waiting message taken, where
rclpy's executors take one a wait. One a wait, a queue that filled while the process was
starved drains no faster than it fills: on one core beside four busy processes, the
supervisor of twenty robots read each status 28 steps late, and on a slower machine not once
in a whole run. Shallow queues (states and commands, 50 deep) keep one take a wait: an
empty take costs 2.5 us, and a lock-step step has tens of ready subscriptions.

Services and clients (parameter and lifecycle services, ~12 a node) are polled at most every
:data:`SERVICE_POLL` seconds instead of on every iteration: each entity in the wait set costs
a Python call per iteration, and with the lifecycle services they were the larger part of a
lock-step step's executor time (BENCHMARKS.md). A waiting iteration then waits no longer than
the next poll, so a service request is answered within about 50 ms, and a client's response
taken as soon.

This uses the wait-set binding that rclpy's own executors use
(``rclpy.impl.implementation_singleton``); it is written against rclpy 7.1 (Jazzy), and its
tests (``test_ros_executor``) pin what it does on every executor: timers, subscriptions,
services, tasks, guard conditions, a coroutine service callback, removed entities.

Why it is still the default (measured in one run, ``bench/bench_executors.py``):
rclpy 7.1.6's ``experimental.EventsExecutor`` ties it on lock-step speed and latency, but is
slower free-running (median follower latency 1.13 ms against 0.89), and it never fires the
timers of a node added in place of one removed and destroyed while it spins (0 of 150 ticks;
``--restart-only``), which a vehicle restarted inside a running process needs.
``SingleThreadedExecutor`` does that right but runs lock-step at half the speed.
"""
from contextlib import ExitStack
import inspect
import threading
import time

from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException, TimeoutObject
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.task import Task
from rclpy.waitable import NumberOfEntities

from coord_ros.nodes.kinds import EXECUTORS

#: services and clients are added to the wait set at most this often [s]
SERVICE_POLL = 0.05

#: a subscription whose queue is deeper than this is drained in one iteration (up to its depth)
DRAIN_DEPTH = 100


class _Collection:
    """The entities of a set of nodes, their handles entered (so that destroying one is
    deferred until :meth:`close`), and one wait set sized for them."""

    def __init__(self, nodes, own_guards, context):
        self.stack = ExitStack()
        self.subs, self.timers, self.services, self.clients = {}, {}, {}, {}
        self.drain = {}                 # deep subscriptions: pointer -> messages per iteration
        self.guards, self.waitables = {}, []
        try:
            for node in nodes:
                for kind, entities in ((self.subs, node.subscriptions),
                                       (self.timers, node.timers),
                                       (self.services, node.services),
                                       (self.clients, node.clients),
                                       (self.guards, node.guards)):
                    for entity in entities:
                        if self._enter(entity.handle):
                            kind[entity.handle.pointer] = entity
                            depth = _depth(entity) if kind is self.subs else 0
                            if depth > DRAIN_DEPTH:
                                self.drain[entity.handle.pointer] = depth
                for waitable in node.waitables:
                    if self._enter(waitable):
                        self.waitables.append(waitable)
            self.own_guards = [gc for gc in own_guards if self._enter(gc.handle)]
            self.stack.enter_context(context.handle)
            count = NumberOfEntities(len(self.subs), len(self.guards) + len(self.own_guards),
                                     len(self.timers), len(self.clients), len(self.services))
            for waitable in self.waitables:
                count += waitable.get_num_entities()
            self.wait_set = _rclpy.WaitSet(
                count.num_subscriptions, count.num_guard_conditions, count.num_timers,
                count.num_clients, count.num_services, count.num_events, context.handle)
        except BaseException:
            self.stack.close()
            raise

    def _enter(self, handle):
        try:
            self.stack.enter_context(handle)
        except InvalidHandle:            # destroyed meanwhile: leave it out
            return False
        return True

    def close(self):
        self.stack.close()


def _depth(sub):
    """How many messages ``sub``'s queue holds (a large number for KEEP_ALL)."""
    from rclpy.qos import HistoryPolicy
    qos = sub.qos_profile
    return 1 << 16 if qos.history == HistoryPolicy.KEEP_ALL else int(qos.depth)


class LeanExecutor(Executor):
    """Drop-in single-threaded executor with a persistent wait set (see the module text)."""

    def __init__(self, *, context=None):
        super().__init__(context=context)
        self._collection = None
        self._dirty = True
        self._spinning = False          # True while a thread is inside spin_once
        self._drop_lock = threading.Lock()
        self._take_failures = 0
        self._next_service_poll = 0.0

    # rclpy calls these when the set of entities changes -------------------------------------
    # (from any thread: they only mark the collection stale; the spinning thread rebuilds it,
    # so handles in a wait are never released under it)
    def wake(self):
        self._dirty = True
        super().wake()

    def add_node(self, node):
        self._dirty = True
        return super().add_node(node)

    def remove_node(self, node):
        self._dirty = True
        super().remove_node(node)
        if not self._spinning:
            self._drop()

    def shutdown(self, timeout_sec=None):
        done = super().shutdown(timeout_sec)
        if not self._spinning:          # else the spinning thread drops it on its way out
            self._drop()
        return done

    def _drop(self):
        with self._drop_lock:
            if self._collection is not None:
                self._collection.close()
                self._collection = None

    # spinning ------------------------------------------------------------------------------
    def spin_once(self, timeout_sec=None):
        self._spin_once(timeout_sec)

    def spin_once_until_future_complete(self, future, timeout_sec=None):
        future.add_done_callback(lambda _: Executor.wake(self))    # no entity changed
        self._spin_once(timeout_sec, future.done)

    def _spin_once(self, timeout_sec=None, condition=None):
        self._spinning = True
        try:
            if not self._is_shutdown:
                self._iterate(timeout_sec, condition)
        finally:
            self._spinning = False
            if self._is_shutdown:
                self._drop()

    def _iterate(self, timeout_sec, condition):
        if not self._context.ok():
            raise ExternalShutdownException()
        self._run_tasks()
        if self._dirty or self._collection is None:
            self._drop()
            self._dirty = False
            self._collection = _Collection(self.get_nodes(), (self._guard, self._sigint_gc),
                                           self._context)
        col = self._collection
        ws = col.wait_set
        ws.clear_entities()
        for sub in col.subs.values():
            ws.add_subscription(sub.handle)
        for tmr in col.timers.values():
            ws.add_timer(tmr.handle)
        now = time.monotonic()
        services = now >= self._next_service_poll
        if services:
            self._next_service_poll = now + SERVICE_POLL
            for srv in col.services.values():
                ws.add_service(srv.handle)
            for cli in col.clients.values():
                ws.add_client(cli.handle)
        for gc in col.guards.values():
            ws.add_guard_condition(gc.handle)
        for gc in col.own_guards:
            ws.add_guard_condition(gc.handle)
        for waitable in col.waitables:
            waitable.add_to_wait_set(ws)
        if isinstance(timeout_sec, TimeoutObject):      # from spin_until_future_complete
            timeout_sec = timeout_sec.timeout
        timeout_ns = -1 if timeout_sec is None or timeout_sec < 0 else int(timeout_sec * 1e9)
        if col.services or col.clients:      # wake for the next service poll at the latest
            poll_ns = max(int((self._next_service_poll - now) * 1e9), 0)
            timeout_ns = poll_ns if timeout_ns < 0 else min(timeout_ns, poll_ns)
        ws.wait(timeout_ns)
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        if condition is not None and condition():
            return
        self._dispatch(col, ws)

    def _dispatch(self, col, ws):
        """Call every ready entity's callback, in node order within each kind."""
        ready_waitables = [w for w in col.waitables if w.is_ready(ws)]
        for ptr in ws.get_ready_entities('timer'):
            tmr = col.timers.get(ptr)
            if tmr is not None and tmr.handle.is_timer_ready():
                tmr.handle.call_timer()
                self._call(tmr.callback)
        for ptr in ws.get_ready_entities('subscription'):
            sub = col.subs.get(ptr)
            if sub is None:
                continue
            for _ in range(col.drain.get(ptr, 1)):
                msg_info = self._take(None, sub.handle.take_message, sub.msg_type, sub.raw)
                if msg_info is None:
                    break
                if sub._callback_type is Subscription.CallbackType.MessageOnly:
                    self._call(sub.callback, msg_info[0])
                else:
                    self._call(sub.callback, *msg_info)
        for ptr in ws.get_ready_entities('service'):
            srv = col.services.get(ptr)
            if srv is None:
                continue
            request, header = self._take((None, None), srv.handle.service_take_request,
                                         srv.srv_type.Request)
            if header is not None:
                self._serve(srv, request, header)
        for ptr in ws.get_ready_entities('client'):
            cli = col.clients.get(ptr)
            if cli is None:
                continue
            header, response = self._take((None, None), cli.handle.take_response,
                                          cli.srv_type.Response)
            if header is None:
                continue
            try:
                future = cli.get_pending_request(header.request_id.sequence_number)
            except KeyError:
                continue                    # the request was cancelled
            future._set_executor(self)
            future.set_result(response)
        for ptr in ws.get_ready_entities('guard_condition'):
            gc = col.guards.get(ptr)
            if gc is not None and gc.callback is not None:
                self._call(gc.callback)
        for waitable in ready_waitables:
            data = waitable.take_data()
            for future in waitable._futures:
                future._set_executor(self)
            self._run(Task(waitable.execute, (data,), executor=self))

    def _take(self, default, take, *args):
        """A take from an entity. A take can fail while the process is being shut down
        (Ctrl-C, SIGTERM: rclpy tears the middleware down from its signal handler while this
        thread is between a wait and a take; seen as ``RuntimeError: Unable to convert call
        argument '0' to Python object`` in about one run in ten): then the spin ends as an
        external shutdown. A failure with the context still up after a grace period is
        logged and the message skipped (it is a take, not a callback: nothing else is lost)."""
        try:
            return take(*args)
        except (RuntimeError, InvalidHandle) as exc:
            deadline = time.monotonic() + 0.2
            while self._context.ok() and time.monotonic() < deadline:
                time.sleep(0.01)
            if not self._context.ok():
                raise ExternalShutdownException() from None
            self._take_failures += 1
            if self._take_failures <= 3:
                import logging
                logging.getLogger('coord_ros.executor').warning(
                    'a take failed with the context up (%s); message skipped', exc)
            return default

    def _serve(self, srv, request, header):
        """Answer a request; a coroutine service callback (``async def``, e.g. one that awaits
        a client call of its own) runs as a task and answers when it returns, as in rclpy."""
        response = srv.callback(request, srv.srv_type.Response())
        if not inspect.iscoroutine(response):
            srv.send_response(response, header)
            return

        async def answer(pending=response):
            srv.send_response(await pending, header)
        self._run(Task(answer(), executor=self))

    def _call(self, callback, *args):
        result = callback(*args)
        if inspect.iscoroutine(result):
            self._run(Task(result, executor=self))

    def _run(self, task):
        """Run a coroutine task until it waits; the rest runs from :meth:`_run_tasks`."""
        task()
        if task.done():
            task.result()                   # raise its exception, if any
        else:
            with self._tasks_lock:
                self._tasks.append((task, None, None))

    def _run_tasks(self):
        """Resume every pending task (``create_task``, unfinished coroutines) once, as rclpy's
        executors do before each wait."""
        if not self._tasks:             # the usual case: nothing pending, no lock needed
            return
        with self._tasks_lock:
            tasks = [t for t, _, _ in self._tasks if not t.done() and not t.executing()]
        for task in tasks:
            task()
        with self._tasks_lock:
            self._tasks = [entry for entry in self._tasks if not entry[0].done()]
        for task in tasks:
            if task.done():
                task.result()               # raise its exception, if any


def make_executor(kind=EXECUTORS[0], context=None):
    """``lean`` (default): :class:`coord_ros.nodes.executor.LeanExecutor`. ``single``:
    rclpy's SingleThreadedExecutor. ``events``: rclpy's ``experimental.EventsExecutor``.
    ``multi``: rclpy's MultiThreadedExecutor, which in rclpy 7.1 (Jazzy) runs this graph about
    5x slower than ``single`` (ros2/rclpy#1452). Measured against each other in one run in
    BENCHMARKS.md (``bench/bench_executors.py``)."""
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    if kind == 'multi':
        return MultiThreadedExecutor(num_threads=2, context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return LeanExecutor(context=context)


def spin(executor, stop=None):
    """Spin ``executor`` until its context is shut down or ``stop`` (anything with
    ``is_set()``: a ``threading.Event``, a :class:`~coord_ros.stopping.Stopping`) is set,
    waking at least every 0.1 s to look. A node process handles SIGINT and SIGTERM itself
    (rclpy's handler would shut the context down first, and a robot could not be sent its
    stop command); rclpy 7.1.6's EventsExecutor ``spin()`` fires no timer (BENCHMARKS.md),
    and its ``shutdown()`` does not end a ``spin()``: the same loop serves all of them."""
    while (executor.context.ok() and not getattr(executor, '_is_shutdown', False)
           and not (stop is not None and stop.is_set())):
        executor.spin_once(timeout_sec=0.1)


def spin_executor(executor, stop=None):
    """Spin ``executor`` until it is shut down (in a thread of its own), quietly."""
    try:
        spin(executor, stop)
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
    except Exception:               # the executor was shut down under it
        pass


class Spinner:
    """``executor`` spun in a daemon thread of its own (what ``coord bringup`` and the
    launch file's manager run their supervisor on); :meth:`stop` ends it: the executor shut
    down, the thread joined (at most ``timeout`` seconds each)."""

    def __init__(self, executor):
        self.executor = executor
        self._stop = threading.Event()
        self.thread = threading.Thread(target=spin_executor, args=(executor, self._stop),
                                       daemon=True)
        self.thread.start()

    def stop(self, timeout=2.0):
        self._stop.set()
        self.executor.shutdown(timeout_sec=timeout)
        self.thread.join(timeout=timeout)
