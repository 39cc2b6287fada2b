# Isoglide T3 on ball screws: the paper's robot (config/isoglide_t3.yaml) with a 400 W AC
# servo on a 10 mm-lead ball screw, 1:1, on every axis. doc/drives.md: the model, and where
# these numbers come from. SI units; torques at the motor [N*m], speeds at the motor [rad/s].
/**:
  ros__parameters:
    gravity: [0.0, 0.0, -9.81]
    joint_names: [q_a, q_b, q_c]
    singularity_margin: 0.1
    platform: {mass: 5.66, offsets: [0.2, 0.2, 0.2]}
    arm_a:
      slider_mass: 0.98
      link2: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      link3: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      rail_offset: [0.0, 0.0]
      joint_offset: [0.0, 0.0]
      elbow: -1
      # force_limit: the slider's own rating; velocity_limit: max_speed / k = 1.0 m/s
      drive: {force_limit: 2000.0, velocity_limit: 1.0, peak_torque: 3.8, rated_torque: 1.27,
              max_speed: 628.3185307, velocity_unit: increments/s,
              encoder_resolution: 8388608}
      transmission: {lead: 0.01, gear_ratio: 1.0, efficiency: 0.9, back_efficiency: 0.8,
                     rotor_inertia: 1.0e-4}   # m, -, -, -, kg*m^2 (at the motor)
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}
    arm_b:
      slider_mass: 0.98
      link2: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      link3: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      rail_offset: [0.0, 0.0]
      joint_offset: [0.0, 0.0]
      elbow: 1
      drive: {force_limit: 2000.0, velocity_limit: 1.0, peak_torque: 3.8, rated_torque: 1.27,
              max_speed: 628.3185307, velocity_unit: increments/s,
              encoder_resolution: 8388608}
      transmission: {lead: 0.01, gear_ratio: 1.0, efficiency: 0.9, back_efficiency: 0.8,
                     rotor_inertia: 1.0e-4}
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}
    arm_c:
      slider_mass: 0.98
      link2: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      link3: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      rail_offset: [0.0, 0.0]
      joint_offset: [0.0, 0.0]
      elbow: 1
      drive: {force_limit: 2000.0, velocity_limit: 1.0, peak_torque: 3.8, rated_torque: 1.27,
              max_speed: 628.3185307, velocity_unit: increments/s,
              encoder_resolution: 8388608}
      transmission: {lead: 0.01, gear_ratio: 1.0, efficiency: 0.9, back_efficiency: 0.8,
                     rotor_inertia: 1.0e-4}
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}
