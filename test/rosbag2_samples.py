"""The rosbag2 sample bags, the conformance reference, found relative to this checkout.

`shared/` lies beside the repository (here and on CI), whatever its absolute path.  The
test helpers of ac_bag and ac_analysis import this module (test/ is on sys.path through
test/conftest.py).
"""

from pathlib import Path
from typing import Optional

import pytest

SAMPLES_DIR = Path(__file__).resolve().parents[2] / 'shared' / 'rosbag2-samples'
SAMPLE_FILES = ('only_topics.mcap', 'bag_with_topics_and_service_events.mcap')


def rosbag2_samples(directory: Optional[Path] = None) -> Path:
    """The samples directory (default SAMPLES_DIR).

    A missing sample fails the caller, never skips it.
    """
    directory = SAMPLES_DIR if directory is None else directory
    missing = [name for name in SAMPLE_FILES if not (directory / name).is_file()]
    if missing:
        pytest.fail(
            f'rosbag2 samples missing: {", ".join(missing)} not in {directory} '
            '(shared/rosbag2-samples must lie beside the repository)',
            pytrace=False,
        )
    return directory
