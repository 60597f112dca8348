"""Where the package's installed data (urdf/, config/) lives.

Installed by colcon, the files are under share/jethr2_control of an ament prefix; in a
plain venv install they are under <venv>/share/jethr2_control; in an editable install
they are in the source tree. The first of these that exists wins.
"""
import contextlib
import os
import sys
from pathlib import Path

PACKAGE = 'jethr2_control'


def share_dir() -> Path:
    candidates = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        with contextlib.suppress(PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset
            candidates.append(Path(get_package_share_directory(PACKAGE)))
    except ImportError:
        pass
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE)
    candidates.append(Path(__file__).resolve().parents[1])
    for path in candidates:
        if (path / 'urdf' / 'jethr2.urdf').is_file():
            return path
    raise FileNotFoundError(
        f'cannot find the {PACKAGE} share directory (looked in '
        f'{", ".join(map(str, candidates))}); is the package installed?')


def urdf_path() -> Path:
    return share_dir() / 'urdf' / 'jethr2.urdf'


def config_path(name: str | Path) -> Path:
    """Path of config/<name>; an absolute or existing path is returned as it is."""
    if os.path.isabs(name) or Path(name).exists():
        return Path(name)
    return share_dir() / 'config' / name
