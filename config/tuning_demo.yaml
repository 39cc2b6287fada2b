# Isoglide T3 with a simulated "real robot" that differs from the nominal one (tuning demo).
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
      drive: {force_limit: 600.0, velocity_limit: 2.0}   # N, m/s: peak force, top speed
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}   # N, N*s/m, m/s
    arm_b:
      slider_mass: 0.98
      link2: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      link3: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      rail_offset: [0.0, 0.0]
      joint_offset: [0.0, 0.0]
      elbow: 1
      drive: {force_limit: 600.0, velocity_limit: 2.0}
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}
    arm_c:
      slider_mass: 0.98
      link2: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      link3: {length: 0.63, mass: 6.17, com: 0.315, inertia: 0.204}
      rail_offset: [0.0, 0.0]
      joint_offset: [0.0, 0.0]
      elbow: 1
      drive: {force_limit: 600.0, velocity_limit: 2.0}
      friction: {coulomb: 0.0, viscous: 0.0, velocity_band: 0.001}

# The simulated "real robot" of the tuning demo: the simulator node plays it, every other
# node uses the nominal robot above. Off the nominal one as a real robot is off its CAD
# file: a payload nobody weighed, link masses and centres of mass off by 10-20 %, friction
# the file does not know; and its drives measure with noise. `identify` tunes /** from a
# run recorded on it (doc/identification.md); this section is copied into the output.
simulator_node:
  ros__parameters:
    platform: {mass: 8.16}                                              # +2.5 kg payload
    arm_a:
      link2: {mass: 7.40, com: 0.35, inertia: 0.23}
      friction: {coulomb: 6.0, viscous: 10.0, velocity_band: 0.001}
    arm_b:
      slider_mass: 1.20
      link3: {mass: 5.20, com: 0.28, inertia: 0.18}
      friction: {coulomb: 4.0, viscous: 6.0, velocity_band: 0.001}
    arm_c:
      link2: {mass: 6.80, com: 0.30}
      friction: {coulomb: 9.0, viscous: 12.0, velocity_band: 0.001}
    effort_noise: 1.0             # N
    velocity_noise: 0.0001        # m/s
    position_resolution: 0.000001 # m
