"""The layers are a contract: import-linter checks it, and the plant process loads no law."""

from __future__ import annotations

import ast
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
    'ac_ros',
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
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(root / 'test')]))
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
        ('ac_common/crane_model.py', 'import ac_ros.qos', 'Nothing but node modules'),
        ('ac_sim/supervisor.py', 'import std_msgs.msg', 'Nothing but node modules'),
        ('ac_viz/layout.py', 'import ac_viz.markers_node', 'Only node modules (*_node) import'),
        (
            'ac_loop/closed_loop.py',
            'import ac_sim.sim_node',
            'Only node modules (*_node) import',
        ),
    ],
)
def test_an_upward_or_ros_import_breaks_a_contract(tmp_path, module, line, contract):
    for package in PACKAGES:
        shutil.copytree(REPO / package, tmp_path / package)
    shutil.copy(REPO / '.importlinter', tmp_path / '.importlinter')
    (tmp_path / 'test').mkdir()
    shutil.copy(REPO / 'test' / 'import_contracts.py', tmp_path / 'test')
    target = tmp_path / module
    target.write_text(target.read_text() + f'\n{line}  # injected by the test\n')
    out = lint_imports(tmp_path)
    assert out.returncode != 0
    broken = [row for row in out.stdout.splitlines() if row.endswith('BROKEN')]
    assert any(contract in row for row in broken) or contract in out.stdout, out.stdout


def loaded_after(modules) -> str:
    """sys.modules, sorted, of a fresh Python that imported `modules`."""
    code = (
        'import importlib, sys\n'
        f'for m in {list(modules)!r}: importlib.import_module(m)\n'
        'print(sorted(sys.modules))'
    )
    out = subprocess.run(
        [sys.executable, '-c', code],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_the_plant_process_does_not_load_the_control_law():
    loaded = loaded_after(['ac_sim.sim_node'])
    assert 'ac_sim.sim_node' in loaded
    assert (
        'ac_controller' not in loaded and 'ac_trajectory' not in loaded and 'ac_loop' not in loaded
    )


def test_the_contracts_cover_every_package_of_the_tree():
    """The contracts name packages, not modules: a new package must be added to each."""
    import configparser

    config = configparser.ConfigParser()
    config.read(REPO / '.importlinter')
    on_disk = {p.name for p in REPO.glob('ac_*') if (p / '__init__.py').exists()}
    assert on_disk == set(PACKAGES)
    assert set(config['importlinter']['root_packages'].split()) == on_disk
    for contract in ('nodes-on-top', 'ros-free-core'):
        assert set(config[f'importlinter:contract:{contract}']['packages'].split()) == on_disk
    layered = config['importlinter:contract:layers']['layers'].replace('|', ' ').split()
    assert set(layered) == on_disk


def test_ac_common_loads_no_rclpy_and_no_message_package():
    modules = sorted(
        f'ac_common.{p.stem}' for p in (REPO / 'ac_common').glob('*.py') if p.stem != '__init__'
    )
    loaded = ast.literal_eval(loaded_after(modules))  # the list of names Python printed
    ros = ('rclpy', 'std_msgs', 'sensor_msgs', 'diagnostic_msgs', 'rcl_interfaces', 'ac_ros')
    assert 'ac_common.timeline' in loaded
    assert [m for m in loaded if m.split('.')[0] in ros] == []


def test_the_design_s_layer_diagram_is_the_contract_s():
    """docs/design.md draws the layers; its packages, top to bottom, are the contract's."""
    import configparser
    import re

    text = (REPO / 'docs' / 'design.md').read_text()
    diagram = text.split('## Layers', 1)[1].split('```', 2)[1]
    drawn = [
        re.findall(r'\bac_[a-z]+\b', line[15:].split('  ')[0]) for line in diagram.splitlines()
    ]
    drawn = [sorted(row) for row in drawn if row]
    config = configparser.ConfigParser()
    config.read(REPO / '.importlinter')
    layers = config['importlinter:contract:layers']['layers'].strip().splitlines()
    assert drawn == [sorted(layer.replace('|', ' ').split()) for layer in layers]


# -- functions a person can hold in their head -----------------------------------------------

LONGEST_FUNCTION = 60  # lines, from `def` to the last line, docstring included
MOST_LONG_FUNCTIONS = 3  # kept longer, each with a `# long: <why>` line above its `def`
SHAPED_TREES = PACKAGES + ('launch', 'scripts')  # the benchmarks are measurements, not code


def long_functions(root: Path):
    """(path, name, lines, the `# long:` reason or None) of every function over the limit."""
    import ast

    found = []
    for tree in SHAPED_TREES:
        for path in sorted((root / tree).rglob('*.py')):
            source = path.read_text(encoding='utf-8')
            lines = source.splitlines()
            for node in ast.walk(ast.parse(source)):
                if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    continue
                length = node.end_lineno - node.lineno + 1
                if length <= LONGEST_FUNCTION:
                    continue
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                above = lines[first - 2].strip() if first >= 2 else ''
                reason = above[len('# long:') :].strip() if above.startswith('# long:') else None
                found.append((str(path.relative_to(root)), node.name, length, reason))
    return found


def test_functions_stay_short_but_for_three_that_say_why():
    found = long_functions(REPO)
    unexplained = [f for f in found if not f[3]]
    assert not unexplained, (
        f'functions over {LONGEST_FUNCTION} lines without a `# long: <why>` line: {unexplained}'
    )
    assert len(found) <= MOST_LONG_FUNCTIONS, found


def test_the_function_length_rule_sees_a_long_function(tmp_path):
    body = '\n'.join(f'    x{i} = {i}' for i in range(LONGEST_FUNCTION))
    (tmp_path / 'ac_common').mkdir()
    (tmp_path / 'ac_common' / 'long.py').write_text(f'def long():\n{body}\n')
    (tmp_path / 'ac_common' / 'said.py').write_text(f'# long: a reason\ndef said():\n{body}\n')
    found = {name: reason for _, name, _, reason in long_functions(tmp_path)}
    assert found == {'long': None, 'said': 'a reason'}
