# A whole trajectory for the dynamics node's trajectory_in: the paper's move P1 -> P2 in 10 s
# as 5 points with positions, velocities and accelerations (exact values of its quintic). JTC
# runs quintic segments through them, which here is the paper's move itself; the dynamics
# node sends it on trajectory_out with `effort` filled at every point. The trajectory node
# plays it too on joint_trajectory while it holds P1 (`-p goals:=[]`): its first point, at
# time 0, must be where the node is (JTC would jump there).
# Stamp 0: start on reception, as JTC does.
# topic: /trajectory_in
# type: trajectory_msgs/msg/JointTrajectory
# ros2 topic pub --once /trajectory_in trajectory_msgs/msg/JointTrajectory "$(cat msg_examples/trajectory_paper_move.yaml)"
header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}
joint_names: [q_a, q_b, q_c]
points:
  - positions: [0.7, 0.8, 0.9]                              # m
    velocities: [0.0, 0.0, 0.0]                             # m/s
    accelerations: [0.0, 0.0, 0.0]                          # m/s^2
    effort: []
    time_from_start: {sec: 0, nanosec: 0}
  - positions: [0.72587890625, 0.82587890625, 0.87412109375]
    velocities: [0.0263671875, 0.0263671875, -0.0263671875]
    accelerations: [0.0140625, 0.0140625, -0.0140625]
    effort: []
    time_from_start: {sec: 2, nanosec: 500000000}
  - positions: [0.825, 0.925, 0.775]
    velocities: [0.046875, 0.046875, -0.046875]
    accelerations: [0.0, 0.0, 0.0]
    effort: []
    time_from_start: {sec: 5, nanosec: 0}
  - positions: [0.92412109375, 1.02412109375, 0.67587890625]
    velocities: [0.0263671875, 0.0263671875, -0.0263671875]
    accelerations: [-0.0140625, -0.0140625, 0.0140625]
    effort: []
    time_from_start: {sec: 7, nanosec: 500000000}
  - positions: [0.95, 1.05, 0.65]
    velocities: [0.0, 0.0, 0.0]                             # JTC refuses a last velocity != 0
    accelerations: [0.0, 0.0, 0.0]
    effort: []
    time_from_start: {sec: 10, nanosec: 0}
