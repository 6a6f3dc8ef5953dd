"""The README: its first lines are the two commands, its parameter tables the nodes' own."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / 'README.md').read_text()


def load_updater():
    spec = importlib.util.spec_from_file_location('update_readme', ROOT / 'scripts' / 'update_readme.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_parameter_tables_are_the_declared_parameters():
    assert load_updater().updated(README) == README, 'run scripts/update_readme.py'


def test_readme_starts_with_the_two_commands():
    head = README.splitlines()[:6]
    assert any(line.startswith('scripts/demo.sh') for line in head)
    assert any(line.startswith('scripts/test.sh') for line in head)
