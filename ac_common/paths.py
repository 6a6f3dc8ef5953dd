"""Where the package's data files (config/, launch/) are: checkout, colcon install or pip.

No ROS import is needed; ament_index_python is used when it is there.
"""

from __future__ import annotations

import sys
from pathlib import Path

PACKAGE = 'ac_adcbc'
CHECKOUT = Path(__file__).resolve().parent.parent


def share_path(*parts: str) -> Path:
    """A file under the package's share directory (config/..., launch/...)."""
    local = CHECKOUT.joinpath(*parts)
    if local.exists():
        return local
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return Path(get_package_share_directory(PACKAGE)).joinpath(*parts)
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(sys.prefix, 'share', PACKAGE, *parts)
