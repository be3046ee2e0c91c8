name: doorway_two
description: >
  A wall with a 0.5 m door between two vehicles and their goals. Each goal lies straight
  behind the wall, where a filter alone would hold its vehicle for good. Their go-to-point
  nominals route round the wall through the door (its corners moved out by the clearance),
  and the unicycle turns round a pillar beyond it; 0.3 m between the two and 0.1 m from
  every obstacle at every step, both home by t = 15.5 s.
graph: undirected
dt: 0.05
duration: 30.0
clearance: 0.1
obstacles:
  - {name: west, polygon: [[-3, -0.1], [-0.25, -0.1], [-0.25, 0.1], [-3, 0.1]]}
  - {name: east, polygon: [[0.25, -0.1], [3, -0.1], [3, 0.1], [0.25, 0.1]]}
  - {name: pillar, circle: {center: [0.9, 1.2], radius: 0.25}}
vehicles:
  - id: a
    model: single_integrator
    initial: [-1.5, -1.5]
    limits: {vx: [-0.5, 0.5], vy: [-0.5, 0.5]}
    nominal: {goal: [-1.0, 1.6], speed: 0.5}
  - id: b
    model: unicycle
    initial: [1.5, -2.5, 1.5708]
    limits: {v: [0.0, 0.5], omega: [-2.0, 2.0]}
    nominal: {goal: [1.4, 1.8], speed: 0.5}
controller:
  mode: barrier
  alpha: 5.0
constraints:
  - {type: separation, name: sep, between: all, distance: 0.3}
