"""Under a planner: vehicles whose nominal is ``nominal: topic`` take their planner's twist on
``nominal_cmd_vel`` and the distributed controller filters it. Planners written here drive two
robots straight at each other's starts; the filter keeps the pair apart at every state the
robots publish, the deadlock resolution turns the head-on commands so that they pass, and
both get home; a planner that stops publishing has its robot stop within the
``nominal_timeout`` plus a period. The robots are the package's simulated vehicle nodes; all
nodes run in this process, in a private domain with localhost-only discovery.
"""
from contextlib import contextmanager
import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import parse_scenario  # noqa: E402
from ros_helpers import (assert_bag_equals_sim, finished, private_context,  # noqa: E402
                         private_domain, start_bringup, wait_no_processes, within)
from standins import (Base, head_on_doc, Planner, RADIUS, straight_log,  # noqa: E402
                      unicycle_doc, UnicyclePlanner)

TIMEOUT = 0.3


@contextmanager
def running(offset, build):
    """The nodes ``build(context)`` makes and a ``probe`` node, in a private context
    (``private_context(offset)``): ``with running(k, build) as (nodes, probe, start):``;
    ``start()`` configures and activates the nodes and spins them with the probe on one
    executor. Every node and the context are gone afterwards."""
    from rclpy.lifecycle import TransitionCallbackReturn
    from coord_ros.nodes.executor import make_executor, Spinner
    context = private_context(offset)
    nodes, spinners = [], []
    try:
        nodes = build(context)
        probe = rclpy.create_node('probe', context=context)

        def start():
            executor = make_executor(context=context)
            for node in (*nodes, probe):
                executor.add_node(node)
            for node in nodes:
                assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
                assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
            spinners.append(Spinner(executor))
        yield nodes, probe, start
    finally:
        for spinner in spinners:
            spinner.stop()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)


def goals_of(doc):
    """Each robot's goal: the start opposite its own (its planner drives straight at it)."""
    return {v['id']: (-v['initial'][0], -v['initial'][1]) for v in doc['vehicles']}


def test_a_goal_set_during_the_run_counts_in_its_progress():
    """The run's progress (what its summary and exit code read) counts a goal a controller
    reports, set over goal_pose, beside the scenario's: reached, or not."""
    from coord_ros.nodes.supervisor import distributed_progress
    task = parse_scenario(head_on_doc(2)).task                  # no goal in the scenario
    assert distributed_progress(task, {})['goals_total'] == '0'
    reports = {'r0': {'goal': 'yes', 'goal_reached_at': ''}, 'r1': {'goal': ''}}
    progress = distributed_progress(task, reports)
    assert (progress['goals_reached'], progress['goals_total']) == ('0', '1')
    reports['r0']['goal_reached_at'] = '4.250'
    progress = distributed_progress(task, reports)
    assert (progress['goals_reached'], progress['goals_total']) == ('1', '1')
    assert progress['last_time_reached'] == '4.25'


@pytest.mark.parametrize('n, distributed', [(2, True), (2, False)],
                         ids=['two-distributed', 'two-coordinator'])
