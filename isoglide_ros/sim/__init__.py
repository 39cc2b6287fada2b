"""A simulated robot: direct dynamics under a PD + feedforward drive, RK4 (no ROS).

- :mod:`~isoglide_ros.sim.simulator`: the robot's state and its integrator, the drives, the
  sensors' noise (DEFAULT_RATE, a default, stays in its module);
- :mod:`~isoglide_ros.sim.realtime`: the simulator run against a clock, commands acting at
  their stamps, as a drive buffers its setpoints.
"""

from isoglide_ros.sim.realtime import RealTimeSimulation
from isoglide_ros.sim.simulator import (
    Command, Drive, SensorNoise, Simulator, accelerations, off_nominal_robot, track)

__all__ = ['Command', 'Drive', 'RealTimeSimulation', 'SensorNoise', 'Simulator',
           'accelerations', 'off_nominal_robot', 'track']
