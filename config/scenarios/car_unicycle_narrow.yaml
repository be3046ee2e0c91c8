# Paper Sec. VI-F: a car-like leader (wheelbase 0.5 m) on a reference trajectory and a unicycle
# follower in an extremely narrow feasible region: distance band [1, 1.1] m and visibility
# within 0.05 rad (cos(0.05) = 0.99875 <= <a, b>/|a|, corrections item 6). The barrier gain is high
# (alpha dt = 0.6) and the margin below (1 - cos 0.05)|a| = 1.2e-3 m, or the cone would be empty.
name: car_unicycle_narrow
description: >
  Car leader with v = 2 sin t, steer_rate = 2 cos 2t (time-varying equalities); unicycle
  follower keeping 1 <= |a| <= 1.1 and cos(0.05)|a| <= <a, b_2> (Theorem 3).
graph: leader_follower
dt: 0.01
duration: 20.0
controller: {mode: barrier, alpha: 60.0, margin: 0.0008, drift_gain: 5.0}
vehicles:
  - id: car
    model: car
    wheelbase: 0.5
    initial: [0.0, 0.0, 0.0, 0.0]
    reference: {v: "2*sin(t)", steer_rate: "2*cos(2*t)"}
  - id: follower
    model: unicycle
    leader: car
    initial: [-1.05, 0.0, 0.0]
    limits: {v: [-6.0, 6.0], omega: [-20.0, 20.0]}
constraints:
  - {type: distance_band, name: band, between: [car, follower], lower: 1.0, upper: 1.1}
  - {type: visibility, name: view, target: car, observer: follower, angle: 0.05}
