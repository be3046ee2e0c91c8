"""The executor every coord_ros node spins on: rclpy 7.1.6's ``experimental.EventsExecutor``
by default, rclpy's single- or multi-threaded executor on request (``--executor``).

Chosen by measurement (``bench/bench_executors.py``, BENCHMARKS.md, issue 17): against the
``LeanExecutor`` coord_ros used to ship (a single-threaded executor that kept its wait set
between iterations, written against a dozen private rclpy attributes), the events executor ran
the lock-step graph as fast (composed: 4.74x real time both; one process per robot: 3.98x vs
3.80x; the 12-vehicle tree composed: 5.1x vs 4.9x) with the same lock-step latency (0.64 vs
0.63 ms), 0.24 ms more free-running follower latency (1.13 vs 0.89 ms median), and about
twice the speed of ``SingleThreadedExecutor`` (2.11x composed). So the private-API executor
went.

What the events executor of rclpy 7.1.6 does not do, and how coord_ros lives with it:

* its ``spin()`` fires no timer (its ``spin_once`` does): :func:`spin` spins it by
  ``spin_once`` until its context is shut down;
* it does not await coroutine (``async def``) callbacks: coord_ros's callbacks are plain
  functions (``test/test_ros_executor.py`` checks every node's).
"""
import threading

from rclpy.executors import Executor, ExternalShutdownException

#: the executors ``--executor`` can choose; the first is the default
EXECUTOR_KINDS = ('events', 'single', 'multi')
#: how long one ``spin_once`` of the events executor waits for work [s]
SPIN_ONCE = 0.1


def make_executor(kind='events', context=None):
    """``events`` (default): rclpy's ``experimental.EventsExecutor``. ``single``: rclpy's
    SingleThreadedExecutor. ``multi``: rclpy's MultiThreadedExecutor (2 threads), which in
    rclpy 7.1 runs this graph several times slower than ``single`` (ros2/rclpy#1452).
    Measured against each other in BENCHMARKS.md."""
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    if kind == 'multi':
        return MultiThreadedExecutor(num_threads=2, context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    if kind != 'events':
        raise ValueError(f'executor {kind!r}: one of {", ".join(EXECUTOR_KINDS)}')
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def spin(executor, stopped=None):
    """Spin ``executor`` until its context is shut down (or the event ``stopped`` is set):
    ``spin_once`` in a loop (the events executor's ``spin()`` fires no timer in rclpy 7.1.6;
    rclpy's own executors ``spin()`` when there is no ``stopped``)."""
    if isinstance(executor, Executor) and stopped is None:
        executor.spin()
        return
    context = executor.context
    while context.ok() and not (stopped is not None and stopped.is_set()):
        executor.spin_once(timeout_sec=SPIN_ONCE)


class Spinning:
    """``executor`` spun in a thread of its own (the supervisor's process: its main thread
    runs the supervision loop) until :meth:`stop`."""

    def __init__(self, executor):
        self.executor = executor
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            spin(self.executor, self._stopped)
        except (ExternalShutdownException, KeyboardInterrupt):
            pass
        except Exception:               # the executor was shut down under it
            pass

    def stop(self, timeout=2.0):
        """Shut the executor down and wait (up to ``timeout`` each) for the thread."""
        self._stopped.set()
        self.executor.shutdown(timeout_sec=timeout)
        self._thread.join(timeout=timeout)
