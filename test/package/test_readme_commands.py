"""The README's command lines work as written, after its set-up command (the venv's `bin/`
on PATH), as a user types them: each console-script line runs in a folder of its own (the
repository's config/ and msg_examples/ beside it, as from the root), `python -m` from a
folder without the package, every command's `--help`. Lines that need a ROS workspace
(`ros2 run`, `ros2 launch`, `colcon build`) are not run, but what they name must exist: the
executable, the launch file and its arguments, the command's options, the files."""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from isoglide_ros.cli import demo as demo_cli
from isoglide_ros.cli import describe as describe_cli
from isoglide_ros.cli import excitation as excitation_cli
from isoglide_ros.cli import force_profile as force_profile_cli
from isoglide_ros.cli import identify as identify_cli
from isoglide_ros.tools.executables import ENTRY_POINTS
from pkgtest import PACKAGE, REPO, clean_env

README = REPO / 'README.md'
BIN = Path(sys.executable).parent   # the venv the suite runs in: `make test`'s .venv
RUN_TIMEOUT = 60.0                  # s, for one command (each takes about a second)
# the package's commands that are not nodes: their options parse without ROS
COMMANDS = ('demo', 'force_profile', 'identify', 'excitation', 'record', 'describe')
# what a user runs around the package's own commands, not checked beyond the files it names
SHELL = {'source', 'mkdir', 'cd', 'git', 'echo', 'sudo', 'rosdep', 'colcon', 'pip'}
REPO_FILE = re.compile(r'(?:^|isoglide_ros/)((?:config|msg_examples|launch|rosdep)/[\w.-]+\.\w+)')
CAT = re.compile(r'\$\(cat ([^)\s]+)\)')


def parse_args(name, argv):
    """The command's own argument parser on `argv` (argparse exits on an unknown option)."""
    if name == 'record':
        from isoglide_ros.nodes import record_node
        return record_node.parse_args(argv)
    module = {'demo': demo_cli, 'force_profile': force_profile_cli, 'identify': identify_cli,
              'excitation': excitation_cli, 'describe': describe_cli}[name]
    return module.parse_args(argv)


def readme_commands():
    """Every simple command of the README's ```sh blocks, as its words: continuation lines
    joined, comments dropped, `a && b`, `a | b` and `a; b` apart."""
    text = README.read_text(encoding='utf-8')
    commands = []
    for block in re.findall(r'^```sh\n(.*?)^```', text, re.M | re.S):
        for line in block.replace('\\\n', ' ').splitlines():
            lexer = shlex.shlex(line, posix=True, punctuation_chars='|&;')
            lexer.whitespace_split = True
            words, command = list(lexer), []
            for word in words + [';']:
                if word in ('&&', '|', ';', '||'):
                    if command:
                        commands.append(command)
                    command = []
                else:
                    command.append(word)
    return commands


COMMAND_LINES = readme_commands()


def launch_arguments(name='isoglide.launch.py'):
    source = (REPO / 'launch' / name).read_text(encoding='utf-8')
    return set(re.findall(r"DeclareLaunchArgument\(\s*'(\w+)'", source))


def check_named_files(words, written):
    """The repository files a command names exist; a `$(cat FILE)` is one of them or a file
    an earlier command of the README wrote."""
    missing = []
    for word in words:
        missing += [f for f in REPO_FILE.findall(word) if not (REPO / f).is_file()]
        missing += [f for f in CAT.findall(word) if f not in written
                    and not (REPO / f).is_file()]
    return missing


def test_the_readme_has_commands_of_each_kind():
    firsts = {words[0] for words in COMMAND_LINES}
    assert {'make', 'export', 'force_profile', 'ros2'} <= firsts, firsts
    assert any(w[:2] == ['ros2', 'launch'] for w in COMMAND_LINES)


def test_every_command_is_known_and_names_what_exists():
    """Each line is one the suite knows how to check (a new kind of line must be taught
    here), and names only executables, launch arguments, options and files that exist."""
    targets = set(re.findall(r'^(\w+):', (REPO / 'Makefile').read_text(), re.M))
    written, problems = set(), []
    for words in COMMAND_LINES:
        line = ' '.join(words)
        first, rest = words[0], words[1:]
        problems += [f'{line}: no {f}' for f in check_named_files(words, written)]
        for option in ('--output', '-o'):
            if option in rest[:-1]:
                written.add(rest[rest.index(option) + 1])
        if first == 'make':
            problems += [f'{line}: no make target {t}' for t in rest if t not in targets]
        elif first == 'export':
            if not re.search(r'PATH=.*\.venv/bin', line):
                problems.append(f'{line}: puts no .venv/bin on PATH')
        elif first in COMMANDS or first.endswith('/python'):
            pass                                       # run by the tests below
        elif first == 'ros2' and rest[:2] == ['run', PACKAGE]:
            executable = rest[2]
            if executable not in ENTRY_POINTS:
                problems.append(f'{line}: no executable {executable}')
            elif executable in COMMANDS:
                parse_args(executable, rest[3:])       # exits (SystemExit) on a bad option
        elif first == 'ros2' and rest[:2] == ['launch', PACKAGE]:
            if not (REPO / 'launch' / rest[2]).is_file():
                problems.append(f'{line}: no launch/{rest[2]}')
                continue
            declared = launch_arguments(rest[2])
            unknown = [a.split(':=')[0] for a in rest[3:] if a.split(':=')[0] not in declared]
            problems += [f'{line}: the launch file has no argument {a}' for a in unknown]
        elif first == 'ros2' and rest[:1] in (['topic'], ['param'], ['bag']):
            pass                                       # a running graph's; files checked
        elif first not in SHELL:
            problems.append(f'{line}: a kind of command this test does not check')
    assert not problems, '\n'.join(problems)


