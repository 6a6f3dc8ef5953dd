"""Session fixtures: bags of offline closed-loop runs (see analysis_bags.py)."""

import pytest
from analysis_bags import simulate, write_bag


@pytest.fixture(scope='session')
def nominal_run():
    """The paper's scenario under the default (config/sec52.yaml) gains, 2 s."""
    return simulate()


@pytest.fixture(scope='session')
def nominal_bag(tmp_path_factory, nominal_run):
    return write_bag(tmp_path_factory.mktemp('bags') / 'nominal', nominal_run)


@pytest.fixture(scope='session')
def plain_bag(tmp_path_factory, nominal_run):
    """The same run without /ac/controller_state (e from q − P, ϑ from params)."""
    return write_bag(
        tmp_path_factory.mktemp('bags') / 'plain', nominal_run, controller_state=False
    )


@pytest.fixture(scope='session')
def stiff_run():
    """A second run with a larger κ, to overlay and compare."""
    return simulate({'kappa': 0.2, 'servo_gain': [8.0, 8.0]})


@pytest.fixture(scope='session')
def stiff_bag(tmp_path_factory, stiff_run):
    return write_bag(tmp_path_factory.mktemp('bags') / 'stiff', stiff_run)
