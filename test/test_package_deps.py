"""Every third-party module the installed package imports is an exec_depend of package.xml.

`rosdep install --from-paths` reads only package.xml, so a run-time import without its
rosdep key works in the venv and fails on a ROS 2 install.
"""

from __future__ import annotations

import ast
import importlib.metadata
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FIRST_PARTY = {p.name for p in REPO.glob('ac_*') if (p / '__init__.py').is_file()}
# Imported module -> its rosdep key (rosdistro's rosdep/python.yaml and base.yaml, or a
# ROS package).  mcap, zstandard and lz4 have no key of their own: the pip key
# mcap-ros2-support installs them (mcap requires zstandard and lz4).
ROSDEP_KEYS = {
    'ament_index_python': 'ament_index_python',
    'builtin_interfaces': 'builtin_interfaces',
    'diagnostic_msgs': 'diagnostic_msgs',
    'geometry_msgs': 'geometry_msgs',
    'launch': 'launch',
    'launch_ros': 'launch_ros',
    'lz4': 'mcap-ros2-support',
    'matplotlib': 'python3-matplotlib',
    'mcap': 'mcap-ros2-support',
    'mcap_ros2': 'mcap-ros2-support',
    'numba': 'python3-numba',
    'numpy': 'python3-numpy',
    'rcl_interfaces': 'rcl_interfaces',
    'rclpy': 'rclpy',
    'rosgraph_msgs': 'rosgraph_msgs',
    'scipy': 'python3-scipy',
    'sensor_msgs': 'sensor_msgs',
    'std_msgs': 'std_msgs',
    'tqdm': 'python3-tqdm',
    'trajectory_msgs': 'trajectory_msgs',
    'visualization_msgs': 'visualization_msgs',
    'yaml': 'python3-yaml',
    'zstandard': 'mcap-ros2-support',
}


# Imported modules rosdep has no key for (rosdistro's rosdep/*.yaml): pip-only, pinned in
# requirements.txt, and named in a package.xml comment.
PIP_ONLY = {'distributed', 'foxglove', 'optuna', 'pyarrow'}


def installed_sources():
    """The modules setup.py installs: the ac_* packages and the launch files."""
    for package in sorted(FIRST_PARTY):
        yield from sorted((REPO / package).rglob('*.py'))
    yield from sorted((REPO / 'launch').glob('*.py'))


def third_party_imports(path: Path):
    """Top-level names of the modules `path` imports (anywhere in it) beyond stdlib and ours."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for name in names:
            top = name.split('.')[0]
            if top not in sys.stdlib_module_names and top not in FIRST_PARTY:
                yield top


def exec_depends():
    root = ET.parse(REPO / 'package.xml').getroot()
    return {e.text.strip() for tag in ('exec_depend', 'depend') for e in root.iter(tag)}


def test_every_run_time_import_has_its_rosdep_key_in_package_xml():
    imported = {}
    for path in installed_sources():
        for module in third_party_imports(path):
            imported.setdefault(module, path.relative_to(REPO).as_posix())
    imported = {m: where for m, where in imported.items() if m not in PIP_ONLY}
    unknown = {m: where for m, where in imported.items() if m not in ROSDEP_KEYS}
    assert not unknown, (
        f'imports without a known rosdep key (add it here and to package.xml): {unknown}'
    )
    missing = {ROSDEP_KEYS[m] for m in imported} - exec_depends()
    assert not missing, f'package.xml lacks <exec_depend> for {sorted(missing)}'


def test_the_scan_sees_the_imports_it_must():
    # The scan reads lazy imports inside functions too (scipy, zstandard are imported so).
    seen = {m for path in installed_sources() for m in third_party_imports(path)}
    assert {'rclpy', 'numpy', 'scipy', 'yaml', 'tqdm', 'mcap', 'zstandard'} <= seen


def test_pip_only_imports_are_pinned_and_named_in_package_xml():
    requirements = (REPO / 'requirements.txt').read_text()
    package_xml = (REPO / 'package.xml').read_text()
    for module in PIP_ONLY:
        # The distribution may be named otherwise (foxglove-sdk installs `foxglove`).
        names = [module] + importlib.metadata.packages_distributions().get(module, [])
        assert any(f'\n{name}==' in requirements for name in names), (
            f'{module} is not pinned in requirements.txt'
        )
        assert module in package_xml, f'package.xml does not say where {module} comes from'
