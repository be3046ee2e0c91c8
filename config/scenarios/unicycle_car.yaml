# Paper Sec. VI-D, case (c): a unicycle and a car-like vehicle keep a constant distance and a
# bounded heading difference; the car's steering angle is bounded too.
name: unicycle_car
description: >
  A unicycle and a kinematic car (wheelbase 1 m, |phi| <= 0.6 rad) keep |a_12| = 2 and
  |theta_1 - theta_2| <= 0.6 rad, decided together on an undirected graph.
graph: undirected
dt: 0.01
duration: 15.0
controller: {mode: barrier, alpha: 5.0, margin: 0.001, drift_gain: 10.0}
vehicles:
  - id: uni
    model: unicycle
    initial: [0.0, 2.0, 0.0]
    nominal: {v: "1.0", omega: "0.5*sin(0.4*t)"}
    limits: {v: [-3.0, 3.0], omega: [-3.0, 3.0]}
  - id: car
    model: car
    wheelbase: 1.0
    initial: [0.0, 0.0, 0.0, 0.0]
    nominal: {v: "1.0", steer_rate: "0.0"}
    limits: {v: [-3.0, 3.0], steer_rate: [-2.0, 2.0]}
    state_limits: {phi: [-0.6, 0.6]}
constraints:
  - {type: distance, name: distance_12, between: [uni, car], distance: 2.0}
  - {type: heading_band, name: heading_12, between: [uni, car], lower: -0.6, upper: 0.6}
