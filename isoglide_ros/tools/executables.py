"""Where the package's executables come from: installed, a colcon build, or the source tree.

  installed  the package found by ament_index (a sourced colcon install, what `ros2 run`
             starts: <prefix>/lib/isoglide_ros/<name>);
  build      `colcon build` of this source tree into a workspace (a few seconds), then its
             installed executables;
  source     `python -m isoglide_ros.nodes.<name>` (or `isoglide_ros.cli.<name>`) from this
             source tree, which goes on PYTHONPATH;
  auto       installed if found (with every executable), else build if run from a source
             tree with colcon, else source; else, for a pip install (no source tree, no
             ament_index entry with executables: pip puts them in the venv's bin/), the
             modules of the installed package, `python -m`, with the parameter file pip
             installed (<prefix>/share/isoglide_ros/config).

No ROS import at module level (ament_index is imported to look for an install).
"""

import importlib.metadata
import importlib.util
import os
import subprocess
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from isoglide_ros.tools.process_graph import GraphError

PACKAGE = 'isoglide_ros'
NODES = ('simulator_node', 'dynamics_node', 'trajectory_node')
# executable -> its module, as setup.py's console_scripts install them (a test checks)
ENTRY_POINTS = {
    'demo': 'isoglide_ros.cli.demo',
    'force_profile': 'isoglide_ros.cli.force_profile',
    'trajectory_node': 'isoglide_ros.nodes.trajectory_node',
    'dynamics_node': 'isoglide_ros.nodes.dynamics_node',
    'simulator_node': 'isoglide_ros.nodes.simulator_node',
    'record': 'isoglide_ros.nodes.record_node',
    'identify': 'isoglide_ros.cli.identify',
    'excitation': 'isoglide_ros.cli.excitation',
    'describe': 'isoglide_ros.cli.describe',
    'robot_state_node': 'isoglide_ros.nodes.robot_state_node',
}
MODES = ('auto', 'installed', 'build', 'source')
SOURCE_TREE = Path(__file__).resolve().parents[2]
DEFAULT_BUILD_DIR = SOURCE_TREE / 'build' / 'demo_ws'
CONFIG = 'isoglide_t3.yaml'
BUILD_TIMEOUT = 300.0    # s
# variables of a sourced workspace, which must not leak into another one
WORKSPACE_PREFIXES = ('COLCON_', 'AMENT_')
WORKSPACE_VARIABLES = ('PYTHONPATH', 'CMAKE_PREFIX_PATH', 'PYTEST_ADDOPTS')


class Executables:
    """How to start each of the package's executables, with which parameter file and
    environment.

    Attributes:
        how: where they come from, in words.
        params_file: the package's parameter file there.
        env: the environment they run in.
        bin_dir: the folder of the installed executables; None: modules of the source tree.
    """

    def __init__(self, how: str, params_file: str | os.PathLike[str], env: Mapping[str, str],
                 bin_dir: str | os.PathLike[str] | None = None) -> None:
        self.how, self.params_file, self.env = how, str(params_file), dict(env)
        self.bin_dir = None if bin_dir is None else Path(bin_dir)

    @classmethod
    def installed(cls, prefix: str | os.PathLike[str], env: Mapping[str, str] | None = None,
                  how: str | None = None) -> 'Executables':
        """The executables of an install prefix (<prefix>/lib/isoglide_ros), run in `env`
        (default this one's) exactly as given: nothing is added to its PYTHONPATH."""
        prefix = Path(prefix)
        return cls(how or f'installed executables in {prefix}',
                   prefix / 'share' / PACKAGE / 'config' / CONFIG,
                   os.environ if env is None else env, prefix / 'lib' / PACKAGE)

    @classmethod
    def source(cls, env: Mapping[str, str] | None = None) -> 'Executables':
        """The modules of this source tree, run by this interpreter with the tree first on
        PYTHONPATH."""
        env = dict(os.environ if env is None else env)
        env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(SOURCE_TREE),
                                                          env.get('PYTHONPATH')]))
        return cls(f'python -m from {SOURCE_TREE}', SOURCE_TREE / 'config' / CONFIG, env)

    @classmethod
    def package_modules(cls, params_file: str | os.PathLike[str],
                        env: Mapping[str, str] | None = None) -> 'Executables':
        """The modules of the package as installed (a pip install), run by this interpreter,
        which imports them as they are (nothing added to PYTHONPATH)."""
        return cls(f'python -m from the package installed in {SOURCE_TREE}', params_file,
                   os.environ if env is None else env)

    def command(self, name: str) -> list[str]:
        """argv that starts executable `name`. Raises GraphError if there is none."""
        if self.bin_dir is not None:
            path = self.bin_dir / name
            if not os.access(path, os.X_OK):
                raise GraphError(f'not installed: {path}')
            return [str(path)]
        module = ENTRY_POINTS.get(name)
        if module is None or not (SOURCE_TREE / (module.replace('.', '/') + '.py')).is_file():
            raise GraphError(f'no executable {name!r} in {SOURCE_TREE} (executables: '
                             f'{", ".join(ENTRY_POINTS)})')
        return [sys.executable, '-m', module]

    def missing(self, names: Iterable[str]) -> list[str]:
        """Those of `names` that cannot be started."""
        missing = []
        for name in names:
            try:
                self.command(name)
            except GraphError:
                missing.append(name)
        return missing


