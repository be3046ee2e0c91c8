name: doorway_six
description: >
  Six vehicles, single integrators and unicycles, cross a wall through its 0.5 m door, three
  from each side, each to the point opposite its start. The door admits one vehicle at a
  time, and vehicles meet in it head-on from both sides: the go-to-point nominals route
  through the door, and the deadlock resolution turns the vehicles that hold each other so
  that they slide past (a unicycle along its partner's tangent) or, head-on, one gives way
  and the other goes. 0.3 m between every pair and 0.1 m from the wall at every step, all
  six home by t = 25.55 s (41.95 s with distributed: true).
graph: undirected
dt: 0.05
duration: 60.0
clearance: 0.1
obstacles:
  - {name: west, polygon: [[-3, -0.1], [-0.25, -0.1], [-0.25, 0.1], [-3, 0.1]]}
  - {name: east, polygon: [[0.25, -0.1], [3, -0.1], [3, 0.1], [0.25, 0.1]]}
vehicles:
  - {id: s0a, model: single_integrator, initial: [-0.8, -1.5], nominal: {goal: [0.8, 1.5], speed: 0.5},
     limits: {vx: [-0.5, 0.5], vy: [-0.5, 0.5]}}
  - {id: s0b, model: single_integrator, initial: [0.8, 1.5], nominal: {goal: [-0.8, -1.5], speed: 0.5},
     limits: {vx: [-0.5, 0.5], vy: [-0.5, 0.5]}}
  - {id: u1a, model: unicycle, initial: [0.0, -2.0, 1.5708], nominal: {goal: [0.0, 2.0], speed: 0.5},
     limits: {v: [-0.5, 0.5], omega: [-2, 2]}}
  - {id: u1b, model: unicycle, initial: [0.0, 2.0, -1.5708], nominal: {goal: [0.0, -2.0], speed: 0.5},
     limits: {v: [-0.5, 0.5], omega: [-2, 2]}}
  - {id: s2a, model: single_integrator, initial: [0.8, -1.5], nominal: {goal: [-0.8, 1.5], speed: 0.5},
     limits: {vx: [-0.5, 0.5], vy: [-0.5, 0.5]}}
  - {id: s2b, model: single_integrator, initial: [-0.8, 1.5], nominal: {goal: [0.8, -1.5], speed: 0.5},
     limits: {vx: [-0.5, 0.5], vy: [-0.5, 0.5]}}
controller:
  deadlock: resolve
constraints:
  - {type: separation, name: sep, between: all, distance: 0.3}
