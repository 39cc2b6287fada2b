# A setpoint at P1 = (0.7, 0.8, 0.9) m, the start of the paper's move, at rest.
# Stamp 0: the dynamics node stamps it with its receive time.
# topic: /joint_setpoints
# type: sensor_msgs/msg/JointState
# ros2 topic pub --once /joint_setpoints sensor_msgs/msg/JointState "$(cat msg_examples/setpoint_p1.yaml)"
header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}
name: [q_a, q_b, q_c]
position: [0.7, 0.8, 0.9]    # m
velocity: [0.0, 0.0, 0.0]    # m/s
effort: []
