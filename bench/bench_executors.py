"""The executors against each other, in one run (issue 17): coord_ros's ``LeanExecutor`` and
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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--reps', type=int, default=3)
    parser.add_argument('--duration', type=float, default=10.0)
    args = parser.parse_args()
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
    print(json.dumps(result))


if __name__ == '__main__':
    main()
