"""Names vulture cannot see used: fields of ROS messages, which their subscribers and `ros2 topic
echo` read, and the hooks, fixtures and marks that pytest looks up by name."""

from types import SimpleNamespace

_ = SimpleNamespace()
_.resolution  # nav_msgs/MapMetaData
_.gaps  # eg_ros_interfaces ComputeGains and GetLandscape responses
_.steps_per_second  # eg_ros_interfaces/Progress
_.generate_launch_description  # launch/eg_ros.launch.py: ros2 launch calls it
_.__class__  # eg_ros/core/__init__.py: a module whose class Python consults for its attributes
_.pytestmark  # pytest reads a module's marks from it
_.pytest_configure  # conftest.py: hooks and fixtures pytest calls
_.pytest_collection_modifyitems
_._processes_only_where_marked
_.string_value  # rcl_interfaces/ParameterValue: the node reads the value of its type
_.integer_value
_.double_value
_.color  # visualization_msgs/Marker: RViz reads a marker's colour and per-point colours
_.colors
_.np_random  # eg_ros/gym_worlds.py: a copied env's generator, which its step draws from
# eg_ros/core/explorer.py: no longer called (the explorer node takes choice_at and plan_of_choice
# apart to report the candidate); removed with the next change of the core, whose version keys
# every cached run.
_.plan_from_gains
_.seconds_total  # eg_ros/run/summary.py: summary.json's fields, which asdict writes
_.seconds_exploring
_.explorer_steps_per_second
_.step_ms
_.states_visited
_.recorded_transitions
_.graph_equals_core
_.core_seconds