def test_robots_under_head_on_planners_pass_and_a_silent_planner_stops_its_robot(
        tmp_path, n, distributed):
    """``n`` robots whose planners drive each straight at the start opposite its own: every
    pair of states heard keeps 0.3 m, every robot gets home (the resolution turns the
    planners' head-on commands); then one planner, while its robot drives, goes silent, and
    the robot stops within ``nominal_timeout`` plus a period. With each vehicle's own
    controller (distributed) and with one coordinator for all."""
    import yaml
    from coord_ros.nodes.kinds import compose
    from coord_ros.orchestration.graph import node_specs
    doc = head_on_doc(n)
    if not distributed:
        doc['controller'] = {'deadlock': 'resolve'}
    path = tmp_path / 'under_a_planner.yaml'
    path.write_text(yaml.safe_dump(doc))
    scenario = parse_scenario(doc)
    specs = [s for s in node_specs(scenario, str(path))
             if s.kind in ('vehicle', 'distributed', 'coordinator')]
    with running(53 + n + 3 * distributed, lambda c: compose(specs, context=c)) as (
            nodes, probe, start):
        for node in nodes:
            if node.get_name() in ('controller', 'coordinator'):
                node.set_parameters([rclpy.parameter.Parameter('nominal_timeout',
                                                               value=TIMEOUT)])
        planner = Planner(probe, goals_of(doc))
        start()
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not planner.home():
            time.sleep(0.1)
        track = list(planner.track)
        assert planner.home(), f'not home: {planner.xy}'
        ids = sorted(planner.goals)
        closest = min(math.dist(xy[a], xy[b]) for xy in track
                      for i, a in enumerate(ids) for b in ids[i + 1:])
        # every pair of states heard (at most one robot period apart) keeps 0.3 m
        assert within(f'closest pair of {n} under head-on planners [m]', closest, 0.3 - 0.02)
        # a planner that goes silent while its robot drives: the robot stops
        planner.goals['r0'] = tuple(doc['vehicles'][0]['initial'])
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and planner.speed['r0'] <= 0.2:
            time.sleep(0.05)
        assert planner.speed['r0'] > 0.2
        planner.silent.add('r0')
        time.sleep(0.2)                       # (a command being sent is sent)
        last = planner.sent['r0']
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and planner.speed['r0'] > 1e-9:
            time.sleep(0.01)
        assert planner.speed['r0'] <= 1e-9
        # from its last command's stamp (the nodes' own clocks, so a test thread that lags
        # on a busy machine does not count): its controller commands zero within the
        # timeout and a control period (0.05 s), and its robot is at rest a period later
        zeroed = min(t for t, u in planner.commanded['r0'] if t > last and u <= 1e-9) - last
        stopped = min(t for t, v in planner.speeds['r0'] if t > last and v <= 1e-9) - last
        assert within('zero command after the planner went silent [s]', zeroed, TIMEOUT,
                      TIMEOUT + 0.05 + 0.05)
        assert within('stop after the planner went silent [s]', stopped, 0.0, TIMEOUT + 0.2)


@pytest.mark.parametrize('distributed', [True, False], ids=['distributed', 'coordinator'])
def test_a_goal_pose_drives_a_robot_there_and_a_goal_inside_an_obstacle_is_refused(
        tmp_path, distributed):
    """A ``goal_pose`` (``PoseStamped``, what RViz's goal tool sends) makes a robot's nominal
    the go-to-point law to it: the robot gets there and its latched ``goal_status`` reads
    SUCCEEDED; a goal inside an obstacle's clearance is refused (ABORTED), and the robot
    keeps the goal it had."""
    import yaml
    from action_msgs.msg import GoalStatus
    from geometry_msgs.msg import PoseStamped
    from coord_ros.nodes.base import LATCHED_QOS
    from coord_ros.nodes.kinds import compose
    from coord_ros.orchestration.graph import node_specs
    doc = head_on_doc(2)
    doc['obstacles'] = [{'name': 'pillar', 'circle': {'center': [0.0, 1.0], 'radius': 0.2}}]
    if not distributed:
        doc['controller'] = {'deadlock': 'resolve'}
    path = tmp_path / 'goals.yaml'
    path.write_text(yaml.safe_dump(doc))
    specs = [s for s in node_specs(parse_scenario(doc), str(path))
             if s.kind in ('vehicle', 'distributed', 'coordinator')]
    with running(61 + distributed, lambda c: compose(specs, context=c)) as (
            nodes, probe, start):
        planner = Planner(probe, {'r0': (0.0, 0.0), 'r1': (0.0, 0.0)})
        planner.silent |= {'r0', 'r1'}            # no commands: both hold still
        statuses = []
        probe.create_subscription(GoalStatus, '/r0/goal_status',
                                  lambda msg: statuses.append(msg.status), LATCHED_QOS)
        goal = probe.create_publisher(PoseStamped, '/r0/goal_pose', 10)
        start()

        def send(x, y):
            msg = PoseStamped()
            msg.header.frame_id = 'map'
            msg.pose.position.x, msg.pose.position.y = x, y
            deadline = time.monotonic() + 10.0
            while goal.get_subscription_count() < 1 and time.monotonic() < deadline:
                time.sleep(0.05)
            goal.publish(msg)

        def wait(condition, timeout):
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and not condition():
                time.sleep(0.05)
            return condition()
        assert wait(lambda: len(planner.xy) == 2, 10.0)
        send(-1.0, 0.8)
        assert wait(lambda: GoalStatus.STATUS_SUCCEEDED in statuses, 20.0), statuses
        # within the goal tolerance (0.05 m) as the controller saw it, the state it
        # predicted to its control time; the last state heard here is up to a period off
        assert math.dist(planner.xy['r0'], (-1.0, 0.8)) <= 0.05 + 0.5 * 0.05
        assert statuses[0] == GoalStatus.STATUS_EXECUTING
        assert math.dist(planner.xy['r1'], (RADIUS, 0.0)) <= 1e-6     # no command: still
        send(0.05, 1.0)                              # inside the pillar's clearance
        assert wait(lambda: statuses[-1] == GoalStatus.STATUS_ABORTED, 5.0), statuses
        time.sleep(0.5)
        assert math.dist(planner.xy['r0'], (-1.0, 0.8)) <= 0.05


