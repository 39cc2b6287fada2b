# ros2_control controllers for the URDF that `describe` writes (doc/description.md):
# the joint_state_broadcaster and the joint trajectory controller (JTC) in position + effort
# mode, on the three sliders q_a, q_b, q_c. Give it to the controller manager with the
# URDF's robot_description; a test checks the joints and interfaces against the URDF's
# <ros2_control> block and JTC's parameter rules (ros2_controllers, Jazzy).
# Renamed joints (joint_names in the parameter file) must be renamed here too.
controller_manager:
  ros__parameters:
    update_rate: 1000                        # Hz
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    joint_trajectory_controller:
      type: joint_trajectory_controller/JointTrajectoryController

joint_state_broadcaster:
  ros__parameters:
    joints: [q_a, q_b, q_c]
    interfaces: [position, velocity, effort]

joint_trajectory_controller:
  ros__parameters:
    joints: [q_a, q_b, q_c]
    command_interfaces: [position, effort]   # positions and efforts forwarded, no PID
    state_interfaces: [position, velocity]   # both required with effort
    interpolation_method: splines
    allow_nonzero_velocity_at_trajectory_end: false
    constraints:
      goal_time: 0.5                         # s
      stopped_velocity_tolerance: 0.01       # m/s
