"""A node's own section of a parameter file beats the shared ``/**`` section, in any order.

rclpy (Jazzy, 7.1) merges the sections of a parameter file that match a node in the order
they appear in the file, the last one winning: with ``simulator_node:`` written before
``/**:``, the shared value wins over the node's own, and even over a ``-p`` given on the
command line (test/nodes/test_param_files.py shows both). rclcpp applies the wildcard
sections first and the node's own after, whatever the order, as the ROS documentation
describes. :func:`own_sections_first` gives an rclpy node that behaviour: before the node
declares anything, it re-reads the ``--params-file`` files of its arguments and sets each
overridden value to, by increasing precedence, the wildcard sections (``/**``, any
pattern with ``*``) of every file in order, then the node's own sections (``name``,
``/name``, ``/ns/name``) of every file in order, then ``-p name:=value``.
"""

import fnmatch
import sys

import yaml
from rclpy.parameter import Parameter


def own_sections_first(node, cli_args=None, args=None):
    """Rewrite the node's parameter overrides with the precedence described above.

    A value given to the Node's constructor (``parameter_overrides``, which rclpy lets win
    over files and ``-p``) is kept: only a value that is what rcl read from the files and
    ``-p`` is rewritten.

    Args:
        node: an rclpy Node that has declared nothing yet.
        cli_args: the node's own arguments (Node(cli_args=...)), after the global ones.
        args: the global arguments (default sys.argv, what rclpy.init reads by default).

    Returns:
        The names whose override was changed (what rclpy would have got wrong).
    """
    sections = given_sections(node, cli_args, args)
    if sections is None:
        return []
    wildcard, own, assignments, as_rcl_reads = sections
    resolved = {**wildcard, **own, **assignments}
    overrides = getattr(node, '_parameter_overrides', {})   # rclpy keeps no public accessor
    changed = []
    for key, value in resolved.items():
        current = overrides.get(key)
        if (current is not None and not _same(current.value, value)
                and _same(current.value, as_rcl_reads.get(key))):
            overrides[key] = Parameter(key, value=value)
            changed.append(key)
    return changed


def given_sections(node, cli_args=None, args=None):
    """What the node's arguments give it, by source: (wildcard sections, its own sections,
    -p assignments, all of them merged as rclpy 7.1 merges them: -p first, then the
    sections in file order, the later winning), each a {dotted name: value} dict, the later
    file winning within each; None if a parameter file cannot be read (rcl refuses it and
    says why)."""
    arguments = list(sys.argv if args is None else args) + list(cli_args or [])
    files, assignments = _ros_arguments(arguments)
    name = node.get_name()
    fqn = node.get_fully_qualified_name()
    cli = {key: value for target, key, value in assignments if target in (None, name, fqn)}
    wildcard, own, as_rcl_reads = {}, {}, dict(cli)
    for path in files:
        try:
            with open(path, encoding='utf-8') as stream:
                document = yaml.safe_load(stream) or {}
        except (OSError, yaml.YAMLError):
            return None          # rcl has refused, or will refuse, the file itself
        if not isinstance(document, dict):
            return None
        for section, body in document.items():
            if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
                continue
            values = _flatten(body['ros__parameters'])
            if '*' in str(section):
                if not section_matches(str(section), fqn):
                    continue
                wildcard.update(values)
            elif '/' + str(section).lstrip('/') == fqn:
                own.update(values)
            else:
                continue
            as_rcl_reads.update(values)
    return wildcard, own, cli, as_rcl_reads


def _same(a, b):
    if hasattr(a, 'tolist'):
        a = a.tolist()
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return list(a) == list(b)
    return a == b


def _ros_arguments(arguments):
    """(params files in order, [(node or None, name, value)] of -p) from ROS arguments."""
    files, assignments = [], []
    inside = False
    it = iter(arguments)
    for arg in it:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside and arg == '--params-file':
            files.append(next(it, ''))
        elif inside and arg in ('-p', '--param'):
            assignment = next(it, '')
            key, sep, text = assignment.partition(':=')
            if not sep:
                continue
            target, colon, key = key.rpartition(':')
            try:
                value = yaml.safe_load(text)
            except yaml.YAMLError:
                continue
            assignments.append((target if colon else None, key, value))
    return files, assignments


def section_matches(pattern, fqn):
    """rcl's node-name wildcards: '*' one token, '**' any number of tokens."""
    pattern = '/' + pattern.lstrip('/')
    if pattern == '/**':
        return True
    parts, names = pattern.strip('/').split('/'), fqn.strip('/').split('/')
    return _match_parts(parts, names)


def _match_parts(parts, names):
    if not parts:
        return not names
    if parts[0] == '**':
        return any(_match_parts(parts[1:], names[i:]) for i in range(len(names) + 1))
    return bool(names) and fnmatch.fnmatchcase(names[0], parts[0]) and _match_parts(
        parts[1:], names[1:])


def _flatten(values, prefix=''):
    """Nested YAML mappings as rcl names them: {'arm_a': {'slider_mass': 1}} ->
    {'arm_a.slider_mass': 1}."""
    out = {}
    for key, value in values.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flatten(value, name + '.'))
        else:
            out[name] = value
    return out
