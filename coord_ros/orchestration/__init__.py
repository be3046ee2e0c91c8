"""The orchestration of a ROS run, shared by ``coord bringup`` (:mod:`coord_ros.bringup`, which
also starts the node processes) and the launch file's ``bringup_manager``
(:mod:`coord_ros.nodes.manager`), one job a module:

* :mod:`~coord_ros.orchestration.graph`: what the graph is (the nodes, their parameters);
* :mod:`~coord_ros.orchestration.processes`: the environment of the nodes, starting, checking
  and stopping processes (or composing the nodes into one);
* :mod:`~coord_ros.orchestration.lifecycle`: configuring and activating the graph together;
* :mod:`~coord_ros.orchestration.supervising`: the run's loop, collecting what the supervisor
  measured, the executor, leaving the process;
* :mod:`~coord_ros.orchestration.judging`: the run's result and why it failed;
* :mod:`~coord_ros.orchestration.summary`: the printed and the JSON summary.

The supervisor node itself (lock-step clock, recorder, watch) is
:mod:`coord_ros.nodes.supervisor`.
"""
