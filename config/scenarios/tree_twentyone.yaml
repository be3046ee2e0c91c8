# A 21-vehicle leader-follower tree (a car and twenty unicycles) for the ROS stack at 20 Hz.
name: tree_twentyone
description: 'A car leading a binary tree of twenty unicycles (depth 5): every follower
  keeps a distance band [1, 2.2] m to its leader and keeps it within 0.6 rad of its
  heading. The scale case for the ROS stack.'
graph: leader_follower
dt: 0.05
duration: 30.0
controller:
  mode: barrier
  alpha: 5.0
  margin: 0.001
vehicles:
- id: car
  model: car
  wheelbase: 0.5
  initial:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  reference:
    v: 1.0 + 0.5*sin(0.5*t)
    steer_rate: 0.2*cos(0.5*t)
  state_limits:
    phi:
    - -0.6
    - 0.6
- id: u1
  model: unicycle
  leader: car
  initial:
  - -1.5
  - -0.6
  - 0.380506
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u2
  model: unicycle
  leader: car
  initial:
  - -1.5
  - 0.6
  - -0.380506
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u3
  model: unicycle
  leader: u1
  initial:
  - -3.0
  - -0.93
  - 0.21655
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u4
  model: unicycle
  leader: u1
  initial:
  - -3.0
  - -0.27
  - -0.21655
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u5
  model: unicycle
  leader: u2
  initial:
  - -3.0
  - 0.27
  - 0.21655
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u6
  model: unicycle
  leader: u2
  initial:
  - -3.0
  - 0.93
  - -0.21655
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u7
  model: unicycle
  leader: u3
  initial:
  - -4.5
  - -1.1115
  - 0.120415
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u8
  model: unicycle
  leader: u3
  initial:
  - -4.5
  - -0.7485
  - -0.120415
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u9
  model: unicycle
  leader: u4
  initial:
  - -4.5
  - -0.4515
  - 0.120415
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u10
  model: unicycle
  leader: u4
  initial:
  - -4.5
  - -0.0885
  - -0.120415
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u11
  model: unicycle
  leader: u5
  initial:
  - -4.5
  - 0.0885
  - 0.120415
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u12
  model: unicycle
  leader: u5
  initial:
  - -4.5
  - 0.4515
  - -0.120415
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u13
  model: unicycle
  leader: u6
  initial:
  - -4.5
  - 0.7485
  - 0.120415
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u14
  model: unicycle
  leader: u6
  initial:
  - -4.5
  - 1.1115
  - -0.120415
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u15
  model: unicycle
  leader: u7
  initial:
  - -6.0
  - -1.211325
  - 0.066452
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u16
  model: unicycle
  leader: u7
  initial:
  - -6.0
  - -1.011675
  - -0.066452
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u17
  model: unicycle
  leader: u8
  initial:
  - -6.0
  - -0.848325
  - 0.066452
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u18
  model: unicycle
  leader: u8
  initial:
  - -6.0
  - -0.648675
  - -0.066452
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u19
  model: unicycle
  leader: u9
  initial:
  - -6.0
  - -0.551325
  - 0.066452
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
- id: u20
  model: unicycle
  leader: u9
  initial:
  - -6.0
  - -0.351675
  - -0.066452
  limits:
    v:
    - -4.0
    - 4.0
    omega:
    - -6.0
    - 6.0
constraints:
- type: distance_band
  name: band_u1
  between:
  - car
  - u1
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u1
  target: car
  observer: u1
  angle: 0.6
- type: distance_band
  name: band_u2
  between:
  - car
  - u2
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u2
  target: car
  observer: u2
  angle: 0.6
- type: distance_band
  name: band_u3
  between:
  - u1
  - u3
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u3
  target: u1
  observer: u3
  angle: 0.6
- type: distance_band
  name: band_u4
  between:
  - u1
  - u4
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u4
  target: u1
  observer: u4
  angle: 0.6
- type: distance_band
  name: band_u5
  between:
  - u2
  - u5
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u5
  target: u2
  observer: u5
  angle: 0.6
- type: distance_band
  name: band_u6
  between:
  - u2
  - u6
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u6
  target: u2
  observer: u6
  angle: 0.6
- type: distance_band
  name: band_u7
  between:
  - u3
  - u7
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u7
  target: u3
  observer: u7
  angle: 0.6
- type: distance_band
  name: band_u8
  between:
  - u3
  - u8
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u8
  target: u3
  observer: u8
  angle: 0.6
- type: distance_band
  name: band_u9
  between:
  - u4
  - u9
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u9
  target: u4
  observer: u9
  angle: 0.6
- type: distance_band
  name: band_u10
  between:
  - u4
  - u10
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u10
  target: u4
  observer: u10
  angle: 0.6
- type: distance_band
  name: band_u11
  between:
  - u5
  - u11
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u11
  target: u5
  observer: u11
  angle: 0.6
- type: distance_band
  name: band_u12
  between:
  - u5
  - u12
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u12
  target: u5
  observer: u12
  angle: 0.6
- type: distance_band
  name: band_u13
  between:
  - u6
  - u13
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u13
  target: u6
  observer: u13
  angle: 0.6
- type: distance_band
  name: band_u14
  between:
  - u6
  - u14
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u14
  target: u6
  observer: u14
  angle: 0.6
- type: distance_band
  name: band_u15
  between:
  - u7
  - u15
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u15
  target: u7
  observer: u15
  angle: 0.6
- type: distance_band
  name: band_u16
  between:
  - u7
  - u16
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u16
  target: u7
  observer: u16
  angle: 0.6
- type: distance_band
  name: band_u17
  between:
  - u8
  - u17
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u17
  target: u8
  observer: u17
  angle: 0.6
- type: distance_band
  name: band_u18
  between:
  - u8
  - u18
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u18
  target: u8
  observer: u18
  angle: 0.6
- type: distance_band
  name: band_u19
  between:
  - u9
  - u19
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u19
  target: u9
  observer: u19
  angle: 0.6
- type: distance_band
  name: band_u20
  between:
  - u9
  - u20
  lower: 1.0
  upper: 2.2
- type: visibility
  name: view_u20
  target: u9
  observer: u20
  angle: 0.6
