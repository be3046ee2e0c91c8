# Paper Sec. VI-E: one leader on a reference trajectory, two unicycle followers that keep
# a distance band [1, 2] m to the leader and keep it within +-0.4 rad of their heading.
name: three_unicycles_leader_follower
description: >
  Leader-follower tree of three unicycles (Theorem 3). The leader follows v = 2 sin t,
  omega = 2 cos 2t as time-varying equalities; each follower keeps the distance band
  1 <= |a| <= 2 and the visibility cone cos(0.4)|a| <= <a, b_j> towards the leader.
graph: leader_follower
dt: 0.01
duration: 20.0
controller:
  mode: barrier
  alpha: 5.0
  margin: 0.001
  drift_gain: 5.0
  solver: auto
  pursuit: {position: 1.0, heading: 2.0}
vehicles:
  - id: leader
    model: unicycle
    initial: [0.0, 0.0, 0.0]
    reference: {v: "2*sin(t)", omega: "2*cos(2*t)"}
  - id: follower1
    model: unicycle
    leader: leader
    initial: [-1.5, 0.5, -0.32175]
    limits: {v: [-5.0, 5.0], omega: [-8.0, 8.0]}
  - id: follower2
    model: unicycle
    leader: leader
    initial: [-1.5, -0.5, 0.32175]
    limits: {v: [-5.0, 5.0], omega: [-8.0, 8.0]}
constraints:
  - {type: distance_band, name: band_1, between: [leader, follower1], lower: 1.0, upper: 2.0}
  - {type: distance_band, name: band_2, between: [leader, follower2], lower: 1.0, upper: 2.0}
  - {type: visibility, name: view_1, target: leader, observer: follower1, angle: 0.4}
  - {type: visibility, name: view_2, target: leader, observer: follower2, angle: 0.4}
