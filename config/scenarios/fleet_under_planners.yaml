name: fleet_under_planners
description: >
  Four unicycles whose own planners command them (nominal: topic): coord_ros as the safety
  layer between each robot's planner and its base. Each robot's controller reads its
  odometry on <id>/odom and its planner's twist on <id>/nominal_cmd_vel, keeps 0.3 m from
  every other robot and publishes the filtered <id>/cmd_vel; a goal on <id>/goal_pose
  drives it there instead. Start it with
  ros2 launch coord_ros safety_layer.launch.py scenario:=fleet_under_planners.
  Offline (coord sim) the robots stand still unless recorded commands are replayed
  (--commands).
graph: undirected
dt: 0.05
duration: 5.0
controller:
  distributed: true
  deadlock: resolve
vehicles:
  - {id: r0, model: unicycle, initial: [-1.5, 0.0, 0.0], nominal: topic,
     limits: {v: [-0.5, 0.5], omega: [-2, 2]}}
  - {id: r1, model: unicycle, initial: [0.0, -1.5, 1.5708], nominal: topic,
     limits: {v: [-0.5, 0.5], omega: [-2, 2]}}
  - {id: r2, model: unicycle, initial: [1.5, 0.0, 3.1416], nominal: topic,
     limits: {v: [-0.5, 0.5], omega: [-2, 2]}}
  - {id: r3, model: unicycle, initial: [0.0, 1.5, -1.5708], nominal: topic,
     limits: {v: [-0.5, 0.5], omega: [-2, 2]}}
constraints:
  - {type: separation, name: sep, between: all, distance: 0.3}
