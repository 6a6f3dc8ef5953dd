"""The layers are a contract: import-linter checks it, and the plant process loads no law."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
LINT_IMPORTS = shutil.which('lint-imports', path=str(Path(sys.executable).parent))
PACKAGES = (
    'ac_common',
    'ac_sim',
    'ac_controller',
    'ac_trajectory',
    'ac_loop',
    'ac_analysis',
    'ac_bag',
    'ac_batch',
    'ac_experiment',
    'ac_stack',
    'ac_viz',
)


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    assert LINT_IMPORTS, (
        'lint-imports not found beside this Python: scripts/setup.sh installs import-linter'
    )
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.run(
        [LINT_IMPORTS, '--no-cache', '--config', str(root / '.importlinter')],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_tree_keeps_every_import_contract():
    out = lint_imports(REPO)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'broken' in out.stdout and ' 0 broken' in out.stdout


@pytest.mark.parametrize(
    'module, line, contract',
    [
        ('ac_sim/plant_guard.py', 'import ac_controller.adcbc', 'Packages import only downwards'),
        ('ac_common/crane_model.py', 'import ac_sim.parameters', 'Packages import only downwards'),
        ('ac_controller/adcbc.py', 'import rclpy', 'Nothing but node modules'),
        (
            'ac_loop/closed_loop.py',
            'import ac_sim.sim_node',
            'Only node modules import a node module',
        ),
    ],
)
def test_an_upward_or_ros_import_breaks_a_contract(tmp_path, module, line, contract):
    for package in PACKAGES:
        shutil.copytree(REPO / package, tmp_path / package)
    shutil.copy(REPO / '.importlinter', tmp_path / '.importlinter')
    target = tmp_path / module
    target.write_text(target.read_text() + f'\n{line}  # injected by the test\n')
    out = lint_imports(tmp_path)
    assert out.returncode != 0
    broken = [row for row in out.stdout.splitlines() if row.endswith('BROKEN')]
    assert any(contract in row for row in broken) or contract in out.stdout, out.stdout


def test_the_plant_process_does_not_load_the_control_law():
    code = (
        'import sys, ac_sim.sim_node; print(sorted(m for m in sys.modules if m.startswith("ac_")))'
    )
    out = subprocess.run(
        [sys.executable, '-c', code],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
    )
    assert out.returncode == 0, out.stderr
    loaded = out.stdout.strip().splitlines()[-1]
    assert 'ac_sim.sim_node' in loaded
    assert (
        'ac_controller' not in loaded and 'ac_trajectory' not in loaded and 'ac_loop' not in loaded
    )


def test_every_module_is_under_a_contract():
    """A new module is either a node, the ROS adapter, or held ROS-free by the contract."""
    import configparser

    config = configparser.ConfigParser()
    config.read(REPO / '.importlinter')
    ros_free = config['importlinter:contract:ros-free-core']['source_modules'].split()
    nodes = config['importlinter:contract:nodes-on-top']['forbidden_modules'].split()
    adapters = {'ac_common.ros', 'ac_common.stop_signals'}
    for package in PACKAGES:
        for path in (REPO / package).glob('*.py'):
            module = f'{package}.{path.stem}'
            if path.stem == '__init__' or module in adapters or module in nodes:
                continue
            assert module in ros_free or package in ros_free, f'{module} is in no contract'
    assert all(m.endswith('_node') for m in nodes)
