"""Packaging: package.xml declares what the code imports, requirements.txt pins it,
``colcon build`` produces a working ROS 2 install, and the embedded config is found in
every way the package can be installed (source tree, colcon/ament, plain wheel).

The colcon build and the wheel build each take ~10-20 s on the 2-core machine; they run
once per module (fixtures) and are part of the default suite.
"""
from __future__ import annotations

import ast
import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = 'bev_input_stage.yaml'

#: import name -> rosdep key declared in package.xml (non-ROS Python packages)
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
}
#: folders (top level) never copied into the colcon workspace
NOT_SOURCE = {'.git', '.venv', 'venv', 'build', 'install', 'log', 'bags', 'reports',
              'dist', '.eggs', '.pytest_cache', '.hypothesis'}


def _norm(dist: str) -> str:
    return re.sub(r'[-_.]+', '-', dist).lower()


def _package_xml() -> ET.Element:
    return ET.parse(REPO / 'package.xml').getroot()


def _deps(root: ET.Element, *tags: str) -> set[str]:
    return {e.text.strip() for tag in tags for e in root.iter(tag) if e.text}


def _console_scripts() -> dict[str, str]:
    """name -> 'module:function' of every console script in setup.py."""
    text = (REPO / 'setup.py').read_text()
    return dict(re.findall(r"'\s*([\w.-]+)\s*=\s*([\w.]+:\w+)\s*'", text))


def _requirements() -> dict[str, str]:
    pins = {}
    for line in (REPO / 'requirements.txt').read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            name, _, version = line.partition('==')
            pins[_norm(name)] = version
    return pins


def _imports(folder: Path) -> dict[str, set[str]]:
    """top-level module imported -> files importing it (absolute imports only)."""
    found: dict[str, set[str]] = {}
    for path in sorted(folder.rglob('*.py')):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                found.setdefault(name.split('.')[0], set()).add(str(path.relative_to(REPO)))
    return found


# --------------------------------------------------------------------------- package.xml

def test_package_xml_is_format_3_ament_python() -> None:
    root = _package_xml()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == 'gear_twin'
    assert root.findtext('export/build_type') == 'ament_python'


def test_versions_agree() -> None:
    """package.xml, setup.py and gear_twin.__version__ carry the same version."""
    import gear_twin
    setup_version = re.search(r"version='([^']+)'", (REPO / 'setup.py').read_text()).group(1)
    assert _package_xml().findtext('version') == setup_version == gear_twin.__version__


@pytest.mark.parametrize('folder, tags', [
    ('gear_twin', ('depend', 'exec_depend')),
    ('test', ('depend', 'exec_depend', 'test_depend')),
])
def test_every_import_is_declared(folder: str, tags: tuple[str, ...]) -> None:
    """Each third-party module imported by gear_twin/ (or test/) is declared: a ROS package
    (installed from a ``ros-*`` wheel) as a <depend>/<exec_depend> (test/: also
    <test_depend>) of the same name; any other as a direct pin in requirements.txt, and
    with its rosdep key in package.xml where it has one (ROSDEP_KEYS)."""
    declared = _deps(_package_xml(), *tags)
    pins = _requirements()
    dists = importlib.metadata.packages_distributions()
    local = {'gear_twin', 'conftest'} | {p.stem for p in (REPO / 'test').glob('*.py')}
    problems = []
    for module, files in sorted(_imports(REPO / folder).items()):
        if module in sys.stdlib_module_names or module in local:
            continue
        where = ', '.join(sorted(files))
        names = [_norm(d) for d in dists.get(module, [])]
        if not names:
            problems.append(f'{module} ({where}): not installed by requirements.txt')
        elif any(n.startswith('ros-') for n in names):
            if module not in declared:
                problems.append(f'{module} ({where}): ROS package missing from package.xml '
                                f'<{"|".join(tags)}>')
        else:
            if not any(n in pins for n in names):
                problems.append(f'{module} ({where}): distribution {names} not pinned in '
                                f'requirements.txt')
            key = ROSDEP_KEYS.get(module)
            if key and key not in declared:
                problems.append(f'{module} ({where}): rosdep key {key} missing from '
                                f'package.xml')
    assert not problems, '\n'.join(problems)


