"""The executors coord_ros spins on (``coord_ros.nodes.executor``): what its nodes rely on,
pinned as behaviour on rclpy's events executor (the default) and its single-threaded one:
timers and subscriptions, services answered within one executor, guard conditions, an
exception reaching the caller, removed entities dropped; and what the events executor of
rclpy 7.1.6 does not do (``spin()`` firing timers, coroutine callbacks), which coord_ros
works around and avoids.

Nodes run in this test's process, in a private domain, localhost only.
"""
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import private_context  # noqa: E402


@pytest.fixture(params=['events', 'single'])
def ros(request):
    from coord_ros.nodes.executor import make_executor
    context = private_context(12)
    executor = make_executor(request.param, context)
    nodes = []

    def node(name):
        n = rclpy.create_node(name, context=context)
        executor.add_node(n)
        nodes.append(n)
        return n
    yield executor, node
    executor.shutdown()
    for n in nodes:
        n.destroy_node()
    rclpy.shutdown(context=context)


def spin_until(executor, done, timeout=10.0):
    end = time.monotonic() + timeout
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    return done()


def test_timer_publishes_and_subscription_receives_every_message_in_order(ros):
    from std_msgs.msg import Int64
    executor, node = ros
    a, b = node('talker'), node('listener')
    got = []
    b.create_subscription(Int64, 'numbers', lambda m: got.append(m.data), 50)
    pub = a.create_publisher(Int64, 'numbers', 50)
    assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
    sent = []

    def tick():
        if len(sent) < 200:
            sent.append(len(sent))
            pub.publish(Int64(data=sent[-1]))
    a.create_timer(0.002, tick)          # created while the executor already has a wait set
    assert spin_until(executor, lambda: len(got) == 200)
    assert got == list(range(200))


def test_parameter_services_answer_a_client_in_the_same_executor(ros):
    from rcl_interfaces.srv import GetParameters
    executor, node = ros
    server, caller = node('server'), node('caller')
    server.declare_parameter('gain', 2.5)
    client = caller.create_client(GetParameters, '/server/get_parameters')
    assert spin_until(executor, client.service_is_ready)
    future = client.call_async(GetParameters.Request(names=['gain']))
    executor.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.done()
    assert future.result().values[0].double_value == 2.5


def test_a_task_runs_and_a_guard_condition_fires_or_is_refused(ros):
    """A guard condition fires on the single-threaded executor; rclpy 7.1.6's events executor
    refuses one with an error (coord_ros's nodes create none: see below)."""
    executor, node = ros
    task = executor.create_task(lambda: 42)
    assert spin_until(executor, task.done) and task.result() == 42
    n = node('guarded')
    fired = []
    guard = n.create_guard_condition(lambda: fired.append('guard'))
    guard.trigger()
    if not isinstance(executor, rclpy.executors.Executor):      # the events executor
        with pytest.raises(RuntimeError, match='Guard conditions not supported'):
            spin_until(executor, lambda: fired == ['guard'])
        n.destroy_guard_condition(guard)
        return
    assert spin_until(executor, lambda: fired == ['guard'])


def test_spin_fires_timers_until_stopped(ros):
    """coord_ros's ``spin`` (rclpy 7.1.6's EventsExecutor.spin() fired no timer: it spins the
    events executor by ``spin_once``), and a ``Spinning`` thread stops when asked."""
    import threading
    from coord_ros.nodes.executor import spin, Spinning
    executor, node = ros
    n = node('ticker')
    ticks = []
    n.create_timer(0.01, lambda: ticks.append(time.monotonic()))
    stopped = threading.Event()
    threading.Timer(1.0, stopped.set).start()
    started = time.monotonic()
    spin(executor, stopped)
    assert 0.9 < time.monotonic() - started < 3.0
    # 100 Hz for 1 s; measured beside two busy processes: see the README's busy spreads
    assert len(ticks) > 50, len(ticks)
    spinning = Spinning(executor)
    count = len(ticks)
    time.sleep(0.5)
    spinning.stop()
    assert len(ticks) > count + 20
    assert not spinning._thread.is_alive()


def test_no_coord_ros_callback_is_a_coroutine_nor_a_guard_condition():
    """The events executor of rclpy 7.1.6 does not await ``async def`` callbacks (nor does
    its SingleThreadedExecutor for services) and refuses guard conditions: every timer,
    subscription and service callback of every coord_ros node, configured, is a plain
    function, and no node has a guard condition."""
    import inspect
    from rclpy.parameter import Parameter
    from coord_ros.nodes.kinds import KINDS, node_class
    from ros_helpers import SCEN
    context = private_context(13)
    scenarios = {'follower': 'three_unicycles_leader_follower', 'monitor':
                 'three_unicycles_leader_follower', 'coordinator': 'two_unicycles'}
    try:
        for kind in KINDS:
            params = [Parameter('autostart', value=False)]
            if kind in scenarios:
                params.append(Parameter('scenario_file',
                                        value=str(SCEN / f'{scenarios[kind]}.yaml')))
            if kind == 'follower':
                params.append(Parameter('vehicle_id', value='follower1'))
            node = node_class(kind)(context=context, parameter_overrides=params)
            node.trigger_configure()
            callbacks = ([t.callback for t in node.timers]
                         + [s.callback for s in node.subscriptions]
                         + [s.callback for s in node.services])
            assert len(callbacks) > 5, kind
            assert not list(node.guards), kind
            for cb in callbacks:
                assert not inspect.iscoroutinefunction(cb), (kind, cb)
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_a_callback_exception_reaches_the_caller(ros):
    executor, node = ros
    n = node('raiser')

    def boom():
        raise RuntimeError('boom from a timer')
    n.create_timer(0.001, boom)
    with pytest.raises(RuntimeError, match='boom from a timer'):
        spin_until(executor, lambda: False, timeout=5.0)


def test_destroyed_subscription_and_removed_node_are_dropped(ros):
    from std_msgs.msg import Int64
    executor, node = ros
    a, b = node('a'), node('b')
    got_b = []
    sub = b.create_subscription(Int64, 'n', lambda m: got_b.append(m.data), 10)
    pub = a.create_publisher(Int64, 'n', 10)
    assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
    pub.publish(Int64(data=1))
    assert spin_until(executor, lambda: got_b == [1])
    b.destroy_subscription(sub)
    assert spin_until(executor, lambda: pub.get_subscription_count() == 0)
    pub.publish(Int64(data=2))
    spin_until(executor, lambda: False, timeout=0.3)
    assert got_b == [1]
    executor.remove_node(a)
    fired = []
    a.create_timer(0.001, lambda: fired.append(1))
    spin_until(executor, lambda: False, timeout=0.2)
    assert fired == []                   # a is no longer spun
