"""The nodes' parameter schemas (isoglide_ros.settings), without ROS: defaults valid,
ranges and rules enforced with the parameter named, typos caught with the closest name."""

import dataclasses

import pytest

from isoglide_ros.errors import ParameterError
from isoglide_ros.schema import from_flat, parameter_specs
from isoglide_ros.settings import (
    NODE_SETTINGS, DynamicsNodeSettings, SimulatorNodeSettings, TrajectoryNodeSettings)


@pytest.mark.parametrize('cls', NODE_SETTINGS.values(), ids=NODE_SETTINGS)
def test_every_default_is_valid_and_every_field_described(cls):
    cls()
    for spec in parameter_specs(cls):
        assert spec.description and spec.unit, spec.name
        if spec.rule == 'range':
            low, high = spec.limits
            assert low <= spec.default <= high, spec.name


@pytest.mark.parametrize('cls, values, match', [
    (TrajectoryNodeSettings, {'rate': 0.5}, r'^rate: must be from 1 to 10000, got 0\.5'),
    (TrajectoryNodeSettings, {'generator': 'spline'}, r'^generator: must be one of quintic'),
    (TrajectoryNodeSettings, {'max_velocity': [0.1, 0.0, 0.1]},
     r'^max_velocity: every value must be > 0, got \[0\.1, 0\.0, 0\.1\]'),
    (TrajectoryNodeSettings, {'max_jerk': [1.0, 1.0]}, r'^max_jerk: expected an array of 3'),
    (TrajectoryNodeSettings, {'goals': [0.9, 0.9, 0.9, 0.9]},
     r'^goals: expected a multiple of 3 numbers'),
    (TrajectoryNodeSettings, {'publish_feedforward': 1}, r'^publish_feedforward: expected '
                                                         'true or false'),
    (TrajectoryNodeSettings, {'generatr': 'ruckig'},
     r'^generatr: unknown parameter \(did you mean generator\?\)'),
    (DynamicsNodeSettings, {'effort_tolerance': 5e-5},
     r'^effort_tolerance: must be 0 \(off\) or from 0\.0001 to 1000'),
    (DynamicsNodeSettings, {'stale_after': 'soon'}, r'^stale_after: expected a number'),
    (DynamicsNodeSettings, {'max_acceleration': float('nan')}, r'^max_acceleration: must be '
                                                               'finite'),
    (SimulatorNodeSettings, {'publish_rate': 3000.0}, r'^publish_rate: must be <= rate'),
    (SimulatorNodeSettings, {'noise_seed': 1.5}, r'^noise_seed: expected an integer'),
    (SimulatorNodeSettings, {'kp': [1.0, -1.0, 1.0]}, r'^kp: every value must be >= 0'),
])
def test_bad_values_are_refused_naming_the_parameter(cls, values, match):
    with pytest.raises(ParameterError, match=match):
        from_flat(cls, values)


def test_integers_stand_for_doubles_and_lists_for_arrays():
    s = from_flat(TrajectoryNodeSettings, {'rate': 250, 'max_velocity': [1, 2, 3],
                                           'goals': []})
    assert s.rate == 250.0 and isinstance(s.rate, float)
    assert s.max_velocity == (1.0, 2.0, 3.0) and s.goals == ()
    assert from_flat(DynamicsNodeSettings, {'effort_tolerance': 0}).effort_tolerance == 0.0


def test_a_settings_object_is_never_partly_valid():
    with pytest.raises(ParameterError, match='rate'):
        dataclasses.replace(TrajectoryNodeSettings(), rate=-1.0)
