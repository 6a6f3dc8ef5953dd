"""launch/ac_adcbc.launch.py against the launch API it uses.

ros2launch is not installable here, so its API is stood in for by recording stubs: the
file must import only names the real API has (the stubs define exactly those) and build
the nodes a user expects, with the params file and sim time.
"""

import importlib.util
import sys
import types
from pathlib import Path

import pytest

LAUNCH_FILE = Path(__file__).resolve().parent.parent / 'launch' / 'ac_adcbc.launch.py'


class Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


API = {
    'launch': ['LaunchDescription'],
    'launch.actions': ['DeclareLaunchArgument', 'EmitEvent', 'RegisterEventHandler'],
    'launch.conditions': ['IfCondition'],
    'launch.event_handlers': ['OnProcessExit'],
    'launch.events': ['Shutdown'],
    'launch.substitutions': ['LaunchConfiguration', 'PathJoinSubstitution'],
    'launch_ros.actions': ['Node'],
    'launch_ros.substitutions': ['FindPackageShare'],
}


@pytest.fixture
def description(monkeypatch):
    for module, names in API.items():
        stub = types.ModuleType(module)
        for name in names:
            setattr(stub, name, type(name, (Recorder,), {}))
        monkeypatch.setitem(sys.modules, module, stub)
    spec = importlib.util.spec_from_file_location('ac_adcbc_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def test_launches_the_three_nodes_and_optionally_the_recorder(description):
    actions = description.args[0]
    nodes = {a.kwargs['executable']: a for a in actions if type(a).__name__ == 'Node'}
    assert set(nodes) == {'ac_sim', 'ac_trajectory', 'ac_controller', 'ac_record'}
    for name in ('ac_sim', 'ac_trajectory', 'ac_controller'):
        params = nodes[name].kwargs['parameters']
        assert type(params[0]).__name__ == 'LaunchConfiguration' and params[0].args == ('params_file',)
        assert {'use_sim_time': True} in params
        assert nodes[name].kwargs['package'] == 'ac_adcbc'
    assert type(nodes['ac_record'].kwargs['condition']).__name__ == 'IfCondition'
    arguments = {a.args[0] for a in actions if type(a).__name__ == 'DeclareLaunchArgument'}
    assert arguments == {'params_file', 'record', 'bag'}
    handler = next(a for a in actions if type(a).__name__ == 'RegisterEventHandler').args[0]
    assert handler.kwargs['target_action'] is nodes['ac_sim']  # the plant's exit ends the launch
