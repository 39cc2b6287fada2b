"""The URDF: made by `xacro` from the xacro file, loaded by yourdfpy (its own parser and
forward kinematics), its tree posed by full_joint_states closes every loop and puts every
centre of mass where the independent reference geometry has it; its inertials are the
parameter file's; its ros2_control block has JTC's position + effort interfaces."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import reference
from description_helpers import load_urdf, run_xacro, xacro_urdf
from isoglide_ros.constants import AXES
from isoglide_ros.description import (
    MOCK, TOPIC, Hardware, body_poses, describe, full_joint_names, full_positions,
    link_poses, positions_by_name, urdf_text, xacro_text)
from isoglide_ros.description.tree import axes_of
from isoglide_ros.model.params import RobotParams

# Tolerances. Lengths are O(1 m): 1e-9 m is the bound for the loop closure, ~1e7
# times the double rounding of a chain of 4 transforms; the files print every number
# exactly (repr), so what is compared is the arithmetic, not the text.
CLOSE = 1e-9        # m
ANGLE = 1e-9        # rad


def canonical(text):
    """A URDF document as nested tuples (tag, sorted attributes, stripped text, children),
    comments and layout dropped."""
    def walk(element):
        return (element.tag, tuple(sorted(element.attrib.items())),
                (element.text or '').strip(), tuple(walk(child) for child in element))
    return walk(ET.fromstring(text.split('?>', 1)[-1]))


def test_xacro_with_its_defaults_is_the_urdf(tmp_path):
    params = RobotParams()
    assert canonical(xacro_urdf(params, tmp_path)) == canonical(urdf_text(describe(params)))


def test_the_hardware_plugin_is_a_xacro_argument(tmp_path):
    """hardware_plugin:=joint_state_topic_hardware_interface/JointStateTopicSystem gives the
    topic bridge's parameters instead of the mock's; the topics and initial positions are
    arguments too."""
    params = RobotParams()
    made = xacro_urdf(params, tmp_path, f'hardware_plugin:={TOPIC}',
                      'joint_states_topic:=/drives/states', 'initial_q_c:=0.5')
    expected = urdf_text(describe(params), Hardware(
        plugin=TOPIC, joint_states_topic='/drives/states', initial_positions=(0.7, 0.8, 0.5)))
    assert canonical(made) == canonical(expected)
    hardware = ET.fromstring(made.split('?>', 1)[-1]).find('ros2_control/hardware')
    values = {p.get('name'): p.text for p in hardware.iter('param')}
    assert hardware.findtext('plugin') == TOPIC
    assert values == {'joint_commands_topic': '/isoglide/joint_commands',
                      'joint_states_topic': '/drives/states',
                      'trigger_joint_command_threshold': '-1'}
    mock = ET.fromstring(urdf_text(describe(params)).split('?>', 1)[-1])
    assert mock.findtext('ros2_control/hardware/plugin') == MOCK
    assert {p.get('name'): p.text for p in mock.iter('param')
            if p.get('name') == 'calculate_dynamics'} == {'calculate_dynamics': 'true'}


def test_ros2_control_block_has_jtc_position_effort_interfaces():
    """Command position and effort, state position (with its initial value) and velocity,
    for the active joints only (ros2_control's mock and JTC read these tags)."""
    params = RobotParams()
    root = ET.fromstring(urdf_text(describe(params)).split('?>', 1)[-1])
    (block,) = root.findall('ros2_control')
    assert block.get('type') == 'system'
    joints = block.findall('joint')
    assert [j.get('name') for j in joints] == list(params.joint_names)
    for joint, start in zip(joints, (0.7, 0.8, 0.9)):
        assert [c.get('name') for c in joint.findall('command_interface')] == ['position',
                                                                              'effort']
        states = {s.get('name'): s for s in joint.findall('state_interface')}
        assert {'position', 'velocity'} <= set(states)
        assert float(states['position'].findtext("param[@name='initial_value']")) == start


def test_loads_in_yourdfpy_with_the_drives_limits(tmp_path):
    params = RobotParams()
    robot = load_urdf(xacro_urdf(params, tmp_path), tmp_path)
    assert set(robot.actuated_joint_names) == set(full_joint_names(params))
    assert robot.base_link == 'base_link'
    for name, arm in zip(params.joint_names, params.arms):
        joint = robot.joint_map[name]
        assert joint.type == 'prismatic'
        assert joint.limit.effort == arm.drive.force_limit
        assert joint.limit.velocity == arm.drive.velocity_limit
    for name in full_joint_names(params)[3:]:
        assert robot.joint_map[name].type == 'continuous'


def test_joint_limits_hold_every_reachable_state(cases):
    """Every reachable state is inside the prismatic limits, and each bound is where an arm
    stops reaching: q_k a little beyond the bound is out of reach for every reachable q."""
    for ref, params, q in cases:
        actives = describe(params).active_joints
        lower = np.array([j.lower for j in actives])
        upper = np.array([j.upper for j in actives])
        assert np.all((q >= lower) & (q <= upper))
        for k in range(3):
            for bound, step in ((upper[k], 1e-6), (lower[k], -1e-6)):
                beyond = q.copy()
                beyond[:, k] = bound + step
                reach, sin2 = reference.arm_status(ref, beyond)
                ok = np.all(reach > 0, axis=1) & np.all(
                    np.abs(np.nan_to_num(sin2)) >= ref.margin, axis=1)
                assert not ok.any(), f'joint {k}: reachable beyond {bound}'


def _reference_bodies(ref, q):
    """{body name: (centre of mass (N, 3), link angle about e_j (N,) or None)}."""
    out = {}
    for body in reference.bodies(ref, reference.path(q, degree=0)):
        position = np.stack([x.c[0] for x in body.pos], -1)
        out[body.name] = (position, None if body.angle is None else body.angle.c[0])
    return out


def test_loops_close_and_centres_of_mass_are_the_references(cases, tmp_path):
    """The URDF tree (through xacro and yourdfpy) posed by full_joint_states: each arm's end
    link sits on the platform's joint D_j, oriented as the platform joint, within 1e-9 m and
    1e-9 rad; each body's centre of mass (link frame x inertial origin) and each link's
    angle are those of test/model/reference.py (circle intersection, no code shared)."""
    for index, (ref, params, q) in enumerate(cases):
        description = describe(params)
        robot = load_urdf(xacro_urdf(params, tmp_path, name=f'r{index}'), tmp_path,
                          name=f'r{index}.urdf')
        expected = _reference_bodies(ref, q)
        for n, state in enumerate(q):
            robot.update_cfg(positions_by_name(params, state))
            pose = {name: robot.get_transform(name, 'base_link') for name in robot.link_map}
            for closure in description.closures:
                platform_joint = pose[closure.platform] @ closure.offset.matrix
                np.testing.assert_allclose(pose[closure.end][:3, 3], platform_joint[:3, 3],
                                           rtol=0, atol=CLOSE)
                np.testing.assert_allclose(pose[closure.end][:3, :3], platform_joint[:3, :3],
                                           rtol=0, atol=ANGLE)
            for k, arm in enumerate(AXES):
                for link, body in ((f'slider_{arm}', f'slider {arm}'),
                                   (f'link2_{arm}', f'link2 {arm}'),
                                   (f'link3_{arm}', f'link3 {arm}')):
                    com = robot.link_map[link].inertial.origin[:3, 3]
                    at = pose[link][:3, :3] @ com + pose[link][:3, 3]
                    np.testing.assert_allclose(at, expected[body][0][n], rtol=0, atol=CLOSE)
                    angle = expected[body][1]
                    if angle is not None:     # the link's x is d(angle) in the arm plane
                        frame = axes_of(k)
                        x = pose[link][:3, 0]
                        measured = math.atan2(x @ frame[:, 1], x @ frame[:, 0])
                        assert abs(math.remainder(measured - angle[n], 2 * math.pi)) < ANGLE
            np.testing.assert_allclose(pose['platform'][:3, 3], expected['platform'][0][n],
                                       rtol=0, atol=CLOSE)
            np.testing.assert_allclose(pose['platform'][:3, :3], np.eye(3), rtol=0, atol=ANGLE)


def test_tf_is_the_models_body_poses(cases):
    """The tree's transforms (what robot_state_publisher and the robot_state node publish)
    composed from the base equal the bodies' poses formed from the kernel's cosines
    (description.poses, no angle formed), and yourdfpy's FK of the same file (above)."""
    for _, params, q in cases:
        description = describe(params)
        kernel = body_poses(params, q)
        for n, state in enumerate(q):
            poses = link_poses(description, positions_by_name(params, state))
            for name, expected in kernel.items():
                np.testing.assert_allclose(poses[name], expected[n], rtol=0, atol=CLOSE)


def test_inertials_are_the_files(cases, tmp_path):
    """Masses, centres of mass along the links and, for links 2 and 3, the moment about the
    joint axis e_j through the centre of mass (MODEL.md erratum 5) are the file's, read back
    from the URDF as yourdfpy parses it, rotated into the base frame at a random state."""
    for index, (_, params, q) in enumerate(cases[:3]):
        robot = load_urdf(urdf_text(describe(params)), tmp_path, name=f'i{index}.urdf')
        robot.update_cfg(positions_by_name(params, q[0]))
        platform = robot.link_map['platform'].inertial
        assert platform.mass == params.platform.mass
        assert np.array_equal(platform.origin[:3, 3], np.zeros(3))
        for k, (arm_name, arm) in enumerate(zip(AXES, params.arms)):
            slider = robot.link_map[f'slider_{arm_name}'].inertial
            assert slider.mass == arm.slider_mass
            for link_name, link in ((f'link2_{arm_name}', arm.link2),
                                    (f'link3_{arm_name}', arm.link3)):
                inertial = robot.link_map[link_name].inertial
                assert inertial.mass == link.mass
                assert np.array_equal(inertial.origin[:3, 3], [link.com, 0.0, 0.0])
                pose = robot.get_transform(link_name, 'base_link')
                rotation = pose[:3, :3] @ inertial.origin[:3, :3]
                world = rotation @ inertial.inertia @ rotation.T
                e = axes_of(k)[:, 2]
                assert e @ world @ e == pytest.approx(link.inertia, rel=1e-12, abs=1e-15)
                moments = np.linalg.eigvalsh(inertial.inertia)   # a physical body's
                assert moments.min() >= 0.0
                assert 2 * moments.max() <= moments.sum() + 1e-15


def test_a_joint_name_of_the_description_is_refused_as_an_active_name():
    from isoglide_ros.errors import ParameterError
    with pytest.raises(ParameterError, match='phi1_a'):
        describe(RobotParams(joint_names=('phi1_a', 'q_b', 'q_c')))


def test_renamed_joints_name_the_urdf_and_full_joint_states(tmp_path):
    params = RobotParams(joint_names=('x_axis', 'y_axis', 'z_axis'))
    robot = load_urdf(xacro_urdf(params, tmp_path), tmp_path)
    assert {'x_axis', 'y_axis', 'z_axis'} <= set(robot.actuated_joint_names)
    assert full_joint_names(params)[:3] == ('x_axis', 'y_axis', 'z_axis')
    assert full_positions(params, [0.7, 0.8, 0.9]).shape == (12,)
    assert 'initial_x_axis' in xacro_text(describe(params))


def test_the_xacro_file_runs_through_xacro_from_disk(tmp_path):
    """The file as `describe --format xacro` writes it (run_xacro reads it from disk)."""
    path = tmp_path / 'isoglide.urdf.xacro'
    path.write_text(xacro_text(describe(RobotParams())))
    assert '<ros2_control' in run_xacro(path)
