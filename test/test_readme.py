"""The README's parameter tables are the nodes' own declarations, so they cannot drift."""

from pathlib import Path

import pytest

from ac_common.parameter_spec import spec_table
from ac_controller.parameters import CONTROLLER_SPECS
from ac_sim.parameters import SIM_SPECS
from ac_trajectory.parameters import TRAJECTORY_SPECS

README = (Path(__file__).resolve().parent.parent / 'README.md').read_text()


@pytest.mark.parametrize('specs', [SIM_SPECS, TRAJECTORY_SPECS, CONTROLLER_SPECS],
                         ids=['ac_sim', 'ac_trajectory', 'ac_controller'])
def test_readme_lists_every_parameter_as_declared(specs):
    assert spec_table(specs) in README


def test_readme_starts_with_the_two_commands():
    head = README.splitlines()[:6]
    assert any(line.startswith('scripts/demo.sh') for line in head)
    assert any(line.startswith('scripts/test.sh') for line in head)
