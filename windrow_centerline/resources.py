"""Where the package's installed files (config/) are, under colcon, pip, or a source checkout."""

from __future__ import annotations

from pathlib import Path
import sys

PACKAGE = 'windrow_centerline'


def share_directory() -> Path:
    """The package's share directory: ament index, then the Python prefix, then the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415 - only where ROS is installed

        return Path(get_package_share_directory(PACKAGE))
    except Exception:  # noqa: BLE001 (not found, or ament_index_python absent)
        pass
    for candidate in (Path(sys.prefix) / 'share' / PACKAGE, Path(__file__).resolve().parent.parent):
        if (candidate / 'config').is_dir():
            return candidate
    return Path(__file__).resolve().parent.parent


def config_file(name: str) -> Path:
    return share_directory() / 'config' / name


DEFAULT_URDF = 'vario700_sensorrig.urdf'
PARAMS_FILE = 'windrow_centerline.yaml'
FASTDDS_PROFILE = 'fastdds_large_clouds.xml'
