"""LeanExecutor: what rclpy's executors do, with a persistent wait set; the behaviour tests
run on rclpy's events and single-threaded executors too (``--executor``).

Nodes run in this test's process, in a private domain, localhost only.
"""
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import private_context  # noqa: E402


@pytest.fixture(params=['lean', 'events', 'single'])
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
    """A guard condition fires on LeanExecutor and the single-threaded executor; rclpy 7.1.6's
    events executor refuses one with an error (coord_ros's nodes create none)."""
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


def lean_only(executor):
    """Coroutine callbacks: LeanExecutor awaits them; rclpy 7.1.6's events executor does not
    (nor its SingleThreadedExecutor for services), and coord_ros's nodes use none."""
    from coord_ros.nodes.executor import LeanExecutor
    if not isinstance(executor, LeanExecutor):
        pytest.skip('coroutine callbacks: LeanExecutor only (BENCHMARKS.md)')


def test_coroutine_callbacks_and_tasks_run(ros):
    from std_msgs.msg import String
    executor, node = ros
    lean_only(executor)
    n = node('coro')
    seen = []

    async def on_msg(msg):
        seen.append(msg.data)
    n.create_subscription(String, 'words', on_msg, 10)
    pub = n.create_publisher(String, 'words', 10)
    assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
    pub.publish(String(data='hello'))
    task = executor.create_task(lambda: 42)
    assert spin_until(executor, lambda: seen == ['hello'] and task.done())
    assert task.result() == 42


def test_a_coroutine_service_callback_that_awaits_a_client_answers(ros):
    """An ``async def`` service callback that awaits another service (in the same executor)
    answers once it returns (it had been sent as a coroutine object)."""
    from rcl_interfaces.srv import GetParameters
    from std_srvs.srv import Trigger
    executor, node = ros
    lean_only(executor)
    server, relay, caller = node('server'), node('relay'), node('caller')
    server.declare_parameter('gain', 2.5)
    inner = relay.create_client(GetParameters, '/server/get_parameters')

    async def relay_gain(request, response):
        got = await inner.call_async(GetParameters.Request(names=['gain']))
        response.success, response.message = True, f'gain {got.values[0].double_value}'
        return response
    relay.create_service(Trigger, '/relay/gain', relay_gain)
    client = caller.create_client(Trigger, '/relay/gain')
    assert spin_until(executor, lambda: client.service_is_ready() and inner.service_is_ready())
    future = client.call_async(Trigger.Request())
    executor.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.done() and future.result().message == 'gain 2.5'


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


@pytest.mark.parametrize('kind', ['lean', 'events', 'single'])
def test_a_spinner_runs_callbacks_and_stops_at_once(kind):
    """``Spinner`` (what coord bringup and the manager spin on): callbacks run in its thread,
    and ``stop()`` ends it well within its 2 s join, the events executor included (its
    ``shutdown()`` alone left the ``spin_once`` loop running until the join timed out)."""
    from coord_ros.nodes.executor import make_executor, Spinner
    context = private_context(15)
    executor = make_executor(kind, context)
    node = rclpy.create_node('spun', context=context)
    ticks = []
    node.create_timer(0.01, lambda: ticks.append(1))
    executor.add_node(node)
    try:
        spinner = Spinner(executor)
        deadline = time.monotonic() + 10.0
        while len(ticks) < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(ticks) >= 5
        start = time.monotonic()
        spinner.stop()
        assert not spinner.thread.is_alive()
        assert time.monotonic() - start < 1.5
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_the_lean_executor_drains_a_deep_queue_in_one_iteration():
    """A deep queue (the supervisor's ``/diagnostics``) filled while nothing spun is taken
    whole in one iteration; a shallow one (a state topic's) keeps one message a wait, in
    order. Taken one a wait, a backlog built while the process was starved never caught up."""
    from std_msgs.msg import Int64
    from coord_ros.nodes.executor import DRAIN_DEPTH, make_executor
    context = private_context(18)
    executor = make_executor('lean', context)
    a = rclpy.create_node('talker', context=context)
    b = rclpy.create_node('listener', context=context)
    executor.add_node(a)
    executor.add_node(b)
    try:
        deep, shallow = [], []
        b.create_subscription(Int64, 'deep', lambda m: deep.append(m.data), 4 * DRAIN_DEPTH)
        b.create_subscription(Int64, 'shallow', lambda m: shallow.append(m.data), DRAIN_DEPTH)
        pub_deep = a.create_publisher(Int64, 'deep', 4 * DRAIN_DEPTH)
        pub_shallow = a.create_publisher(Int64, 'shallow', DRAIN_DEPTH)
        assert spin_until(executor, lambda: pub_deep.get_subscription_count() == 1
                          and pub_shallow.get_subscription_count() == 1)
        for i in range(3 * DRAIN_DEPTH):
            pub_deep.publish(Int64(data=i))
        for i in range(DRAIN_DEPTH):
            pub_shallow.publish(Int64(data=i))
        time.sleep(0.5)                 # every message in the readers' queues
        executor.spin_once(timeout_sec=1.0)
        assert deep == list(range(3 * DRAIN_DEPTH))
        assert shallow == [0]
        assert spin_until(executor, lambda: len(shallow) == DRAIN_DEPTH)
        assert shallow == list(range(DRAIN_DEPTH))
    finally:
        executor.shutdown()
        a.destroy_node()
        b.destroy_node()
        rclpy.shutdown(context=context)
