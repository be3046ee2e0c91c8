"""LeanExecutor: what rclpy's executors do, with a persistent wait set.

Nodes run in this test's process, in a private domain, localhost only.
"""
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import private_context  # noqa: E402


@pytest.fixture()
def ros():
    from coord_ros.nodes.executor import LeanExecutor
    context = private_context(12)
    executor = LeanExecutor(context=context)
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


def test_coroutine_callbacks_and_tasks_run(ros):
    from std_msgs.msg import String
    executor, node = ros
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
