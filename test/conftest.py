"""Shared fixtures and the network rule for the whole suite.

* ``repo_root``, ``default_config_path``: where the project and its embedded default are.
* Tests marked ``ros`` start rclpy. They run only inside a network namespace whose only
  interface is ``lo`` (``make test`` runs pytest through ``scripts/in-loopback-netns``),
  so DDS discovery cannot reach any other machine (DESIGN.md section 8). Elsewhere they
  are skipped with a message that says why; under ``make test`` they are never skipped
  (if the namespace script said it created one and we are not in it, they fail).
"""
from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
from hypothesis import settings

import gear_twin  # noqa: F401  (applies ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)

REPO_ROOT = Path(__file__).resolve().parents[1]

# Property tests (hypothesis): the suite draws the same examples on every machine
# (``derandomize``: the draws follow from each test's source), so that a green suite on
# one machine is green on CI, and a failing draw is reproducible. Exploring new draws is a
# separate run: ``GEAR_TWIN_HYPOTHESIS=explore make test`` (random draws, 4x the
# examples); a case it finds is pinned with ``@example`` (docs/testing.md).
settings.register_profile('suite', derandomize=True, print_blob=True)
settings.register_profile('explore', derandomize=False, print_blob=True,
                          max_examples=4 * settings.default.max_examples)
settings.load_profile(os.environ.get('GEAR_TWIN_HYPOTHESIS', 'suite'))

# pytest-xdist workers (``make test`` runs two): each worker's ROS graph on its own DDS
# domain, so that two ROS tests running at once on the loopback never see each other's
# topics (a worker's child processes inherit it). The worker *claims* it the way a
# ``gear-twin rig`` run does (an flock held for the worker's life,
# gear_twin.runtime.domain), so that a rig run started by a test moves to a domain no
# worker uses instead of landing in the other worker's graph. Unset outside xdist: 0.
_XDIST_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')
_WORKER_DOMAIN = None
if _XDIST_WORKER.startswith('gw') and 'ROS_DOMAIN_ID' not in os.environ:
    from gear_twin.runtime.domain import claim_domain
    _WORKER_DOMAIN = claim_domain(40 + int(_XDIST_WORKER[2:]))
    os.environ['ROS_DOMAIN_ID'] = str(_WORKER_DOMAIN.domain_id)
# ... and one LTCA kernel thread per worker (the two workers fill the two cores, as the
# GA's pool workers do); test_ltca_threads.py sets its own
if _XDIST_WORKER.startswith('gw'):
    os.environ.setdefault('GEAR_TWIN_LTCA_THREADS', '1')


def network_interfaces() -> list[str]:
    """Interfaces of this process's network namespace (netlink; /sys/class/net would show
    the namespace that mounted /sys, which is wrong after ``unshare -n``)."""
    return sorted(name for _index, name in socket.if_nameindex())


def in_loopback_netns() -> bool:
    """True if the only network interface visible to this process is ``lo``."""
    return network_interfaces() == ['lo']


def _ros_skip_reason() -> str | None:
    if in_loopback_netns():
        return None
    interfaces = ', '.join(network_interfaces())
    if os.environ.get('GEAR_TWIN_NETNS') == 'loopback':
        pytest.fail(f'scripts/in-loopback-netns reported a loopback-only namespace, but '
                    f'this process sees interfaces: {interfaces}', pytrace=False)
    return (f'ROS test SKIPPED: not inside a loopback-only network namespace (interfaces: '
            f'{interfaces}); run it with `make test` (pytest via scripts/in-loopback-netns, '
            f'which needs root / CAP_SYS_ADMIN for `unshare -n`)')


def pytest_configure(config: pytest.Config) -> None:
    # setup.cfg [tool:pytest] registers these too; repeated here so that a run with
    # another rootdir / config file still knows them (--strict-markers safe)
    config.addinivalue_line('markers', 'ros: needs rclpy and a loopback-only network '
                                       'namespace (make test provides one)')
    config.addinivalue_line('markers', 'slow: takes more than about a minute')


#: the longest modules of the default suite (seconds measured in one process, the table of
#: docs/testing.md, longest first): collected first, so that the two ``make test`` workers
#: (``--dist loadfile`` hands out whole modules in collection order) do not end with one
#: long module running while the other worker has nothing left; the rest keep their order
LONGEST_FIRST = ('test_reliability_faults', 'test_rig', 'test_mutation', 'test_report',
                 'test_shafts_time', 'test_real_rig', 'test_fe_compliance', 'test_packaging',
                 'test_grating_bridge', 'test_report_browser', 'test_verification',
                 'test_reliability_property', 'test_real_rig_rates', 'test_reliability_pass2',
                 'test_runup_twin', 'test_reliability_pass3', 'test_reliability_cli',
                 'test_reliability_nodes', 'test_nodes')


def pytest_collection_modifyitems(session, config, items) -> None:
    """Reorder the collected tests: the :data:`LONGEST_FIRST` modules first (a stable sort:
    the order inside a module and among the other modules is kept)."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda it: rank.get(it.path.stem, len(rank)))


#: environment variable that runs the ``slow`` tests too (as ``-m slow`` selects them)
SLOW_VAR = 'GEAR_TWIN_SLOW'


def _slow_selected(config: pytest.Config) -> bool:
    return 'slow' in (config.getoption('markexpr') or '') or bool(os.environ.get(SLOW_VAR))


def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker('slow') is not None and not _slow_selected(item.config):
        pytest.skip(f'slow: run with -m slow or {SLOW_VAR}=1')
    if item.get_closest_marker('ros') is not None:
        reason = _ros_skip_reason()
        if reason:
            pytest.skip(reason)


@pytest.fixture
def require_loopback_netns() -> None:
    """Skip (with the reason) unless inside a loopback-only network namespace.

    Tests marked ``ros`` get this automatically; use the fixture for a test that starts
    DDS in some other way (e.g. a subprocess running a node).
    """
    reason = _ros_skip_reason()
    if reason:
        pytest.skip(reason)


@pytest.fixture(scope='session')
def repo_root() -> Path:
    """The project root (the folder holding package.xml)."""
    return REPO_ROOT


@pytest.fixture(scope='session')
def default_config_path() -> Path:
    """The embedded default config, as the package finds it (gear_twin.runtime.resources)."""
    from gear_twin.runtime.resources import config_path
    return config_path('bev_input_stage.yaml')


@pytest.fixture(scope="session")
def cfg():
    """The embedded default config (the paper's pair); frozen, so shared by all tests."""
    from gear_twin.config.loader import load_config
    return load_config()


@pytest.fixture(scope="session")
def geo(cfg):
    """GearGeometry of the embedded default config."""
    from gear_twin.core.geometry import GearGeometry
    return GearGeometry.from_config(cfg)


@pytest.fixture
def graph():
    """ROS nodes spun in this process (``test_nodes.Graph``; ``ros`` tests only), closed
    after the test: shared by the node, real-rig and recorder modules."""
    from test_nodes import Graph
    g = Graph()
    try:
        yield g
    finally:
        g.close()