def test_the_safety_layer_starts_one_controller_per_robot_and_refuses_in_one_line(tmp_path):
    """``safety_layer.launch.py``'s nodes: one autostarted ``distributed_node`` per vehicle
    (or per vehicle named), on odometry; a scenario it cannot serve is refused in one line."""
    import yaml
    from coord_ros.core.errors import CoordError
    from coord_ros.launching import safety_layer_nodes, SAFETY_ARGUMENTS
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump(unicycle_doc(3)))
    config = {name: default for name, default, _ in SAFETY_ARGUMENTS}
    nodes, level, discovery = safety_layer_nodes({**config, 'scenario': str(path)})
    assert [ns for ns, _, _ in nodes] == ['/r0', '/r1', '/r2'] and discovery == 'SUBNET'
    assert all(p['autostart'] and p['state_source'] == 'odometry' and p['vehicle_id'] == ns[1:]
               and p['nominal_timeout'] == 0.5 for ns, p, _ in nodes)
    nodes, _, _ = safety_layer_nodes({**config, 'scenario': str(path), 'vehicles': 'r1',
                                      'namespace': 'fleetA'})
    assert [ns for ns, _, _ in nodes] == ['/fleetA/r1']
    for change, says in (({'vehicles': 'r9'}, "no vehicle 'r9'"),
                         ({'nominal_timeout': '0'}, 'seconds > 0'),
                         ({'state_source': 'gps'}, 'one of odometry, coord')):
        with pytest.raises(CoordError, match=says):
            safety_layer_nodes({**config, 'scenario': str(path), **change})
    doc = head_on_doc(2)                       # single integrators: odometry has no vx, vy
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(CoordError, match='state_source odometry'):
        safety_layer_nodes({**config, 'scenario': str(path)})
    doc['controller'] = {}
    doc['vehicles'] = unicycle_doc(2)['vehicles']
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(CoordError, match='distributed: true'):
        safety_layer_nodes({**config, 'scenario': str(path)})


@pytest.mark.parametrize('n', [2, 8])
def test_the_safety_layer_between_planners_and_bases_passes_head_on_robots(tmp_path, n):
    """``n`` robots whose bases (Odometry out, cmd_vel in) and planners (straight at the start
    opposite) are written here, with only the safety layer's controllers between them
    (state_source odometry, as ``safety_layer.launch.py`` starts them): every pair of poses
    keeps 0.3 m and every robot gets within 0.1 m of its goal."""
    import yaml
    from rclpy.parameter import Parameter
    from coord_ros.launching import safety_layer_nodes, SAFETY_ARGUMENTS
    from coord_ros.nodes.distributed_node import DistributedNode
    doc = unicycle_doc(n)
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump(doc))
    config = {name: default for name, default, _ in SAFETY_ARGUMENTS}
    specs, _, _ = safety_layer_nodes({**config, 'scenario': str(path)})

    def build(context):                  # built here with their parameters, unstarted
        return [DistributedNode(namespace=namespace, context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in {**params, 'autostart': False}.items()])
            for namespace, params, _ in specs]
    with running(67 + n, build) as (nodes, world, start):
        bases = {v['id']: Base(world, v['id'], v['initial']) for v in doc['vehicles']}
        goals = {v: (-b.pose[0], -b.pose[1]) for v, b in bases.items()}
        UnicyclePlanner(world, bases, goals)
        start()
        closest, deadline = math.inf, time.monotonic() + 60.0
        ids = sorted(bases)
        while time.monotonic() < deadline:
            xy = {v: tuple(bases[v].pose[:2]) for v in ids}
            closest = min(closest, min(math.dist(xy[a], xy[b]) for i, a in enumerate(ids)
                                       for b in ids[i + 1:]))
            if all(math.dist(xy[v], goals[v]) <= 0.1 for v in ids):
                break
            time.sleep(0.02)
        assert all(math.dist(bases[v].pose[:2], goals[v]) <= 0.1 for v in ids), \
            {v: bases[v].pose for v in ids}
        assert within(f'closest pair of {n} bases under the safety layer [m]', closest,
                      0.3 - 0.02)


