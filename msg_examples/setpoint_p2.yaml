# A setpoint at P2 = (0.95, 1.05, 0.65) m, the end of the paper's move, at rest; the joints
# listed in another order (they are matched by name).
# Stamp 0: the dynamics node stamps it with its receive time.
# topic: /joint_setpoints
# type: sensor_msgs/msg/JointState
# ros2 topic pub --once /joint_setpoints sensor_msgs/msg/JointState "$(cat msg_examples/setpoint_p2.yaml)"
header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}
name: [q_c, q_a, q_b]
position: [0.65, 0.95, 1.05]  # m
velocity: [0.0, 0.0, 0.0]     # m/s
effort: []
