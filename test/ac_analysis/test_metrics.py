"""ac_analysis.metrics on signals whose metrics are known in closed form."""

import math

import numpy as np
import pytest

from ac_analysis.metrics import (
    bound_ratio,
    chattering,
    first_crossing_time,
    joint_metrics,
    missing_stamps,
    rms,
    stamp_gaps,
    value_range,
)

DT = 1e-3


@pytest.mark.parametrize(
    'amplitude, frequency, duration', [(2.0, 1.0, 10.0), (150.0, 5.0, 4.0), (0.5, 25.0, 2.0)]
)
def test_chattering_of_a_square_wave_is_its_total_variation_per_second(
    amplitude, frequency, duration
):
    # ±A with a period of 1/f: 2·f·T jumps of 2A over T seconds, so TV/T = 4·A·f.
    half_period = int(round(1.0 / (2.0 * frequency * DT)))
    k = np.arange(int(round(duration / DT)) + 1)
    u = amplitude * np.where((k // half_period) % 2 == 0, 1.0, -1.0)
    u = np.column_stack([u, 0.5 * u])
    tv = chattering(k * DT, u)
    assert tv == pytest.approx(
        [4.0 * amplitude * frequency, 2.0 * amplitude * frequency], rel=1e-12
    )


def test_chattering_of_a_constant_is_zero_and_needs_two_samples():
    assert chattering(np.array([0.0, 1.0]), np.ones((2, 2))) == pytest.approx([0.0, 0.0])
    with pytest.raises(ValueError):
        chattering(np.array([0.0]), np.ones((1, 2)))


def test_first_crossing_is_the_first_sample_on_or_above_the_bound():
    t = np.arange(1001) * DT
    bound = np.column_stack([np.full_like(t, 0.1), np.full_like(t, 0.1)])
    # joint 1: e = 0.2·t crosses 0.1 at t = 0.5 s; joint 2: e = 0.05 sin never does.
    error = np.column_stack([0.2 * t, 0.05 * np.sin(2 * math.pi * t)])
    ratio = bound_ratio(error, bound)
    assert first_crossing_time(t, ratio) == [pytest.approx(0.5), None]


def test_rms_range_and_stamp_counts():
    t = np.arange(100_000) * 1e-5  # one second, whole periods
    x = np.column_stack([3.0 * np.sin(2 * math.pi * 4 * t), np.full_like(t, -2.0)])
    assert rms(x) == pytest.approx([3.0 / math.sqrt(2.0), 2.0], rel=1e-9)
    assert value_range(x) == [pytest.approx((-3.0, 3.0), abs=1e-6), (-2.0, -2.0)]
    stamps = np.array([0, 10, 20, 50, 60, 80])
    assert stamp_gaps(stamps) == 3  # 30 and 40 missing, and 70
    assert missing_stamps(np.array([0, 10, 20, 30]), stamps) == 1


def test_joint_metrics_without_bound_or_effort_report_none():
    t = np.arange(5) * DT
    error = np.column_stack([t, -t])
    m = joint_metrics(('a', 'b'), t, error, None, None, None)
    assert [j.max_bound_ratio for j in m] == [None, None]
    assert [j.first_bound_crossing_s for j in m] == [None, None]
    assert [j.max_abs_u_Nm for j in m] == [None, None]
    assert m[1].final_error_rad == pytest.approx(-4 * DT)
    d = m[0].to_dict()
    assert d['final_error_deg'] == pytest.approx(math.degrees(4 * DT))
