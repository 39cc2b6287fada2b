# Isoglide T3 robot, shared by every node of isoglide_ros (the `/**` section reaches all).
# Defaults: Table 1 of Cretescu & Neagoe and the branches of docs (MODEL.md).
# SI units. Node-specific parameters go in sections named after the node.
/**:
  ros__parameters:
    gravity: [0.0, 0.0, -9.81]          # m/s^2, base frame
    joint_names: [q_a, q_b, q_c]        # sliders along X0, Y0, Z0
    singularity_margin: 0.1             # smallest |sin phi2| accepted
    platform: {mass: 5.66, offsets: [0.2, 0.2, 0.2]}   # kg; l4 [m], E = q - l4
    arm_a:
      slider_mass: 0.98                 # kg
      link2: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}   # m, kg, m, kg*m^2
      link3: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      rail_offset: [0.0, 0.0]           # B_j in the arm's (u, w) plane [m]
      joint_offset: [0.0, 0.0]          # D_j minus E in the arm's (u, w) plane [m]
      elbow: -1                         # sign of phi2
      drive: {force_limit: 600.0, velocity_limit: 2.0,    # N, m/s: peak force, top speed
              peak_torque: 0.0, rated_torque: 0.0, max_speed: 0.0,   # motor: none here
              velocity_unit: rpm, encoder_resolution: 0}   # CiA 402 velocity offset unit
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}   # N, N*s/m, m/s
      # lead 0: no transmission, a direct drive (config/isoglide_t3_ballscrew.yaml has one)
      transmission: {lead: 0.0, gear_ratio: 1.0, efficiency: 1.0, back_efficiency: 1.0,
                     rotor_inertia: 0.0}   # m, -, -, -, kg*m^2
    arm_b:
      slider_mass: 0.98
      link2: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      link3: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      rail_offset: [0.0, 0.0]
      joint_offset: [0.0, 0.0]
      elbow: 1
      drive: {force_limit: 600.0, velocity_limit: 2.0, peak_torque: 0.0, rated_torque: 0.0,
              max_speed: 0.0, velocity_unit: rpm, encoder_resolution: 0}
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}
      transmission: {lead: 0.0, gear_ratio: 1.0, efficiency: 1.0, back_efficiency: 1.0,
                     rotor_inertia: 0.0}
    arm_c:
      slider_mass: 0.98
      link2: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      link3: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      rail_offset: [0.0, 0.0]
      joint_offset: [0.0, 0.0]
      elbow: 1
      drive: {force_limit: 600.0, velocity_limit: 2.0, peak_torque: 0.0, rated_torque: 0.0,
              max_speed: 0.0, velocity_unit: rpm, encoder_resolution: 0}
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}
      transmission: {lead: 0.0, gear_ratio: 1.0, efficiency: 1.0, back_efficiency: 1.0,
                     rotor_inertia: 0.0}
