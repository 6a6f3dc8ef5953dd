"""Regenerate the README's parameter tables from the nodes' own specs.

    .venv/bin/python scripts/update_readme.py

The tables stand between `<!-- parameters:begin -->` and `<!-- parameters:end -->`;
test/test_readme.py fails when they are out of date.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ac_common.parameter_spec import spec_table  # noqa: E402
from ac_controller.parameters import CONTROLLER_SPECS  # noqa: E402
from ac_sim.parameters import SIM_SPECS  # noqa: E402
from ac_trajectory.parameters import TRAJECTORY_SPECS  # noqa: E402

BEGIN, END = '<!-- parameters:begin -->', '<!-- parameters:end -->'


def parameter_tables() -> str:
    parts = []
    for node, specs in (('ac_sim', SIM_SPECS), ('ac_trajectory', TRAJECTORY_SPECS),
                        ('ac_controller', CONTROLLER_SPECS)):
        parts.append(f'### {node}\n\n{spec_table(specs)}\n')
    return '\n'.join(parts)


def updated(text: str) -> str:
    pattern = re.compile(re.escape(BEGIN) + '.*?' + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f'README.md has no {BEGIN} … {END} section')
    return pattern.sub(lambda _: f'{BEGIN}\n{parameter_tables()}{END}', text)


if __name__ == '__main__':
    readme = ROOT / 'README.md'
    readme.write_text(updated(readme.read_text()))
