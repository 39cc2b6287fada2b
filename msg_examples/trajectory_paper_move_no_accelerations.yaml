# The same 5 points of the paper's move without accelerations, the joints listed in another
# order (they are matched by name). JTC then runs cubic segments through positions and
# velocities (not the paper's quintic between the points: its accelerations jump at the
# points); the forces are those of that cubic motion, the one that will happen.
# Stamp 0: start on reception, as JTC does.
# topic: /trajectory_in
# type: trajectory_msgs/msg/JointTrajectory
# ros2 topic pub --once /trajectory_in trajectory_msgs/msg/JointTrajectory "$(cat msg_examples/trajectory_paper_move_no_accelerations.yaml)"
header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}
joint_names: [q_c, q_a, q_b]
points:
  - positions: [0.9, 0.7, 0.8]                              # m
    velocities: [0.0, 0.0, 0.0]                             # m/s
    effort: []
    time_from_start: {sec: 0, nanosec: 0}
  - positions: [0.87412109375, 0.72587890625, 0.82587890625]
    velocities: [-0.0263671875, 0.0263671875, 0.0263671875]
    effort: []
    time_from_start: {sec: 2, nanosec: 500000000}
  - positions: [0.775, 0.825, 0.925]
    velocities: [-0.046875, 0.046875, 0.046875]
    effort: []
    time_from_start: {sec: 5, nanosec: 0}
  - positions: [0.67587890625, 0.92412109375, 1.02412109375]
    velocities: [-0.0263671875, 0.0263671875, 0.0263671875]
    effort: []
    time_from_start: {sec: 7, nanosec: 500000000}
  - positions: [0.65, 0.95, 1.05]
    velocities: [0.0, 0.0, 0.0]
    effort: []
    time_from_start: {sec: 10, nanosec: 0}
