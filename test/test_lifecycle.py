"""The lines a run's start-up prints (``coord_ros.orchestration.lifecycle``), without ROS."""


def test_a_refused_transition_is_one_line_naming_each_nodes_reason():
    from coord_ros.orchestration.lifecycle import refused
    line = refused('configure', ['/a/vehicle', '/b/vehicle', '/c/controller'], {
        '/a/vehicle': 'configure failed: a is a real base: lock-step is for simulated vehicles',
        '/b/vehicle': 'configure failed: a is a real base: lock-step is for simulated vehicles'})
    assert '\n' not in line
    assert line == ('configure failed on /a/vehicle, /b/vehicle: a is a real base: lock-step '
                    'is for simulated vehicles; /c/controller (its log says why); the others '
                    'stay unconfigured')