#: the ROS-graph benchmarks (``gear-twin bench --only rig``) drive the graph from outside,
#: as the ROS tests do: they are the one other place that imports rclpy (ARCHITECTURE)
def test_rclpy_only_in_nodes() -> None:
    """Only gear_twin/nodes/ imports rclpy (ARCHITECTURE): the science core never does, and
    the ROS-graph benchmarks drive the graph through nodes/bench_*.py."""
    offenders = sorted(f for f in _imports(REPO / 'gear_twin').get('rclpy', set())
                       if not f.startswith('gear_twin/nodes/'))
    assert not offenders, f'rclpy imported outside gear_twin/nodes/: {offenders}'


def test_requirements_are_pinned() -> None:
    pins = _requirements()
    assert pins and all(re.fullmatch(r'[\w.+]+', v) for v in pins.values()), pins
    for needed in ('ros-jazzy-rclpy', 'numpy', 'scipy', 'pyyaml', 'pytest', 'colcon-core'):
        assert needed in pins


# ----------------------------------------------------------------------------- resources

def test_config_found_in_source_tree(monkeypatch: pytest.MonkeyPatch,
                                     default_config_path: Path) -> None:
    from gear_twin.runtime import resources
    monkeypatch.delenv(resources.CONFIG_DIR_VAR, raising=False)
    assert resources.config_dir() == REPO / 'config'
    assert default_config_path == REPO / 'config' / DEFAULT_CONFIG


