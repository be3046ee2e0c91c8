# Paper Sec. VI-B, case (a): two unicycles keep a constant distance (equality) and a bounded
# heading difference (inequality), decided together on an undirected graph (Theorem 2).
name: two_unicycles
description: >
  Two unicycles, distance |a_12| = 1.5 (Phi1) and heading band |theta_1 - theta_2| <= 0.5
  (I2). Vehicle 1 wants to weave, vehicle 2 to drive straight; the centralized QP finds the
  admissible motion closest to both wishes.
graph: undirected
dt: 0.01
duration: 15.0
controller: {mode: barrier, alpha: 5.0, margin: 0.001, drift_gain: 10.0}
vehicles:
  - id: uni1
    model: unicycle
    initial: [0.0, 0.0, 0.0]
    nominal: {v: "1.0", omega: "1.2*sin(0.8*t)"}
    limits: {v: [-3.0, 3.0], omega: [-3.0, 3.0]}
  - id: uni2
    model: unicycle
    initial: [0.6, -1.374772708486752, 0.2]
    nominal: {v: "1.0", omega: "0.0"}
    limits: {v: [-3.0, 3.0], omega: [-3.0, 3.0]}
constraints:
  - {type: distance, name: distance_12, between: [uni1, uni2], distance: 1.5}
  - {type: heading_band, name: heading_12, between: [uni1, uni2], lower: -0.5, upper: 0.5}
