# A whole trajectory for the trajectory node's joint_trajectory (as from a planner): the
# paper's move back, P2 -> P1 in 10 s, as 5 points with positions, velocities and
# accelerations (exact values of its quintic), the first point 1 s after reception. The node
# plays it as JTC would: it joins its current setpoint to the first point (after the default
# start-up move it holds P2 at rest: the join holds still for 1 s), then runs JTC's quintic
# segments, which here are the paper's move itself, and holds P1.
# Stamp 0: the points count from the current setpoint, as JTC counts from reception.
# topic: /joint_trajectory
# type: trajectory_msgs/msg/JointTrajectory
# ros2 topic pub --once /joint_trajectory trajectory_msgs/msg/JointTrajectory "$(cat msg_examples/joint_trajectory_p2_to_p1.yaml)"
header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}
joint_names: [q_a, q_b, q_c]
points:
  - positions: [0.95, 1.05, 0.65]                           # m
    velocities: [0.0, 0.0, 0.0]                             # m/s
    accelerations: [0.0, 0.0, 0.0]                          # m/s^2
    time_from_start: {sec: 1, nanosec: 0}
  - positions: [0.92412109375, 1.02412109375, 0.67587890625]
    velocities: [-0.0263671875, -0.0263671875, 0.0263671875]
    accelerations: [-0.0140625, -0.0140625, 0.0140625]
    time_from_start: {sec: 3, nanosec: 500000000}
  - positions: [0.825, 0.925, 0.775]
    velocities: [-0.046875, -0.046875, 0.046875]
    accelerations: [0.0, 0.0, 0.0]
    time_from_start: {sec: 6, nanosec: 0}
  - positions: [0.72587890625, 0.82587890625, 0.87412109375]
    velocities: [-0.0263671875, -0.0263671875, 0.0263671875]
    accelerations: [0.0140625, 0.0140625, -0.0140625]
    time_from_start: {sec: 8, nanosec: 500000000}
  - positions: [0.7, 0.8, 0.9]
    velocities: [0.0, 0.0, 0.0]                             # the move ends at rest
    accelerations: [0.0, 0.0, 0.0]
    time_from_start: {sec: 11, nanosec: 0}
