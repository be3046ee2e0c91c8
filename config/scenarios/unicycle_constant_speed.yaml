# Paper Sec. VI-C, case (b): vehicle 1 has a constant speed, vehicle 2 is a unicycle; they keep
# a constant distance, and vehicle 2 keeps vehicle 1 in its visibility cone, which also keeps
# the configuration away from the singular direction <a_12, b_2> = 0 (Remark singB).
name: unicycle_constant_speed
description: >
  A constant-speed vehicle (v = 1 m/s, steering only) and a unicycle keep |a_12| = 1.5 and
  cos(0.5)|a_12| <= <a_12, b_2> (vehicle 2 sees vehicle 1), on an undirected graph.
graph: undirected
dt: 0.01
duration: 15.0
controller: {mode: barrier, alpha: 5.0, margin: 0.001, drift_gain: 10.0}
vehicles:
  - id: cruiser
    model: constant_speed
    speed: 1.0
    initial: [1.5, 0.0, 0.0]
    nominal: {omega: "0.6*sin(0.5*t)"}
    limits: {omega: [-3.0, 3.0]}
  - id: chaser
    model: unicycle
    initial: [0.0, 0.0, 0.0]
    nominal: {v: "1.0", omega: "0.0"}
    limits: {v: [-4.0, 4.0], omega: [-4.0, 4.0]}
constraints:
  - {type: distance, name: distance_12, between: [cruiser, chaser], distance: 1.5}
  - {type: visibility, name: view_21, target: cruiser, observer: chaser, angle: 0.5}
