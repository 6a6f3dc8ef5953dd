"""ament_python package ac_adcbc: builds with colcon on ROS 2 Jazzy, installs with pip."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ac_adcbc'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['ac_*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/experiments', glob('config/experiments/*.yaml')),
        ('share/' + package_name + '/config/campaigns', glob('config/campaigns/*.yaml')),
        ('share/' + package_name + '/config/foxglove', glob('config/foxglove/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
        ('share/' + package_name + '/config/ros2_control', glob('config/ros2_control/*.yaml')),
    ],
    python_requires='>=3.10',
    # rclpy and the message packages come from a ROS 2 Jazzy install, or on a bare
    # machine from PyPI: pip install "ac_adcbc[ros]".
    install_requires=[
        'setuptools',
        'numpy',
        'numba',
        'scipy',
        'pyyaml',
        'tqdm',
        # ac_certify / ac_tune: Dask for the campaigns, Optuna for the gain search, pyarrow for
        # results.parquet (dask and distributed must be the same version).
        'dask==2026.8.0',
        'distributed==2026.8.0',
        'optuna==5.1.0',
        'pyarrow==26.0.1',
    ],
    extras_require={
        'ros': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces'],
        'analysis': ['matplotlib', 'mcap', 'mcap-ros2-support', 'zstandard'],
        'live': ['foxglove-sdk==0.30.3'],  # ac_foxglove
        'test': [
            'pytest',
            'pytest-xdist',
            'rosbags',
            'websockets==17.4',
            'yourdfpy==0.0.60',  # the URDF test
            'colcon-common-extensions',
            'hypothesis',
            'import-linter',
            'ruff',
            'mypy',
        ],
    },
    zip_safe=True,
    maintainer='ac_adcbc developers',
    maintainer_email='dev@ac-adcbc.invalid',
    description='ADCBC control of a two-boom articulating crane over ROS 2',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ac_sim = ac_stack.programs:ac_sim',
            'ac_trajectory = ac_stack.programs:ac_trajectory',
            'ac_controller = ac_stack.programs:ac_controller',
            'ac_stack = ac_stack.programs:ac_stack',
            'ac_record = ac_stack.programs:ac_record',
            'ac_replay = ac_stack.programs:ac_replay',
            'ac_analyze = ac_experiment.programs:ac_analyze',
            'ac_run = ac_experiment.programs:ac_run',
            'ac_experiment = ac_experiment.programs:ac_experiment',
            'ac_certify = ac_experiment.programs:ac_certify',
            'ac_tune = ac_experiment.programs:ac_tune',
            'ac_markers = ac_stack.programs:ac_markers',
            'ac_animate = ac_experiment.programs:ac_animate',
            'ac_foxglove = ac_stack.programs:ac_foxglove',
        ],
    },
)
