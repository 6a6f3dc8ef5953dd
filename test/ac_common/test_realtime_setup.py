"""The real-time setup helper: the two parameters' rules, and what a refusal by the OS says.

The OS is a stand-in that records the calls and refuses as the test says, except in the
last test, where the real OS is asked for a CPU it cannot have (so nothing changes).
"""

from __future__ import annotations

import errno
import os
import threading

import pytest

from ac_common.parameter_spec import ParameterValueError, check_value, field_mismatches
from ac_common.realtime_setup import (
    AFFINITY_PARAMETER,
    MAX_CPU,
    PRIORITY_PARAMETER,
    RealtimeSettings,
    apply_settings,
    parse_cpu_list,
    process_threads,
    realtime_parameter_specs,
    realtime_settings,
)
from ac_controller.parameters import CONTROLLER_SPECS, ControllerParameters
from ac_sim.parameters import SIM_SPECS, SimParameters, build_options

SPECS = {s.name: s for s in realtime_parameter_specs()}


class FakeOs:
    """sched_* calls recorded; `refuse` maps a call's name to the OSError it raises."""

    SCHED_FIFO = 1

    def __init__(self, available=(0, 1), refuse=None):
        self.available = set(available)
        self.refuse = dict(refuse or {})
        self.calls = []

    @staticmethod
    def sched_param(priority):
        return ('param', priority)

    def sched_getaffinity(self, pid):
        return set(self.available)

    def _call(self, name, *args):
        self.calls.append((name, *args))
        if name in self.refuse:
            raise self.refuse[name]

    def sched_setscheduler(self, tid, policy, param):
        self._call('sched_setscheduler', tid, policy, param)

    def sched_setaffinity(self, tid, cpus):
        self._call('sched_setaffinity', tid, set(cpus))


def os_error(code):
    return OSError(code, os.strerror(code))


@pytest.mark.parametrize(
    'text, cpus',
    [
        ('', ()),
        ('  ', ()),
        ('0', (0,)),
        ('1,0', (0, 1)),
        ('2-4', (2, 3, 4)),
        ('0, 2-3 ,3', (0, 2, 3)),
        (f'{MAX_CPU}', (MAX_CPU,)),
    ],
)
def test_a_cpu_list_is_read_as_taskset_reads_it(text, cpus):
    assert parse_cpu_list(text) == cpus


@pytest.mark.parametrize('text', ['x', '-1', '1-', '3-1', '0,,1', '+1', '1.5', f'{MAX_CPU + 1}'])
def test_a_malformed_cpu_list_is_refused_naming_the_parameter_and_the_item(text):
    with pytest.raises(ParameterValueError) as info:
        parse_cpu_list(text)
    assert AFFINITY_PARAMETER in str(info.value) and repr(text) in str(info.value)


@pytest.mark.parametrize('priority', [-1, 100, True, 1.5, '50'])
def test_a_priority_outside_0_to_99_or_not_an_integer_is_refused(priority):
    with pytest.raises(ParameterValueError) as info:
        realtime_settings(priority, '')
    assert PRIORITY_PARAMETER in str(info.value)


def test_the_declared_parameters_refuse_what_the_helper_refuses():
    """The node declares them with these specs: a priority beyond 99 never reaches the OS."""
    priority, affinity = SPECS[PRIORITY_PARAMETER], SPECS[AFFINITY_PARAMETER]
    assert (priority.default, priority.low, priority.high) == (0, 0, 99)
    assert affinity.default == '' and priority.read_only and affinity.read_only
    for bad in (100, -1):
        with pytest.raises(ParameterValueError, match=PRIORITY_PARAMETER):
            check_value(priority, bad)
    with pytest.raises(ParameterValueError, match=AFFINITY_PARAMETER):
        check_value(affinity, 1)  # a number where a list such as '1' is meant
    assert realtime_settings(check_value(priority, 99), '1') == RealtimeSettings(99, (1,))


