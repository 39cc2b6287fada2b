# A joint goal for the trajectory node: move to P2 = (0.95, 1.05, 0.65) m (positions only,
# matched by name). The trajectory node plans it from its last setpoint and streams it.
# topic: /joint_goal
# type: sensor_msgs/msg/JointState
# ros2 topic pub --once /joint_goal sensor_msgs/msg/JointState "$(cat msg_examples/goal_p2.yaml)"
header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}
name: [q_a, q_b, q_c]
position: [0.95, 1.05, 0.65]  # m
