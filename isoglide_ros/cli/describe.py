"""`describe` / `ros2 run isoglide_ros describe`: the robot description from the parameter
file, as URDF, xacro or MJCF (doc/description.md).

Geometry, masses, centres of mass, inertias and the drives' ratings come from the file, so
the description is generated, never edited: the links and joints of a tree that cuts the
closed chains (the platform on arm a's chain, arms b and c ending at the platform's
joints), inertials, simple visuals, and a ``<ros2_control>`` block for the three sliders
(command interfaces position and effort, state interfaces position, velocity, effort)
on ``mock_components/GenericSystem`` or a topic bridge. The MJCF closes the loops with
equality constraints and drives each slider with a motor clamped at its rating.

Examples:
  describe --params-file config/isoglide_t3.yaml > isoglide_t3.urdf
  describe --format xacro --output isoglide_t3.urdf.xacro   # xacro it ... hardware_plugin:=...
  describe --hardware topic --joint-states-topic /drives/joint_states
  describe --format mjcf --output isoglide_t3.xml             # python -m mujoco.viewer --mjcf=...
"""

import argparse
import sys
from collections.abc import Sequence

from isoglide_ros.description.mjcf import mjcf_text
from isoglide_ros.description.tree import describe
from isoglide_ros.description.urdf import MOCK, TOPIC, Hardware, urdf_text, xacro_text
from isoglide_ros.errors import IsoglideError
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams

FORMATS = ('urdf', 'xacro', 'mjcf')
HARDWARE = {'mock': MOCK, 'topic': TOPIC}


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='describe', description='The robot description from the parameter file: URDF '
        '(with a ros2_control block), xacro (the hardware plugin as an argument) or MJCF.',
        epilog='doc/description.md: the tree, the frames, the ros2_control block, RViz, '
               'Foxglove and MuJoCo.',
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--params-file', help='ROS 2 params file (default: the default robot)')
    parser.add_argument('--node', default='describe',
                        help='node section of the params file to overlay on /** '
                             '(default: describe)')
    parser.add_argument('--format', choices=FORMATS, default='urdf',
                        help='urdf (default), xacro or mjcf')
    parser.add_argument('--output', '-o', help='file to write (default: standard output)')
    parser.add_argument('--hardware', default='mock',
                        help='ros2_control hardware plugin: mock (mock_components/'
                             'GenericSystem, default), topic (joint_state_topic_hardware_'
                             'interface/JointStateTopicSystem) or a plugin name; the '
                             'xacro\'s default for its hardware_plugin argument')
    parser.add_argument('--joint-commands-topic', default=Hardware.joint_commands_topic,
                        help='the topic bridge\'s command topic (default %(default)s)')
    parser.add_argument('--joint-states-topic', default=Hardware.joint_states_topic,
                        help='the topic bridge\'s state topic (default %(default)s)')
    parser.add_argument('--initial-position', type=float, nargs=3, default=list(P1),
                        metavar='Q', help='the state interfaces\' initial positions [m] '
                        '(default: the paper\'s P1 = %(default)s)')
    parser.add_argument('--name', default='isoglide_t3', help='robot name (default %(default)s)')
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    source = args.params_file or 'the default robot'
    try:
        params = (RobotParams.from_yaml(args.params_file, args.node) if args.params_file
                  else RobotParams())
        description = describe(params, args.name)
    except IsoglideError as error:
        print(f'describe: {error}', file=sys.stderr)
        return 1
    hardware = Hardware(HARDWARE.get(args.hardware, args.hardware), args.joint_commands_topic,
                        args.joint_states_topic, tuple(args.initial_position))
    if args.format == 'mjcf':
        text = mjcf_text(description, source=source)
    elif args.format == 'xacro':
        text = xacro_text(description, hardware, source)
    else:
        text = urdf_text(description, hardware, source)
    if args.output:
        try:
            with open(args.output, 'w', encoding='utf-8') as stream:
                stream.write(text)
        except OSError as error:
            print(f'describe: {args.output}: {error.strerror or error}', file=sys.stderr)
            return 1
        print(f'describe: {args.format} of {source} in {args.output}', file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