def test_both_nodes_declare_them_and_their_dataclasses_hold_them():
    for specs, cls in ((SIM_SPECS, SimParameters), (CONTROLLER_SPECS, ControllerParameters)):
        names = [s.name for s in specs]
        assert PRIORITY_PARAMETER in names and AFFINITY_PARAMETER in names
        assert field_mismatches(cls, specs) == []


def test_the_plant_refuses_a_malformed_cpu_list_at_start_up():
    from ac_common.parameter_spec import resolve

    with pytest.raises(ParameterValueError, match=AFFINITY_PARAMETER):
        build_options(resolve(SIM_SPECS, {AFFINITY_PARAMETER: '0-x'}))


def test_nothing_is_asked_of_the_os_when_both_are_off():
    system = FakeOs()
    assert apply_settings(RealtimeSettings(), system, threads=[11, 12]) == []
    assert system.calls == []


def test_every_thread_gets_sched_fifo_and_the_cpus():
    system = FakeOs()
    warnings = apply_settings(RealtimeSettings(50, (1,)), system, threads=[11, 12, 13])
    assert warnings == []
    assert system.calls == [
        ('sched_setscheduler', tid, FakeOs.SCHED_FIFO, ('param', 50)) for tid in (11, 12, 13)
    ] + [('sched_setaffinity', tid, {1}) for tid in (11, 12, 13)]


def test_a_refused_priority_gives_one_warning_naming_the_setting_and_the_os_error():
    system = FakeOs(refuse={'sched_setscheduler': os_error(errno.EPERM)})
    warnings = apply_settings(RealtimeSettings(50, (0,)), system, threads=[11, 12, 13])
    assert len(warnings) == 1
    text = warnings[0]
    assert f"'{PRIORITY_PARAMETER}' = 50" in text and 'SCHED_FIFO' in text
    assert os.strerror(errno.EPERM) in text and f'errno {errno.EPERM}' in text
    # The first refusal ends the attempt; the affinity is still applied to every thread.
    assert [c[0] for c in system.calls].count('sched_setscheduler') == 1
    assert [c for c in system.calls if c[0] == 'sched_setaffinity'] == [
        ('sched_setaffinity', tid, {0}) for tid in (11, 12, 13)
    ]


def test_a_thread_that_ended_meanwhile_is_skipped_without_a_warning():
    system = FakeOs(refuse={'sched_setscheduler': ProcessLookupError(errno.ESRCH, 'gone')})
    assert apply_settings(RealtimeSettings(10), system, threads=[11, 12]) == []
    assert len(system.calls) == 2


def test_cpus_the_machine_lacks_are_named_and_the_rest_used():
    system = FakeOs(available=(0, 1))
    warnings = apply_settings(RealtimeSettings(0, (1, 5, 6)), system, threads=[11])
    assert len(warnings) == 1
    assert f"'{AFFINITY_PARAMETER}' = '1,5,6'" in warnings[0] and 'no CPU 5,6' in warnings[0]
    assert system.calls == [('sched_setaffinity', 11, {1, 5, 6})]  # the OS keeps CPU 1


def test_no_cpu_the_machine_has_gives_the_os_refusal():
    system = FakeOs(available=(0, 1), refuse={'sched_setaffinity': os_error(errno.EINVAL)})
    warnings = apply_settings(RealtimeSettings(0, (7,)), system, threads=[11])
    assert len(warnings) == 1
    assert AFFINITY_PARAMETER in warnings[0] and os.strerror(errno.EINVAL) in warnings[0]
    assert 'may run on CPUs 0,1' in warnings[0]


def test_the_threads_listed_include_the_calling_one():
    assert threading.get_native_id() in process_threads() or process_threads() == [0]


@pytest.mark.skipif(not hasattr(os, 'sched_setaffinity'), reason='Linux scheduling calls')
def test_the_real_os_refusing_a_cpu_leaves_the_affinity_as_it_was():
    before = os.sched_getaffinity(0)
    warnings = apply_settings(RealtimeSettings(0, (MAX_CPU,)), threads=[0])
    assert len(warnings) == 1 and AFFINITY_PARAMETER in warnings[0]
    assert 'errno' in warnings[0]
    assert os.sched_getaffinity(0) == before