@pytest.mark.parametrize('distributed', [True, False], ids=['distributed', 'coordinator'])
def test_lockstep_with_played_commands_equals_coord_sim_replaying_them(tmp_path, distributed):
    """``coord bringup --lockstep --commands log.csv`` plays a recorded planner's commands to
    the controllers one per tick; the recorded run equals ``coord sim --commands`` of the
    same log to 1e-9 at every step, the commands' staleness (the log ends at 3 s) included,
    with each vehicle's own controller and with one coordinator; the bag records the
    commands, and replayed from it the run is the same again."""
    import yaml
    from coord_ros.core.commands import read_command_log
    from coord_ros.core.simulation import Simulator
    doc = head_on_doc(2)
    doc['duration'] = 5.0
    if not distributed:
        doc['controller'] = {'deadlock': 'resolve'}
    path = tmp_path / 'head_on.yaml'
    path.write_text(yaml.safe_dump(doc))
    log = tmp_path / 'commands.csv'
    log.write_text('t,vehicle,linear_x,linear_y,angular_z\n' + ''.join(
        f'{t!r},{vid},{lx!r},{ly!r},{az!r}\n'
        for t, vid, lx, ly, az in straight_log(doc, until=3.0)))
    domain = private_domain(71 + distributed)
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(path, domain, '--lockstep', '--commands', log,
                                       '--command-timeout', 0.3, '--record', bag),
                         timeout=300)
    assert wait_no_processes(domain) == []
    assert code == 0, out
    scenario = parse_scenario(doc)
    sim = Simulator(scenario.task, scenario.options, scenario.dt,
                    commands=read_command_log(log, scenario.task), command_timeout=0.3)
    rec = sim.run(int(round(5.0 / scenario.dt)))
    assert_bag_equals_sim(bag, scenario, rec, steps=100, velocities=True)
    # the bag holds the commands as played: replayed from it, the same run again
    from coord_ros.bag import read_command_bag
    again = Simulator(scenario.task, scenario.options, scenario.dt,
                      commands=read_command_bag(bag, scenario.task), command_timeout=0.3)
    assert_bag_equals_sim(bag, scenario, again.run(100), steps=100, velocities=True)
    # the commands drove them, and stopped them once the log had ended
    assert rec.states[60, 0] > -RADIUS + 0.5 and np.allclose(rec.inputs[70:], 0.0)