def find_executables(mode: str = 'auto', build_dir: str | os.PathLike[str] = DEFAULT_BUILD_DIR,
                     progress: Callable[[str], None] | None = None,
                     names: Sequence[str] = NODES) -> 'Executables':
    """The executables `mode` (one of MODES) selects; `names` must all be there.

    Args:
        mode: 'auto', 'installed', 'build' or 'source' (see the module's docstring).
        build_dir: the colcon workspace of 'build'.
        progress: (text) -> None, told about a build.
        names: executables that must exist.

    Raises:
        GraphError: none found (what each way lacked, and what to do), or the build failed.
    """
    if mode not in MODES:
        raise GraphError(f'executables: unknown mode {mode!r}, expected one of {MODES}')
    if mode == 'installed':
        prefix = installed_prefix()
        if prefix is None:
            raise GraphError(f'--nodes installed: {PACKAGE} is not installed where ament_index '
                             'looks (AMENT_PREFIX_PATH): source the install/setup.bash of a '
                             'colcon build, or leave --nodes at auto')
        return _checked(Executables.installed(prefix), names)
    if mode == 'build':
        if not in_source_tree():
            raise GraphError(f'--nodes build: no source tree at {SOURCE_TREE} (an installed '
                             'package: leave --nodes at auto)')
        return _colcon_built(build_dir, progress, names)
    if mode == 'source':
        if not in_source_tree():
            raise GraphError(f'--nodes source: no source tree at {SOURCE_TREE} (an installed '
                             'package: leave --nodes at auto)')
        return _checked(Executables.source(), names)
    # auto: the first way that has every executable
    lacking = []
    prefix = installed_prefix()
    if prefix is not None:
        try:
            return _checked(Executables.installed(prefix), names)
        except GraphError as error:   # e.g. a pip install's ament marker, its scripts in bin/
            lacking.append(f'ament_index: {error}')
    if in_source_tree():
        if has_colcon():
            return _colcon_built(build_dir, progress, names)
        return _checked(Executables.source(), names)
    config = installed_config()
    if config is not None:
        return _checked(Executables.package_modules(config), names)
    lacking.append(f'{PACKAGE} at {SOURCE_TREE}: neither a source tree nor a pip install with '
                   f'its share/{PACKAGE}/config/{CONFIG}')
    raise GraphError('no executables found (' + '; '.join(lacking) + '): run from a source '
                     'tree, pip-install the package, or source a colcon install')


def _colcon_built(build_dir: str | os.PathLike[str], progress: Callable[[str], None] | None,
                  names: Sequence[str]) -> 'Executables':
    """The executables of a colcon build of the source tree into `build_dir`."""
    prefix = colcon_build(Path(build_dir).resolve(), progress=progress)
    env = clean_env(os.environ, keep_ros=True)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(filter(None, [
        str(prefix), os.environ.get('AMENT_PREFIX_PATH')]))
    env['PYTHONPATH'] = str(site_packages(prefix))
    return _checked(Executables.installed(
        prefix, env, f'installed executables of a colcon build in {prefix}'), names)


def _checked(executables: 'Executables', names: Sequence[str]) -> 'Executables':
    missing = executables.missing(names)
    if missing and executables.bin_dir is not None:
        paths = ', '.join(str(executables.bin_dir / n) for n in missing)
        raise GraphError(f'not installed: {paths}')
    if missing:
        raise GraphError(f'no modules in {SOURCE_TREE} for {", ".join(missing)}')
    return executables


