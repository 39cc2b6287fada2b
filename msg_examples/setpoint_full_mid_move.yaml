# A setpoint with accelerations, for a dynamics node with acceleration_source: trajectory:
# the paper's move at t = 2 s (q, qd, qdd of its quintic, exact).
# Stamp 0: the dynamics node stamps it with its receive time.
# topic: /joint_setpoints_full
# type: trajectory_msgs/msg/JointTrajectory
# ros2 topic pub --once /joint_setpoints_full trajectory_msgs/msg/JointTrajectory "$(cat msg_examples/setpoint_full_mid_move.yaml)"
header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}
joint_names: [q_a, q_b, q_c]
points:
  - positions: [0.71448, 0.81448, 0.88552]       # m
    velocities: [0.0192, 0.0192, -0.0192]         # m/s
    accelerations: [0.0144, 0.0144, -0.0144]      # m/s^2
    effort: []
    time_from_start: {sec: 0, nanosec: 0}
