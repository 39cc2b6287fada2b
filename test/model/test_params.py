"""The parameter file and the schema: defaults, overlays and every refusal."""

import dataclasses
import os

import pytest

from isoglide_ros.errors import ParameterError
from isoglide_ros.model.params import ArmParams, LinkParams, RobotParams, parameter_specs

CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'isoglide_t3.yaml')
P = '/**:\n  ros__parameters:\n'


def write(tmp_path, text):
    path = tmp_path / 'robot.yaml'
    path.write_text(text)
    return str(path)


def test_the_shipped_file_is_the_default_robot():
    p = RobotParams.from_yaml(CONFIG)
    assert p == RobotParams()
    assert (p.arm_a.elbow, p.arm_b.elbow, p.arm_c.elbow) == (-1, 1, 1)
    assert p.platform.mass == 5.66 and p.platform.offsets == (0.2, 0.2, 0.2)
    assert p.arm_c.link3 == LinkParams(length=0.63, mass=6.17, com=0.315, inertia=0.204)
    assert p.arm_b.slider_mass == 0.98 and p.gravity == (0.0, 0.0, -9.81)


def test_every_schema_leaf_is_in_the_shipped_file():
    import yaml
    with open(CONFIG) as f:
        section = yaml.safe_load(f)['/**']['ros__parameters']
    for spec in parameter_specs():
        node = section
        for key in spec.name.split('.'):
            assert key in node, f'{spec.name} missing from config/isoglide_t3.yaml'
            node = node[key]
        assert node == spec.default, spec.name


def test_node_section_overlays_the_shared_one(tmp_path):
    path = write(tmp_path, P + '    platform: {mass: 7.0}\n'
                 'dynamics_node:\n  ros__parameters:\n    arm_b: {link2: {mass: 3.0}}\n')
    shared = RobotParams.from_yaml(path)
    mine = RobotParams.from_yaml(path, node='dynamics_node')
    assert shared.platform.mass == mine.platform.mass == 7.0
    assert shared.arm_b.link2.mass == 6.17 and mine.arm_b.link2.mass == 3.0
    assert mine.arm_b.link3.mass == 6.17 and mine.arm_a.elbow == -1  # the rest stays


def test_partial_arm_keeps_that_arms_default_elbow(tmp_path):
    p = RobotParams.from_yaml(write(tmp_path, P + '    arm_a: {slider_mass: 2.0}\n'))
    assert p.arm_a.elbow == -1 and p.arm_a.slider_mass == 2.0


def test_other_nodes_parameters_pass(tmp_path):
    p = RobotParams.from_yaml(write(tmp_path, P + '    rate: 500.0\n    generator: ruckig\n'))
    assert p == RobotParams()


def test_integers_are_accepted_as_numbers(tmp_path):
    p = RobotParams.from_yaml(write(tmp_path, P + '    platform: {mass: 6}\n'))
    assert p.platform.mass == 6.0 and isinstance(p.platform.mass, float)