def installed_config() -> Path | None:
    """The package's parameter file where pip installed it (<prefix>/share/isoglide_ros/
    config, found through the distribution's file list: a venv, --user or --prefix), or
    None: no distribution of the package, or one without it."""
    try:
        distribution = importlib.metadata.distribution(PACKAGE)
    except importlib.metadata.PackageNotFoundError:
        return None
    for file in distribution.files or ():
        if file.as_posix().endswith(f'share/{PACKAGE}/config/{CONFIG}'):
            path = Path(str(distribution.locate_file(file))).resolve()
            if path.is_file():
                return path
    return None


def installed_prefix() -> Path | None:
    """The install prefix of the package that ament_index finds, or None."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        return Path(get_package_prefix(PACKAGE))
    except (PackageNotFoundError, ValueError, OSError):   # OSError: no AMENT_PREFIX_PATH
        return None


def in_source_tree() -> bool:
    """Whether the package runs from its source tree (package.xml and setup.py beside it)."""
    return (SOURCE_TREE / 'package.xml').is_file() and (SOURCE_TREE / 'setup.py').is_file()


def has_colcon() -> bool:
    """Whether this interpreter can run colcon."""
    return importlib.util.find_spec('colcon_core') is not None


def site_packages(prefix: str | os.PathLike[str]) -> Path:
    """The Python folder of an install prefix."""
    version = f'python{sys.version_info.major}.{sys.version_info.minor}'
    return Path(prefix) / 'lib' / version / 'site-packages'


def clean_env(base: Mapping[str, str] | None = None, keep_ros: bool = False,
              **extra: str) -> dict[str, str]:
    """`base` (default this environment) without a sourced workspace's variables (COLCON_*,
    AMENT_*, PYTHONPATH, CMAKE_PREFIX_PATH, PYTEST_ADDOPTS) and, unless `keep_ros`, without
    ROS_* and RMW_*; plus `extra`. The interpreter's own bootstrap (LD_LIBRARY_PATH of the
    ROS wheels) stays: the executables run on the same Python."""
    prefixes = WORKSPACE_PREFIXES + (() if keep_ros else ('ROS_', 'RMW_'))
    env = {k: v for k, v in (os.environ if base is None else base).items()
           if not k.startswith(prefixes) and k not in WORKSPACE_VARIABLES}
    env.update(extra)
    return env


def colcon_build(root: str | os.PathLike[str], source: str | os.PathLike[str] = SOURCE_TREE,
                 progress: Callable[[str], None] | None = None,
                 timeout: float = BUILD_TIMEOUT, extra_args: Sequence[str] = ()) -> Path:
    """A plain (copying) `colcon build` of `source` into the workspace `root`.

    The build sees no sourced workspace and no user colcon defaults (COLCON_HOME of its
    own); its output goes to <root>/colcon_output.txt.

    Returns:
        The package's install prefix, <root>/install/isoglide_ros.

    Raises:
        GraphError: the build failed, with its output's end.
    """
    root = Path(root)
    if progress:
        progress(f'building {PACKAGE} with colcon into {root} ...')
    root.mkdir(parents=True, exist_ok=True)
    (root / 'COLCON_IGNORE').touch()   # never a package to the source tree's colcon
    cmd = [sys.executable, '-m', 'colcon', '--log-base', str(root / 'log'), 'build',
           '--base-paths', str(source), '--build-base', str(root / 'build'),
           '--install-base', str(root / 'install'), *extra_args]
    try:
        result = subprocess.run(cmd, cwd=root, text=True, stdin=subprocess.DEVNULL,
                                env=clean_env(COLCON_HOME=str(root / 'colcon_home')),
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                timeout=timeout)
    except subprocess.TimeoutExpired as error:
        raise GraphError(f'colcon build: no end within {timeout:g} s') from error
    (root / 'colcon_output.txt').write_text(result.stdout)
    if result.returncode != 0:
        raise GraphError(f'colcon build failed ({result.returncode}):\n{result.stdout[-3000:]}')
    prefix = root / 'install' / PACKAGE
    if not prefix.is_dir():
        raise GraphError(f'colcon built no {PACKAGE} into {root / "install"}:\n'
                         f'{result.stdout[-3000:]}')
    return prefix


__all__ = ['CONFIG', 'DEFAULT_BUILD_DIR', 'ENTRY_POINTS', 'MODES', 'NODES', 'PACKAGE',
           'SOURCE_TREE', 'Executables', 'clean_env', 'colcon_build', 'find_executables',
           'has_colcon', 'in_source_tree', 'installed_config', 'installed_prefix',
           'site_packages']