def test_a_followers_planner_commands_it_and_a_silent_one_stops_it(tmp_path):
    """A follower of a tree with ``nominal: topic``: its follower node filters its planner's
    twist instead of pursuing its leader (where no row binds, the command goes through as
    asked), and with the planner silent its command is zero within the timeout; a
    ``goal_pose`` then sets the go-to-point law, which drives it (EXECUTING)."""
    import yaml
    from geometry_msgs.msg import TwistStamped
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from action_msgs.msg import GoalStatus
    from geometry_msgs.msg import PoseStamped
    from coord_ros.core.models import Unicycle
    from coord_ros.nodes import conversions as cv
    from coord_ros.nodes.base import LATCHED_QOS
    from coord_ros.nodes.follower_node import FollowerNode
    doc = {'name': 'tree', 'graph': 'leader_follower', 'dt': 0.05, 'duration': 0.0,
           'vehicles': [
               {'id': 'lead', 'model': 'unicycle', 'initial': [0.0, 0.0, 0.0],
                'reference': {'v': '0', 'omega': '0'}},
               {'id': 'f', 'model': 'unicycle', 'leader': 'lead', 'initial': [-1.5, 0.0, 1.5708],
                'limits': {'v': [-0.5, 0.5], 'omega': [-2, 2]}, 'nominal': 'topic'}],
           'constraints': [{'type': 'distance_band', 'between': ['lead', 'f'],
                            'lower': 0.5, 'upper': 3.0}]}
    path = tmp_path / 'tree.yaml'
    path.write_text(yaml.safe_dump(doc))

    def build(context):
        return [FollowerNode(namespace='/f', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(path)), Parameter('autostart', value=False),
            Parameter('nominal_timeout', value=TIMEOUT)])]
    with running(73, build) as ((follower,), probe, start):
        model, cmds = Unicycle(), []
        states = {v: probe.create_publisher(JointState, f'/{v}/state', 10) for v in ('lead', 'f')}
        nominal = probe.create_publisher(TwistStamped, '/f/nominal_cmd_vel', 10)
        probe.create_subscription(TwistStamped, '/f/cmd_vel', lambda m: cmds.append(
            (time.monotonic(), m.twist.linear.x, m.twist.angular.z)), 100)
        sending = {'on': True}

        def tick():
            now = probe.get_clock().now().nanoseconds
            for vid, p in (('lead', [0.0, 0.0, 0.0]), ('f', [-1.5, 0.0, 1.5708])):
                states[vid].publish(cv.state_message(model, np.array(p), np.zeros(3), now,
                                                     'map'))
            if sending['on']:
                msg = TwistStamped()
                msg.header.stamp = probe.get_clock().now().to_msg()
                msg.twist.linear.x, msg.twist.angular.z = 0.2, 0.3
                nominal.publish(msg)
        probe.create_timer(0.05, tick)
        start()
        time.sleep(2.0)
        recent = [c for c in cmds if c[0] > time.monotonic() - 0.5]
        assert recent and all(math.isclose(v, 0.2, abs_tol=1e-6) and
                              math.isclose(w, 0.3, abs_tol=1e-6) for _, v, w in recent), recent
        sending['on'] = False
        silent = time.monotonic()
        time.sleep(TIMEOUT + 0.5)
        late = [c for c in cmds if c[0] > silent + TIMEOUT + 0.2]
        assert late and all(abs(v) <= 1e-9 and abs(w) <= 1e-9 for _, v, w in late), late
        assert follower.status == 'no command' and 'no nominal command' in follower.reason
        # a goal_pose: the follower drives to it (the go-to-point law) and reports it
        statuses = []
        probe.create_subscription(GoalStatus, '/f/goal_status',
                                  lambda msg: statuses.append(msg.status), LATCHED_QOS)
        goal = probe.create_publisher(PoseStamped, '/f/goal_pose', 10)
        while goal.get_subscription_count() < 1:
            time.sleep(0.05)
        msg = PoseStamped()
        msg.pose.position.x, msg.pose.position.y = -1.5, 1.0
        goal.publish(msg)
        time.sleep(1.0)
        assert statuses == [GoalStatus.STATUS_EXECUTING] and follower.goal == (-1.5, 1.0)
        moving = [c for c in cmds if c[0] > time.monotonic() - 0.3]
        assert moving and all(abs(w) > 0.1 or v > 0.1 for _, v, w in moving), moving


def test_nominal_source_makes_a_vehicle_take_commands_whatever_the_scenario_says(tmp_path):
    """``nominal_source: topic`` on a vehicle's controller: its planner's twist is its nominal
    though the scenario gives it a goal (across, to the other side; the command sends it
    up)."""
    import yaml
    from geometry_msgs.msg import TwistStamped
    from coord_ros.nodes.kinds import compose
    from coord_ros.orchestration.graph import node_specs
    doc = head_on_doc(2)
    doc['vehicles'][0]['nominal'] = {'goal': [RADIUS, 0.0]}      # r0: to r1's side
    doc['vehicles'][1]['nominal'] = {'goal': [RADIUS, 0.0]}      # r1: where it is
    path = tmp_path / 'goals.yaml'
    path.write_text(yaml.safe_dump(doc))
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({'/r0/controller': {'ros__parameters': {
        'nominal_source': 'topic'}}}))
    specs = [s for s in node_specs(parse_scenario(doc), str(path))
             if s.kind in ('vehicle', 'distributed')]
    with running(79, lambda c: compose(specs, [params], context=c)) as (nodes, probe, start):
        planner = Planner(probe, {'r0': (0.0, 0.0), 'r1': (0.0, 0.0)})
        planner.silent |= {'r0', 'r1'}          # r0's commands come from command() below
        up = probe.create_publisher(TwistStamped, '/r0/nominal_cmd_vel', 10)

        def command():
            msg = TwistStamped()
            msg.header.stamp = probe.get_clock().now().to_msg()
            msg.twist.linear.y = 0.3
            up.publish(msg)
        probe.create_timer(0.05, command)
        start()
        time.sleep(2.0)
        x, y = planner.xy['r0']
        assert y > 0.3 and abs(x + RADIUS) < 0.01, planner.xy       # up, not to its goal
