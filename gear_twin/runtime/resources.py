"""Where the embedded default files (``config/``) are found, however gear_twin is installed.

Places tried, in order (the first that exists wins):

1. ``$GEAR_TWIN_CONFIG_DIR`` — a user override (must be an existing folder if set);
2. the source tree — ``<repo>/config`` next to ``<repo>/package.xml`` (a checkout, or
   ``pip install -e .`` / ``colcon build --symlink-install`` of it);
3. the ament share folder — ``<prefix>/share/gear_twin/config`` found through
   ``ament_index_python`` (``colcon build`` + ``source install/setup.bash``);
4. the copy shipped inside the package — ``gear_twin/_config`` (``setup.py`` maps
   ``config/`` to it as package data, so a plain ``pip install .`` has it too).

:func:`config_path` looks for a file name in each of these places in turn, so a user
folder in ``$GEAR_TWIN_CONFIG_DIR`` may hold only the files it overrides.

>>> config_path('bev_input_stage.yaml').name
'bev_input_stage.yaml'
"""
from __future__ import annotations

import os
from pathlib import Path

from gear_twin.errors import ConfigError

PACKAGE_NAME = 'gear_twin'
#: environment variable naming a folder that overrides the embedded config files
CONFIG_DIR_VAR = 'GEAR_TWIN_CONFIG_DIR'

_HERE = Path(__file__).resolve().parents[1]   # the gear_twin package folder


def _env_dir() -> Path | None:
    value = os.environ.get(CONFIG_DIR_VAR)
    if not value:
        return None
    path = Path(value).expanduser()
    if not path.is_dir():
        raise ConfigError(f'{CONFIG_DIR_VAR}={value!r} is not a folder')
    return path


def _source_dir() -> Path | None:
    root = _HERE.parent
    if (root / 'package.xml').is_file() and (root / 'config').is_dir():
        return root / 'config'
    return None


def _ament_dir() -> Path | None:
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory(PACKAGE_NAME)
    except (ImportError, LookupError, OSError, ValueError):
        # not installed / AMENT_PREFIX_PATH unset / gear_twin not in the index
        return None
    path = Path(share) / 'config'
    return path if path.is_dir() else None


def _package_data_dir() -> Path | None:
    path = _HERE / '_config'
    return path if path.is_dir() else None


def config_dirs() -> list[Path]:
    """Every existing config folder, in the order they are searched."""
    found: list[Path] = []
    for probe in (_env_dir, _source_dir, _ament_dir, _package_data_dir):
        path = probe()
        if path is not None and path not in found:
            found.append(path)
    return found


def config_dir() -> Path:
    """The first existing config folder (see the module docstring for the order).

    Raises :class:`~gear_twin.errors.ConfigError` if there is none (a broken install).
    """
    dirs = config_dirs()
    if not dirs:
        raise ConfigError(
            f'no gear_twin config folder found: set {CONFIG_DIR_VAR}, or reinstall the '
            f'package (pip install . / colcon build)')
    return dirs[0]


def config_path(name: str) -> Path:
    """Path of the config file ``name`` (e.g. ``'bev_input_stage.yaml'``).

    The first config folder that holds ``name`` wins. Raises
    :class:`~gear_twin.errors.ConfigError` naming the file and the folders searched.
    """
    dirs = config_dirs()
    for folder in dirs:
        path = folder / name
        if path.is_file():
            return path
    searched = ', '.join(str(d) for d in dirs) or 'no config folder found'
    raise ConfigError(f'config file {name!r} not found (searched: {searched})')
