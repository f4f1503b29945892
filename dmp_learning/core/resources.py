"""Where the package's data files are: the source tree first, then the installed share directory.

``pip install -e`` does not install ``data_files``, and a colcon install has no source tree next to the
modules, so both places are tried; ament_index is imported only if the first lookup fails.
"""
from __future__ import annotations

from pathlib import Path

PACKAGE = "dmp_learning"


def data_dir(name):
    """Absolute path of the package folder ``name`` (``config`` or ``msg_defs``)."""
    local = Path(__file__).resolve().parents[2] / name
    if local.is_dir():
        return local
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError as exc:
        raise FileNotFoundError(f"{name}/ not found next to the sources ({local}) and ament_index_python is "
                                f"not installed to look in the package's share directory") from exc
    try:
        installed = Path(get_package_share_directory(PACKAGE)) / name
    except PackageNotFoundError as exc:
        raise FileNotFoundError(f"{name}/ not found next to the sources ({local}) nor in an installed "
                                f"{PACKAGE} share directory (is AMENT_PREFIX_PATH set?)") from exc
    if not installed.is_dir():
        raise FileNotFoundError(f"{name}/ not found in {installed.parent}")
    return installed


def config_file(filename):
    return data_dir("config") / filename