@pytest.mark.parametrize('text,match', [
    ('    platform: {mass: 0.0}', r'platform\.mass: must be > 0'),
    ('    arm_a: {slider_mass: -1.0}', r'arm_a\.slider_mass: must be > 0'),
    ('    arm_b: {link2: {length: 0.0}}', r'arm_b\.link2\.length: must be > 0'),
    ('    arm_b: {link3: {mass: -6.17}}', r'arm_b\.link3\.mass: must be > 0'),
    ('    arm_c: {link2: {com: 0.7}}', r'arm_c\.link2\.com: centre of mass must lie on the link'),
    ('    arm_c: {link2: {com: -0.1}}', r'arm_c\.link2\.com: centre of mass'),
    ('    arm_a: {link3: {inertia: -0.2}}', r'arm_a\.link3\.inertia: must be >= 0'),
    ('    arm_b: {elbow: 0}', r'arm_b\.elbow: elbow must be -1 or 1'),
    ('    arm_b: {elbow: 2}', r'arm_b\.elbow: elbow must be -1 or 1'),
    ('    gravity: [0.0, .nan, -9.81]', r'gravity: must be finite'),
    ('    platform: {offsets: [.inf, 0.2, 0.2]}', r'platform\.offsets: must be finite'),
    ('    arm_a: {link2: {mass: .nan}}', r'arm_a\.link2\.mass: must be finite'),
    ('    gravity: [0.0, -9.81]', r'gravity: expected an array of 3 numbers'),
    ('    arm_c: {rail_offset: [0.0, 0.0, 0.0]}', r'arm_c\.rail_offset: expected an array of 2'),
    ('    arm_a: {joint_offset: 0.0}', r'arm_a\.joint_offset: expected an array of 2'),
    ('    platform: {mass: 5.66, masss: 1.0}', r'platform\.masss: unknown parameter'),
    ('    arm_b: {slider_mas: 1.0}', r'arm_b\.slider_mas: unknown parameter'),
    ('    arm_a: {link2: {lenght: 0.6}}', r'arm_a\.link2\.lenght: unknown parameter'),
    ('    arm_a: {link2: 0.6}', r'arm_a\.link2: expected a mapping'),
    ('    platform: {mass: heavy}', r'platform\.mass: expected a number'),
    ('    joint_names: [x, x, y]', r'joint_names: expected 3 distinct'),
    ('    singularity_margin: 0.0', r'singularity_margin: must be in \(0, 1\)'),
    ('    arm_a: {drive: {force_limit: 0.0}}', r'arm_a\.drive\.force_limit: must be > 0'),
    ('    arm_b: {drive: {velocity_limit: -2.0}}', r'arm_b\.drive\.velocity_limit: must be > 0'),
    ('    arm_c: {drive: {force_limt: 600.0}}', r'arm_c\.drive\.force_limt: unknown parameter'),
    ('    arm_a: {drive: {force_limit: .inf}}', r'arm_a\.drive\.force_limit: must be finite'),
    ('    arm_b: {friction: {coulomb: -1.0}}', r'arm_b\.friction\.coulomb: must be >= 0'),
    ('    arm_c: {friction: {viscous: -0.1}}', r'arm_c\.friction\.viscous: must be >= 0'),
    ('    arm_a: {friction: {velocity_band: 0.0}}',
     r'arm_a\.friction\.velocity_band: must be > 0'),
    ('    arm_a: {friction: 3.0}', r'arm_a\.friction: expected a mapping'),
])
def test_invalid_values_are_refused_naming_the_parameter(tmp_path, text, match):
    with pytest.raises(ParameterError, match=match):
        RobotParams.from_yaml(write(tmp_path, P + text + '\n'))


def test_drive_and_friction_sections(tmp_path):
    p = RobotParams.from_yaml(write(tmp_path, P + '    arm_b: {drive: {force_limit: 450}, '
                                    'friction: {coulomb: 8, viscous: 40.5}}\n'))
    assert p.force_limits == (600.0, 450.0, 600.0)
    assert p.velocity_limits == (2.0, 2.0, 2.0)
    assert p.arm_b.friction.coulomb == 8.0 and p.arm_b.friction.velocity_band == 0.001
    assert p.friction_constants == ((0.0, 8.0, 0.0), (0.0, 40.5, 0.0), (1e-3,) * 3)
    assert p.arm_b.elbow == 1 and p.arm_a.elbow == -1   # the rest keeps its defaults


def test_unreadable_files_are_refused(tmp_path):
    with pytest.raises(ParameterError, match='cannot read'):
        RobotParams.from_yaml(str(tmp_path / 'missing.yaml'))
    with pytest.raises(ParameterError, match='cannot read'):
        RobotParams.from_yaml(write(tmp_path, '/**: {ros__parameters: [unclosed\n'))


def test_constructors_validate_too():
    with pytest.raises(ParameterError, match='LinkParams.com'):
        LinkParams(length=0.5, com=0.6)
    with pytest.raises(ParameterError, match='ArmParams.elbow'):
        ArmParams(elbow=0)
    with pytest.raises(ParameterError, match='RobotParams.gravity'):
        dataclasses.replace(RobotParams(), gravity=(0.0, float('nan'), 0.0))


def test_flat_names_round_trip():
    p = dataclasses.replace(RobotParams(), singularity_margin=0.2)
    flat = p.to_flat()
    assert flat['arm_a.link2.mass'] == 6.17 and flat['gravity'] == [0.0, 0.0, -9.81]
    assert RobotParams.from_flat(flat) == p
    assert sorted(flat) == sorted(s.name for s in parameter_specs())


def test_values_as_ros_delivers_them():
    """A set_parameters request delivers arrays as array.array and numbers as numpy or int."""
    import array

    import numpy as np
    p = RobotParams.from_flat({'gravity': array.array('d', [0.0, -9.81, 0.0]),
                               'platform.mass': np.float64(4.0), 'arm_b.elbow': -1})
    assert p.gravity == (0.0, -9.81, 0.0) and p.platform.mass == 4.0 and p.arm_b.elbow == -1
    with pytest.raises(ParameterError, match='gravity: expected an array of 3'):
        RobotParams.from_flat({'gravity': array.array('d', [0.0, -9.81])})
