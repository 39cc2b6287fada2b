"""launch/isoglide.launch.py without launch installed: it compiles, and run against stand-ins
of Jazzy's launch / launch_ros classes it names only entry points of setup.py and files
that the package installs, and declares every argument it uses."""

import ast
import py_compile
import runpy
import sys
import types

from lifecycle_msgs.msg import Transition

import pytest

from pkgtest import PACKAGE, REPO

LAUNCH_FILE = REPO / 'launch' / 'isoglide.launch.py'

# Jazzy's classes the file may use, with the keywords they take (launch 3.4, launch_ros 0.26,
# read in their jazzy branches; Node passes the ExecuteProcess keywords on, LifecycleNode
# takes Node's with name and namespace required).
NODE_KEYWORDS = ('executable', 'package', 'name', 'namespace', 'exec_name', 'parameters',
                 'remappings', 'ros_arguments', 'arguments', 'output', 'emulate_tty',
                 'condition', 'respawn', 'respawn_delay', 'sigterm_timeout', 'sigkill_timeout')
API = {
    'launch': {'LaunchDescription': ('initial_entities',)},
    'launch.actions': {'DeclareLaunchArgument': ('name', 'default_value', 'description',
                                                 'choices'),
                       'OpaqueFunction': ('function', 'args', 'kwargs'),
                       'EmitEvent': ('event', 'condition'),
                       'RegisterEventHandler': ('event_handler', 'condition')},
    'launch.events': {'matches_action': ('target_action',)},
    'launch.conditions': {'IfCondition': ('predicate_expression',),
                          'UnlessCondition': ('predicate_expression',)},
    'launch.substitutions': {'LaunchConfiguration': ('variable_name', 'default'),
                             'PathJoinSubstitution': ('substitutions',)},
    'launch_ros.actions': {'Node': NODE_KEYWORDS, 'LifecycleNode': NODE_KEYWORDS},
    'launch_ros.event_handlers': {'OnStateTransition': (
        'entities', 'target_lifecycle_node', 'transition', 'start_state', 'goal_state',
        'matcher')},
    'launch_ros.events.lifecycle': {'ChangeState': ('lifecycle_node_matcher',
                                                    'transition_id')},
    'launch_ros.substitutions': {'FindPackageShare': ('package',)},
    'launch_ros.parameter_descriptions': {'ParameterValue': ('value', 'value_type')},
}


class StandIn:
    """Records how a launch class was called; positional arguments get their keyword."""

    keywords = ()

    def __init__(self, *args, **kwargs):
        unknown = set(kwargs) - set(self.keywords)
        assert not unknown, f'{type(self).__name__} has no keyword {sorted(unknown)} in Jazzy'
        assert len(args) <= len(self.keywords), f'{type(self).__name__}: too many arguments'
        self.kwargs = dict(zip(self.keywords, args), **kwargs)

    def __getitem__(self, key):
        return self.kwargs.get(key)

    def __repr__(self):
        return f'{type(self).__name__}({self.kwargs})'


def run_with_stand_ins(monkeypatch, path):
    """The namespace of the launch file at `path`, run with the stand-ins of API in place
    of launch and launch_ros."""
    for module, classes in API.items():
        stub = types.ModuleType(module)
        for name, keywords in classes.items():
            setattr(stub, name, type(name, (StandIn,), {'keywords': keywords}))
        monkeypatch.setitem(sys.modules, module, stub)
    return runpy.run_path(str(path))


@pytest.fixture
def description(monkeypatch):
    """generate_launch_description() of the file, built from the stand-ins."""
    return run_with_stand_ins(monkeypatch, LAUNCH_FILE)['generate_launch_description']()


