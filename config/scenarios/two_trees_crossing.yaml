# Two trees whose followers cross each other's paths: root r1 drives east on y = 0.6 m, root
# r2 west on y = -0.6 m, each on a reference; each leads two single integrators that start
# ahead of the other tree, and whose nominals aim them straight through it. Every pair of
# vehicles is kept at least 0.4 m apart but the two roots' (neither can give way: their
# motions are references): a follower's pair with its own root whole (Theorem 3), two
# followers' pairs split between them (each keeps half of the row's allowance), a follower's
# pair with the other root whole by the follower, given that root's motion.
name: two_trees_crossing
description: >
  Two roots on references, each leading two single integrators that cross the other tree;
  separation 0.4 m between every pair but the roots', kept off the trees' edges too.
graph: leader_follower
dt: 0.05
duration: 8.0
controller: {mode: barrier, alpha: 5.0, margin: 0.001}
vehicles:
  - {id: r1, model: single_integrator, initial: [-3.0, 0.6], reference: {vx: '0.5', vy: '0'},
     limits: {vx: [-0.5, 0.5], vy: [-0.5, 0.5]}}
  - {id: r2, model: single_integrator, initial: [3.0, -0.6], reference: {vx: '-0.5', vy: '0'},
     limits: {vx: [-0.5, 0.5], vy: [-0.5, 0.5]}}
  - {id: a1, model: single_integrator, initial: [-1.0, 1.2], leader: r1,
     nominal: {vx: '0.9', vy: '-0.3'}, limits: {vx: [-1.5, 1.5], vy: [-1.5, 1.5]}}
  - {id: b1, model: single_integrator, initial: [-1.0, 0.0], leader: r1,
     nominal: {vx: '0.9', vy: '0.1'}, limits: {vx: [-1.5, 1.5], vy: [-1.5, 1.5]}}
  - {id: a2, model: single_integrator, initial: [1.0, -1.2], leader: r2,
     nominal: {vx: '-0.9', vy: '0.3'}, limits: {vx: [-1.5, 1.5], vy: [-1.5, 1.5]}}
  - {id: b2, model: single_integrator, initial: [1.0, 0.0], leader: r2,
     nominal: {vx: '-0.9', vy: '-0.1'}, limits: {vx: [-1.5, 1.5], vy: [-1.5, 1.5]}}
constraints:
  - {type: distance_band, name: band1a, between: [r1, a1], lower: 0.3, upper: 4.0}
  - {type: distance_band, name: band1b, between: [r1, b1], lower: 0.3, upper: 4.0}
  - {type: distance_band, name: band2a, between: [r2, a2], lower: 0.3, upper: 4.0}
  - {type: distance_band, name: band2b, between: [r2, b2], lower: 0.3, upper: 4.0}
  - {type: separation, name: sep, between: {all: [a1, b1, a2, b2]}, distance: 0.4}
  - {type: separation, name: r1_a1, between: [r1, a1], distance: 0.4}
  - {type: separation, name: r1_b1, between: [r1, b1], distance: 0.4}
  - {type: separation, name: r1_a2, between: [r1, a2], distance: 0.4}
  - {type: separation, name: r1_b2, between: [r1, b2], distance: 0.4}
  - {type: separation, name: r2_a1, between: [r2, a1], distance: 0.4}
  - {type: separation, name: r2_b1, between: [r2, b1], distance: 0.4}
  - {type: separation, name: r2_a2, between: [r2, a2], distance: 0.4}
  - {type: separation, name: r2_b2, between: [r2, b2], distance: 0.4}
