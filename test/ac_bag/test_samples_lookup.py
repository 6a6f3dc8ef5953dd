"""The rosbag2 samples are found beside the checkout, and their absence is a failure."""

import bag_helpers
import pytest
import rosbag2_samples
from rosbag2_samples import SAMPLE_FILES
from rosbag2_samples import rosbag2_samples as find_samples

REPO = bag_helpers.REPO


def test_samples_lie_beside_the_repository():
    samples = bag_helpers.SAMPLES
    assert samples == REPO.parent / 'shared' / 'rosbag2-samples'
    assert all((samples / name).is_file() for name in SAMPLE_FILES)


def test_a_missing_sample_fails_rather_than_skips(tmp_path):
    (tmp_path / SAMPLE_FILES[0]).write_bytes(b'')
    with pytest.raises(pytest.fail.Exception) as info:
        find_samples(tmp_path)
    assert SAMPLE_FILES[1] in str(info.value) and SAMPLE_FILES[0] not in str(info.value)
    assert not isinstance(info.value, pytest.skip.Exception)


def test_a_module_importing_the_samples_fails_at_collection_when_they_are_missing(
    monkeypatch, tmp_path
):
    monkeypatch.setattr(rosbag2_samples, 'SAMPLES_DIR', tmp_path)
    with pytest.raises(pytest.fail.Exception, match='rosbag2 samples missing'):
        from bag_helpers import SAMPLES  # noqa: F401