def run_folder(tmp_path, index):
    """A folder of its own with the repository's config/ and msg_examples/ beside it (the
    README's relative paths read as from the root), and no package to import."""
    folder = tmp_path / f'run{index}'
    folder.mkdir()
    for name in ('config', 'msg_examples'):
        (folder / name).symlink_to(REPO / name, target_is_directory=True)
    return folder


def start(argv, cwd):
    env = clean_env(PATH=os.pathsep.join([str(BIN), os.environ.get('PATH', '')]))
    return subprocess.Popen([str(a) for a in argv], cwd=cwd, env=env, text=True,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)


def finish(runs):
    """Wait for every (what, process); the failures, with their output."""
    failures = []
    for what, process in runs:
        try:
            out, _ = process.communicate(timeout=RUN_TIMEOUT)
        except subprocess.TimeoutExpired:
            process.kill()
            out, _ = process.communicate()
        if process.returncode != 0:
            failures.append(f'{what} exited {process.returncode}:\n{out[-2000:]}')
    return failures


def test_the_set_up_puts_the_commands_in_the_venv():
    """After `make venv` (make demo, make test) the package's console scripts are in the
    venv's bin/ (a fresh clone's `force_profile` was once not found)."""
    missing = [n for n in ENTRY_POINTS if not (BIN / n).is_file()]
    assert not missing, (f'{BIN} lacks {missing}: the venv holds the package, editable '
                         '(the Makefile\'s venv recipe; rebuild it with make venv)')


def test_the_console_script_lines_run_as_written(tmp_path):
    """Every README line that starts with one of the package's commands, or the venv's
    python, run as typed (demo's whole run is the demo test's: its options parse here);
    and every command's --help."""
    runs = []
    for index, words in enumerate(COMMAND_LINES):
        first = words[0]
        if first.endswith('/python'):
            assert first == '.venv/bin/python', words
            runs.append((' '.join(words), start([BIN / 'python', *words[1:]],
                                                run_folder(tmp_path, index))))
        elif first == 'demo':
            parse_args('demo', words[1:])
        elif first in COMMANDS:
            runs.append((' '.join(words), start(words, run_folder(tmp_path, index))))
    assert runs, 'the README shows none of the package\'s commands'
    for name in COMMANDS:
        runs.append((f'{name} --help', start([name, '--help'], tmp_path)))
    failures = finish(runs)
    assert not failures, '\n\n'.join(failures)


def test_one_name_for_the_parameter_file():
    """--params-file, ROS's word, for every command; --params still reads as it (argparse
    takes a unique prefix)."""
    base = {'identify': ['--csv', 'run.csv', '--output', 'out.yaml'],
            'excitation': ['--output', 'excitation.yaml'], 'force_profile': [], 'demo': [],
            'describe': []}
    for name, argv in base.items():
        for option in ('--params-file', '--params'):
            assert parse_args(name, [*argv, option, 'robot.yaml']).params_file == 'robot.yaml'


@pytest.mark.parametrize('option, env, expected', [
    (None, {'ROS_DOMAIN_ID': '42'}, 42),
    (7, {'ROS_DOMAIN_ID': '42'}, 7),
    (None, {'ROS_DOMAIN_ID': ' '}, None),
    (None, {}, None),
])
def test_the_demo_runs_on_the_domain_the_user_set(option, env, expected):
    """`ros2 topic echo` beside the demo sees its nodes: a set ROS_DOMAIN_ID is its domain,
    --domain-id still wins, and without either it takes one of its own (1-100)."""
    domain, whence = demo_cli.demo_domain(option, env)
    if expected is None:
        assert 1 <= domain <= 100 and 'ROS_DOMAIN_ID' in whence
    else:
        assert domain == expected


def test_the_demo_refuses_a_domain_that_is_no_number():
    with pytest.raises(ValueError, match='ROS_DOMAIN_ID'):
        demo_cli.demo_domain(None, {'ROS_DOMAIN_ID': 'robot1'})
