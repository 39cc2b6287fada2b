"""A simulated robot: direct dynamics under a PD + feedforward drive, RK4 (no ROS).

The package re-exports :mod:`~isoglide_ros.sim.simulator`'s public names (DEFAULT_RATE, a
default, stays in its module).
"""

from isoglide_ros.sim.simulator import (
    Command, Drive, SensorNoise, Simulator, accelerations, off_nominal_robot, track)

__all__ = ['Command', 'Drive', 'SensorNoise', 'Simulator', 'accelerations',
           'off_nominal_robot', 'track']