def entry_points():
    """The console_scripts names of setup.py, read from its source."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return {ast.literal_eval(e).split('=')[0].strip() for e in value.elts}
    raise AssertionError('no console_scripts in setup.py')


def of_type(description, name):
    return [e for e in description['initial_entities'] if type(e).__name__ == name]


def test_compiles(tmp_path):
    py_compile.compile(str(LAUNCH_FILE), cfile=str(tmp_path / 'launch.pyc'), doraise=True)


def test_imports_only_jazzy_launch_api():
    tree = ast.parse(LAUNCH_FILE.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module.startswith('launch'):
            for alias in node.names:
                assert alias.name in API.get(node.module, {}), (
                    f'from {node.module} import {alias.name}: not in the checked API')
        assert not isinstance(node, ast.Import) or not any(
            a.name.startswith('launch') for a in node.names), 'use from-imports'


def nodes_of(description):
    return of_type(description, 'Node') + of_type(description, 'LifecycleNode')


def test_starts_the_three_nodes_with_the_params_file(description):
    nodes = nodes_of(description)
    executables = [n['executable'] for n in nodes]
    assert executables == ['simulator_node', 'dynamics_node', 'trajectory_node']
    assert set(executables) <= entry_points(), 'an executable that setup.py does not install'
    for node in nodes:
        assert node['package'] == PACKAGE
        assert node['parameters'][0]['variable_name'] == 'params_file'
        assert node['namespace']['variable_name'] == 'namespace'
    conditions = {n['executable']: n['condition'] for n in nodes}
    assert conditions['trajectory_node'] is None
    predicate = conditions['simulator_node']['predicate_expression']
    assert type(conditions['simulator_node']).__name__ == 'IfCondition'
    assert predicate['variable_name'] == 'use_simulator'


def test_fused_mode_moves_the_feedforward_into_the_trajectory_node(description):
    """publish_feedforward:=true sets the trajectory node's parameter (as a bool) and does
    not start the dynamics node; both read the one argument."""
    nodes = {n['executable']: n for n in nodes_of(description)}
    extra, _ = nodes['trajectory_node']['parameters'][1:]
    value = extra['publish_feedforward']
    assert type(value).__name__ == 'ParameterValue' and value['value_type'] is bool
    assert value['value']['variable_name'] == 'publish_feedforward'
    condition = nodes['dynamics_node']['condition']
    assert type(condition).__name__ == 'UnlessCondition'
    assert condition['predicate_expression']['variable_name'] == 'publish_feedforward'
    assert nodes['dynamics_node']['parameters'][1:] == [{'autostart': False}]


def test_arguments_are_declared_and_described(description):
    declared = {a['name']: a for a in of_type(description, 'DeclareLaunchArgument')}
    assert set(declared) == {'params_file', 'namespace', 'use_simulator',
                             'publish_feedforward'}
    for argument in declared.values():
        assert argument['description'], f'{argument["name"]}: no description'
    assert declared['use_simulator']['default_value'] == 'true'
    assert declared['publish_feedforward']['default_value'] == 'false'
    assert declared['namespace']['default_value'] == ''


def test_a_missing_params_file_stops_the_launch_before_any_node(description, tmp_path):
    """ros2 launch ... params_file:=missing.yaml: launch (launch_service.py, Jazzy) logs an
    exception raised by an OpaqueFunction as one line, 'Caught exception in launch ...',
    shuts down and exits 1; the check comes before the nodes, which are not started."""
    entities = description['initial_entities']
    (check,) = of_type(description, 'OpaqueFunction')
    assert entities.index(check) < min(entities.index(n) for n in nodes_of(description))
    context = types.SimpleNamespace(launch_configurations={'params_file': str(
        tmp_path / 'missing.yaml')})
    with pytest.raises(RuntimeError, match=r'params_file:=\S+missing\.yaml: no such'):
        check['function'](context)
    context.launch_configurations['params_file'] = str(REPO / 'config' / 'isoglide_t3.yaml')
    assert check['function'](context) == []


def test_the_managed_nodes_are_configured_then_activated_by_launch(description):
    """The dynamics and trajectory nodes start unconfigured (autostart false); launch emits
    their configure, and activate once each went from configuring to inactive."""
    managed = {n['executable']: n for n in of_type(description, 'LifecycleNode')}
    assert set(managed) == {'dynamics_node', 'trajectory_node'}
    for node in managed.values():
        assert node['parameters'][-1] == {'autostart': False}
    emitted = [e['event'] for e in of_type(description, 'EmitEvent')]
    configures = [e for e in emitted if e['transition_id'] == Transition.TRANSITION_CONFIGURE]
    assert sorted(e['lifecycle_node_matcher']['target_action']['executable']
                  for e in configures) == sorted(managed)
    handlers = [h['event_handler'] for h in of_type(description, 'RegisterEventHandler')]
    for handler in handlers:
        assert (handler['start_state'], handler['goal_state']) == ('configuring', 'inactive')
        (activate,) = handler['entities']
        assert activate['event']['transition_id'] == Transition.TRANSITION_ACTIVATE
        assert activate['event']['lifecycle_node_matcher']['target_action'] is \
            handler['target_lifecycle_node']
    assert sorted(h['target_lifecycle_node']['executable'] for h in handlers) == sorted(managed)


def test_default_params_file_is_installed(description):
    declared = {a['name']: a for a in of_type(description, 'DeclareLaunchArgument')}
    parts = declared['params_file']['default_value']['substitutions']
    share, *rest = parts
    assert type(share).__name__ == 'FindPackageShare' and share['package'] == PACKAGE
    # setup.py installs config/ below share/isoglide_ros/config
    assert rest[0] == 'config' and (REPO.joinpath(*rest)).is_file(), rest


def test_is_installed_by_setup_py():
    assert "files('launch/*.launch.py')" in (REPO / 'setup.py').read_text()
    assert LAUNCH_FILE.name.endswith('.launch.py')
