/leader/vehicle:
  ros__parameters:
    vehicle_id: leader
    model: unicycle
    initial_state:
    - 0.0
    - 0.0
    - 0.0
    rate_hz: 100.0
    frame_id: map
    lockstep: false
    dt: 0.01
    time_origin: 0.0
    reference:
    - v=2*sin(t)
    - omega=2*cos(2*t)
    autostart: true
/follower1/vehicle:
  ros__parameters:
    vehicle_id: follower1
    model: unicycle
    initial_state:
    - -1.5
    - 0.5
    - -0.32175
    rate_hz: 100.0
    frame_id: map
    lockstep: false
    dt: 0.01
    time_origin: 0.0
    input_lower:
    - -5.0
    - -8.0
    input_upper:
    - 5.0
    - 8.0
    autostart: true
/follower2/vehicle:
  ros__parameters:
    vehicle_id: follower2
    model: unicycle
    initial_state:
    - -1.5
    - -0.5
    - 0.32175
    rate_hz: 100.0
    frame_id: map
    lockstep: false
    dt: 0.01
    time_origin: 0.0
    input_lower:
    - -5.0
    - -8.0
    input_upper:
    - 5.0
    - 8.0
    autostart: true
/follower1/follower:
  ros__parameters:
    scenario_file: three_unicycles_leader_follower
    vehicle_id: follower1
    rate_hz: 100.0
    lockstep: false
    dt: 0.01
    leader_timeout: 0.5
    time_origin: 0.0
    autostart: true
/follower2/follower:
  ros__parameters:
    scenario_file: three_unicycles_leader_follower
    vehicle_id: follower2
    rate_hz: 100.0
    lockstep: false
    dt: 0.01
    leader_timeout: 0.5
    time_origin: 0.0
    autostart: true
/coord/monitor:
  ros__parameters:
    scenario_file: three_unicycles_leader_follower
    rate_hz: 100.0
    lockstep: false
    dt: 0.01
    time_origin: 0.0
    autostart: true
