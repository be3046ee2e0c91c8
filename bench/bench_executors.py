"""The executors against each other, in one run: coord_ros's ``LeanExecutor`` and
rclpy 7.1.6's ``SingleThreadedExecutor`` and ``experimental.EventsExecutor``, on the
three-unicycle graph. Needs rclpy. Prints a table, then one JSON object.

    python bench/bench_executors.py [--reps N] [--duration S]

For each executor, ``--reps`` rounds (the executors alternate within a round, so that a
machine's load falls on all of them alike):

* lock-step speed, composed (every node on one executor) and one process per robot (each robot
  process and coord bringup's own on the executor): simulated seconds per wall second;
* lock-step latency (processes): a leader state to the follower's command of the same step;
* free-running latency (processes): the age of the newest leader state when the follower's
  command is stamped.

Medians over the rounds (of each round's median for latencies).

Then, once per executor, the restart check of ``test_ros_faults`` (a follower and its vehicle
on the executor; the vehicle removed, destroyed and replaced by a new one while the executor
keeps spinning): how many times the new vehicle's timer fired in 1.5 s at 100 Hz. rclpy
7.1.6's events executor fired it 0 times here, which is why it is not the default.
"""
import argparse
import json
import statistics

from bench_ros import bringup, latency_free, latency_lockstep, pct, Probe, steps_and_time

EXECUTORS = ('lean', 'single', 'events')
THREE = 'three_unicycles_leader_follower.yaml'


def one_round(executor, dur):
    row = {}
    out, _ = bringup(THREE, '--lockstep', '--composed', '--executor', executor,
                     '--duration', dur)
    steps, wall = steps_and_time(out)
    row['lockstep_composed_speed'] = (steps - 1) * 0.01 / wall
    probe = Probe()
    out, _ = bringup(THREE, '--lockstep', '--executor', executor, '--duration', dur)
    lat = latency_lockstep(probe)
    probe.close()
    steps, wall = steps_and_time(out)
    row['lockstep_processes_speed'] = (steps - 1) * 0.01 / wall
    row['lockstep_latency_ms_median'] = pct(lat, 50)
    probe = Probe()
    out, _ = bringup(THREE, '--executor', executor, '--duration', dur)
    lat = latency_free(probe)
    probe.close()
    row['free_running_latency_ms_median'] = pct(lat, 50)
    row['free_running_latency_ms_p99'] = pct(lat, 99)
    return row


def restart_check(kind, seconds=1.5):
    """Ticks of a vehicle node added to a spinning executor in place of a destroyed one."""
    import sys
    import time
    from pathlib import Path
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.vehicle_node import VehicleNode
    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root / 'test'))
    from ros_helpers import follower_graph, private_context
    context = private_context(41)
    follower, old, probe, executor = follower_graph(context, kind)
    leader = probe.create_publisher(JointState, '/leader/state', 10)
    errors = []

    def spin():
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                executor.spin_once(timeout_sec=0.005)
            except Exception as exc:          # e.g. a callback of the destroyed node
                errors.append(type(exc).__name__)
            msg = JointState()
            msg.header.stamp = probe.get_clock().now().to_msg()
            msg.position, msg.velocity = [0.0, 0.0, 0.0], [0.5, 0.0, 0.0]
            leader.publish(msg)
    spin()
    executor.remove_node(old)
    old.destroy_node()
    new = VehicleNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('initial_state', value=[-1.2, -0.3, 0.2])])
    ticks = [0]
    on_timer = new.on_timer

    def counted():
        ticks[0] += 1
        on_timer()
    new.on_timer = counted
    executor.add_node(new)
    spin()
    executor.shutdown()
    for node in (follower, new, probe):
        node.destroy_node()
    rclpy.shutdown(context=context)
    return {'new_vehicle_ticks': ticks[0], 'of': round(seconds * new.rate),
            'callback_errors': len(errors)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--reps', type=int, default=3)
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--restart-only', action='store_true',
                        help='only the restart check')
    args = parser.parse_args()
    if args.restart_only:
        print(json.dumps({e: restart_check(e) for e in EXECUTORS}))
        return
    rounds = {e: [] for e in EXECUTORS}
    for r in range(args.reps):
        for e in EXECUTORS:
            rounds[e].append(one_round(e, args.duration))
            print(f'round {r + 1}/{args.reps} {e}: {rounds[e][-1]}', flush=True)
    result = {e: {k: round(statistics.median(row[k] for row in rows), 3)
                  for k in rows[0]} for e, rows in rounds.items()}
    for e in EXECUTORS[1:]:
        result[f'lean_over_{e}'] = {
            'lockstep_composed_speed': round(result['lean']['lockstep_composed_speed']
                                             / result[e]['lockstep_composed_speed'], 2),
            'lockstep_processes_speed': round(result['lean']['lockstep_processes_speed']
                                              / result[e]['lockstep_processes_speed'], 2)}
    print(f'executors ({args.reps} rounds of {args.duration:g} s, medians)')
    for key, value in result.items():
        print(f'  {key}: {value}')
    result['restart_check'] = {e: restart_check(e) for e in EXECUTORS}
    print(f'  restart_check: {result["restart_check"]}')
    print(json.dumps(result))


if __name__ == '__main__':
    main()
