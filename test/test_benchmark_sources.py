"""The benchmark scripts and the programs they hand their child processes import what exists.

A child's program is a module-level string of Python; a refactor that moves a name breaks
it only when the benchmark runs, so every `from ac_… import …` in them is resolved here.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / 'benchmarks'


def child_programs(path: Path):
    """The module-level string constants of `path` that parse as Python and import."""
    for node in ast.parse(path.read_text(encoding='utf-8')).body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
            text = node.value.value
            if isinstance(text, str) and 'import' in text:
                try:
                    yield node.targets[0].id, ast.parse(text)  # type: ignore[attr-defined]
                except SyntaxError:
                    continue


def project_imports(tree: ast.AST):
    """(module, name) of every `from ac_… import name` in `tree`, nested ones included."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or '').startswith('ac_'):
            for alias in node.names:
                yield node.module, alias.name


def unresolved(tree: ast.AST):
    missing = []
    for module, name in project_imports(tree):
        try:
            if not hasattr(importlib.import_module(module), name):
                missing.append(f'{module}.{name}')
        except ImportError as exc:
            missing.append(f'{module} ({exc})')
    return missing


@pytest.mark.ros
@pytest.mark.parametrize('path', sorted(BENCHMARKS.glob('*.py')), ids=lambda p: p.name)
def test_a_benchmark_and_its_child_programs_import_what_exists(path):
    assert unresolved(ast.parse(path.read_text(encoding='utf-8'))) == [], path.name
    for name, program in child_programs(path):
        assert unresolved(program) == [], f'{path.name}: {name}'


def test_a_moved_name_is_found():
    tree = ast.parse('from ac_common.ros import LOOP_QOS\nfrom ac_ros.qos import NOT_THERE\n')
    assert len(unresolved(tree)) == 2