def test_config_dir_override(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """$GEAR_TWIN_CONFIG_DIR wins, and files it lacks fall through to the embedded ones."""
    from gear_twin.runtime import resources
    (tmp_path / 'extra.yaml').write_text('a: 1\n')
    monkeypatch.setenv(resources.CONFIG_DIR_VAR, str(tmp_path))
    assert resources.config_dir() == tmp_path
    assert resources.config_path('extra.yaml') == tmp_path / 'extra.yaml'
    assert resources.config_path(DEFAULT_CONFIG) == REPO / 'config' / DEFAULT_CONFIG


def test_config_errors_name_the_problem(monkeypatch: pytest.MonkeyPatch,
                                        tmp_path: Path) -> None:
    from gear_twin.runtime import resources
    from gear_twin.errors import ConfigError
    with pytest.raises(ConfigError, match='no_such.yaml'):
        resources.config_path('no_such.yaml')
    monkeypatch.setenv(resources.CONFIG_DIR_VAR, str(tmp_path / 'missing'))
    with pytest.raises(ConfigError, match=resources.CONFIG_DIR_VAR):
        resources.config_dir()


# ------------------------------------------------------------------------- netns script

def test_netns_script_keeps_exit_status_and_sets_localhost() -> None:
    script = REPO / 'scripts' / 'in-loopback-netns'
    env = {k: v for k, v in os.environ.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    code = ('import os, socket, sys; '
            'print(os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], os.environ["GEAR_TWIN_NETNS"],'
            ' [n for _, n in socket.if_nameindex()]); sys.exit(7)')
    proc = subprocess.run([str(script), sys.executable, '-c', code], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 7, proc.stderr
    discovery, netns, _ifaces = proc.stdout.split(' ', 2)
    assert discovery == 'LOCALHOST'
    if netns == 'loopback':
        assert proc.stdout.strip().endswith("['lo']")


# -------------------------------------------------------------------------- colcon build

def _copy_source(dest: Path) -> None:
    def ignore(folder: str, names: list[str]) -> set[str]:
        top = Path(folder).resolve() == REPO
        return {n for n in names
                if n == '__pycache__' or n.endswith('.egg-info') or (top and n in NOT_SOURCE)}
    shutil.copytree(REPO, dest, ignore=ignore)


def _site_packages(prefix: Path) -> Path:
    found = sorted(p.parent for p in prefix.glob('**/*-packages/gear_twin'))
    assert len(found) == 1, f'gear_twin installed in {found} under {prefix}'
    return found[0]


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``colcon build`` of a copy of the package in a fresh workspace; its install prefix."""
    ws = tmp_path_factory.mktemp('colcon_ws')
    _copy_source(ws / 'src' / 'gear_twin')
    env = dict(os.environ, COLCON_HOME=str(ws / '.colcon'))
    for var in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'PYTHONPATH'):
        env.pop(var, None)
    proc = subprocess.run(
        [sys.executable, '-m', 'colcon', 'build', '--base-paths', 'src'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f'colcon build failed:\n{proc.stdout}\n{proc.stderr}'
    return ws / 'install' / 'gear_twin'


def _run_installed(prefix: Path, args: list[str], ament: bool,
                   cwd: Path) -> subprocess.CompletedProcess:
    """Run with the environment ``source install/setup.bash`` would give."""
    env = dict(os.environ, PYTHONPATH=str(_site_packages(prefix)))
    env.pop('GEAR_TWIN_CONFIG_DIR', None)
    if ament:
        env['AMENT_PREFIX_PATH'] = str(prefix)
    else:
        env.pop('AMENT_PREFIX_PATH', None)
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


def test_colcon_install_layout(colcon_install: Path) -> None:
    """Console scripts where `ros2 run` looks, the ament index marker, package.xml and the
    embedded config under share/."""
    prefix = colcon_install
    scripts = prefix / 'lib' / 'gear_twin'
    missing = [s for s in _console_scripts() if not (scripts / s).is_file()]
    assert not missing, f'not in {scripts}: {missing}'
    assert (prefix / 'share/ament_index/resource_index/packages/gear_twin').is_file()
    assert (prefix / 'share/gear_twin/package.xml').is_file()
    assert (prefix / 'share/gear_twin/config' / DEFAULT_CONFIG).is_file()
    assert (_site_packages(prefix) / 'gear_twin' / '_config' / DEFAULT_CONFIG).is_file()


def test_colcon_installed_script_runs(colcon_install: Path, tmp_path: Path) -> None:
    proc = _run_installed(colcon_install,
                          [str(colcon_install / 'lib/gear_twin/gear-twin'), '--help'],
                          ament=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert 'gear-twin' in proc.stdout


@pytest.mark.parametrize('ament, expected', [
    (True, 'share/gear_twin/config'),        # sourced workspace: the ament share folder
    (False, 'gear_twin/_config'),            # not sourced: the copy inside the package
])
def test_colcon_installed_package_finds_config(colcon_install: Path, tmp_path: Path,
                                               ament: bool, expected: str) -> None:
    code = ('import gear_twin, gear_twin.runtime.resources as r; '
            'print(gear_twin.__file__); print(r.config_path("%s"))' % DEFAULT_CONFIG)
    proc = _run_installed(colcon_install, [sys.executable, '-c', code], ament=ament,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    module_file, config = proc.stdout.split()
    assert Path(module_file).is_relative_to(colcon_install)  # not the source tree
    assert Path(config).is_relative_to(colcon_install) and expected in config


def test_ament_index_finds_share(colcon_install: Path,
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from ament_index_python.packages import get_package_share_directory
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(colcon_install))
    share = Path(get_package_share_directory('gear_twin'))
    assert share == colcon_install / 'share' / 'gear_twin'
    assert (share / 'config' / DEFAULT_CONFIG).is_file()


# ------------------------------------------------------------------- plain pip install .

def test_wheel_install_finds_config(tmp_path: Path) -> None:
    """``pip install .`` (a wheel; no ament index, no source tree) still has the embedded
    config (package data) and the console scripts as entry points. Offline: the venv's
    setuptools + wheel build it (no build isolation, no index)."""
    src = tmp_path / 'src'
    _copy_source(src)
    target = tmp_path / 'target'
    proc = subprocess.run(
        [sys.executable, '-m', 'pip', 'install', '-q', '--no-deps', '--no-compile',
         '--no-build-isolation', '--no-index', '--target', str(target), str(src)],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    env = dict(os.environ, PYTHONPATH=str(target))
    for var in ('AMENT_PREFIX_PATH', 'GEAR_TWIN_CONFIG_DIR'):
        env.pop(var, None)
    code = ('import gear_twin.runtime.resources as r; print(r.config_path("%s"))' % DEFAULT_CONFIG)
    proc = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()) == target / 'gear_twin' / '_config' / DEFAULT_CONFIG
    dist = next(importlib.metadata.distributions(name='gear_twin', path=[str(target)]))
    scripts = {ep.name: ep.value for ep in dist.entry_points
               if ep.group == 'console_scripts'}
    assert scripts == _console_scripts()
