"""launch/ac_adcbc.launch.py against the launch API it uses.

ros2launch is not installable here, so its API is stood in for by recording stubs: the
file must import only names the real API has (the stubs define exactly those) and build
the nodes a user expects, with the params file and sim time.
"""

import importlib.util
import re
import sys
import time
import types
from pathlib import Path

import pytest

LAUNCH_FILE = Path(__file__).resolve().parent.parent / 'launch' / 'ac_adcbc.launch.py'


class Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


API = {
    'launch': ['LaunchDescription'],
    'launch.actions': [
        'DeclareLaunchArgument',
        'EmitEvent',
        'OpaqueFunction',
        'RegisterEventHandler',
    ],
    'launch.conditions': ['IfCondition'],
    'launch.event_handlers': ['OnProcessExit'],
    'launch.events': ['Shutdown'],
    'launch.substitutions': [
        'EqualsSubstitution',
        'LaunchConfiguration',
        'NotEqualsSubstitution',
        'PathJoinSubstitution',
    ],
    'launch_ros.actions': ['Node'],
    'launch_ros.substitutions': ['FindPackageShare'],
}


@pytest.fixture
def launch_module(monkeypatch):
    for module, names in API.items():
        stub = types.ModuleType(module)
        for name in names:
            setattr(stub, name, type(name, (Recorder,), {}))
        monkeypatch.setitem(sys.modules, module, stub)
    spec = importlib.util.spec_from_file_location('ac_adcbc_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def description(launch_module):
    return launch_module.generate_launch_description()


def kind(obj):
    return type(obj).__name__


def nodes_of(actions):
    """{executable: [Node, …]}: the plant is there twice, with and without duration:=."""
    out = {}
    for a in actions:
        if kind(a) == 'Node':
            out.setdefault(a.kwargs['executable'], []).append(a)
    return out


def handlers_of(actions):
    """{id(target node): OnProcessExit} of every RegisterEventHandler."""
    return {
        id(a.args[0].kwargs['target_action']): a.args[0]
        for a in actions
        if kind(a) == 'RegisterEventHandler'
    }


def arguments_of(actions):
    return {a.args[0]: a.kwargs for a in actions if kind(a) == 'DeclareLaunchArgument'}


def test_launches_the_three_nodes_and_optionally_the_recorder(description):
    actions = description.args[0]
    nodes = nodes_of(actions)
    assert set(nodes) == {'ac_sim', 'ac_trajectory', 'ac_controller', 'ac_record'}
    for name in ('ac_sim', 'ac_trajectory', 'ac_controller'):
        for node in nodes[name]:
            params = node.kwargs['parameters']
            assert kind(params[0]) == 'LaunchConfiguration' and params[0].args == ('params_file',)
            assert {'use_sim_time': True} in params
            assert node.kwargs['package'] == 'ac_adcbc'
    assert kind(nodes['ac_record'][0].kwargs['condition']) == 'IfCondition'
    assert set(arguments_of(actions)) == {'params_file', 'record', 'bag', 'duration'}
    handlers = handlers_of(actions)
    for sim in nodes['ac_sim']:  # the plant's exit ends the launch, whichever plant runs
        assert id(sim) in handlers
    assert id(nodes['ac_record'][0]) in handlers


def test_duration_argument_reaches_the_plant_only_when_given(description):
    """duration:= empty (the default) leaves the params file's value.

    Given, it is passed to ac_sim.
    """
    actions = description.args[0]
    assert arguments_of(actions)['duration']['default_value'] == ''
    by_condition = {}
    for sim in nodes_of(actions)['ac_sim']:
        test = sim.kwargs['condition'].args[0]
        left, right = test.args
        assert kind(left) == 'LaunchConfiguration' and left.args == ('duration',) and right == ''
        by_condition[kind(test)] = sim.kwargs['parameters']
    assert set(by_condition) == {'EqualsSubstitution', 'NotEqualsSubstitution'}
    assert not any(
        'duration' in p for p in by_condition['EqualsSubstitution'] if isinstance(p, dict)
    )
    params = by_condition['NotEqualsSubstitution']
    given = [i for i, p in enumerate(params) if isinstance(p, dict) and 'duration' in p]
    assert len(given) == 1
    value = params[given[0]]['duration']
    assert kind(value) == 'LaunchConfiguration' and value.args == ('duration',)
    # Later entries override earlier ones in launch_ros: duration:= wins over the params file.
    assert (
        given[0] > 0
        and kind(params[0]) == 'LaunchConfiguration'
        and params[0].args == ('params_file',)
    )


def test_default_bag_name_is_time_stamped_like_rosbag2(launch_module):
    """rosbag2's default: rosbag2_YYYY_MM_DD-HH_MM_SS in local time, the time of the launch."""
    before = int(time.time())
    description = launch_module.generate_launch_description()
    after = int(time.time()) + 1
    name = arguments_of(description.args[0])['bag']['default_value']
    assert re.fullmatch(r'rosbag2_\d{4}_\d{2}_\d{2}-\d{2}_\d{2}_\d{2}', name), name
    stamp = time.mktime(time.strptime(name, 'rosbag2_%Y_%m_%d-%H_%M_%S'))
    assert before <= stamp <= after
    assert launch_module.default_bag_name(0.0) == time.strftime(
        'rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(0.0)
    )


class Exited:
    """What launch hands an OnProcessExit callback (launch.events.process.ProcessExited)."""

    def __init__(self, returncode):
        self.returncode = returncode


def on_exit_of(description, executable):
    actions = description.args[0]
    node = nodes_of(actions)[executable][0]
    return handlers_of(actions)[id(node)].kwargs['on_exit']


@pytest.mark.parametrize('code', [2, 1, -9])
def test_a_failing_recorder_shuts_the_launch_down_with_an_error(description, code):
    """Non-zero exit: Shutdown with a reason naming the recorder and its code.

    Then an error raised inside launch, which makes `ros2 launch` return non-zero.
    """
    entities = on_exit_of(description, 'ac_record')(Exited(code), None)
    emit, fail = entities
    assert kind(emit) == 'EmitEvent' and kind(emit.kwargs['event']) == 'Shutdown'
    reason = emit.kwargs['event'].kwargs['reason']
    assert 'ac_record' in reason and f'code {code}' in reason
    assert kind(fail) == 'OpaqueFunction'
    with pytest.raises(RuntimeError, match='ac_record'):
        fail.kwargs['function'](None, *fail.kwargs['args'])


def test_a_recorder_that_exits_cleanly_changes_nothing(description):
    assert not on_exit_of(description, 'ac_record')(Exited(0), None)


def test_the_plant_ends_the_launch_and_a_failing_plant_fails_it(description):
    done = on_exit_of(description, 'ac_sim')(Exited(0), None)
    assert [kind(e) for e in done] == ['EmitEvent'] and kind(done[0].kwargs['event']) == 'Shutdown'
    failed = on_exit_of(description, 'ac_sim')(Exited(2), None)
    assert [kind(e) for e in failed] == ['EmitEvent', 'OpaqueFunction']
    assert 'ac_sim' in failed[0].kwargs['event'].kwargs['reason']
