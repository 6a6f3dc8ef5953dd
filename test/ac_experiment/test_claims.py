"""The paper's claims on synthetic metrics: each must PASS and must FAIL on purpose."""

import pytest

from ac_experiment.claims import evaluate


def metrics(ratios, crossing=(None, None), tv=(100.0, 10.0), w=None):
    return {
        'joints': [
            {
                'joint': j,
                'max_bound_ratio': r,
                'first_bound_crossing_s': c,
                'chattering_Nm_per_s': t,
            }
            for j, r, c, t in zip(('main_boom_joint', 'aux_boom_joint'), ratios, crossing, tv)
        ],
        'assumption_w': w,
    }


@pytest.mark.parametrize(
    'claim, runs, passed',
    [
        ({'check': 'inside_bound', 'runs': ['a']}, {'a': metrics((0.5, 0.99))}, True),
        (
            {'check': 'inside_bound', 'runs': ['a', 'b']},
            {'a': metrics((0.5, 0.5)), 'b': metrics((1.0, 0.2))},
            False,
        ),
        (
            {'check': 'inside_bound', 'runs': ['a']},
            {'a': metrics((None, 0.2))},
            False,
        ),  # ϑ unknown: no claim
        ({'check': 'leaves_bound', 'runs': ['a']}, {'a': metrics((0.5, 1.3), (None, 41.2))}, True),
        ({'check': 'leaves_bound', 'runs': ['a']}, {'a': metrics((0.5, 0.999))}, False),
        (
            {'check': 'chatters_more', 'run': 's', 'than': 'c', 'factor': 10},
            {
                's': metrics((0.1, 0.1), tv=(5000.0, 600.0)),
                'c': metrics((0.1, 0.1), tv=(400.0, 100.0)),
            },
            True,
        ),
        (
            {'check': 'chatters_more', 'run': 's', 'than': 'c', 'factor': 10},
            {
                's': metrics((0.1, 0.1), tv=(3000.0, 600.0)),
                'c': metrics((0.1, 0.1), tv=(400.0, 100.0)),
            },
            False,
        ),
        (
            {'check': 'w_above', 'run': 'a', 'level': -0.5},
            {'a': metrics((0.1, 0.1), w={'min': -0.2, 'max': 0.1, 'time_of_min_s': 3.0})},
            True,
        ),
        (
            {'check': 'w_above', 'run': 'a', 'level': -0.5},
            {'a': metrics((0.1, 0.1), w={'min': -0.6, 'max': 0.1, 'time_of_min_s': 3.0})},
            False,
        ),
        ({'check': 'w_above', 'run': 'a', 'level': -0.5}, {'a': metrics((0.1, 0.1))}, False),
    ],
)
def test_claim_verdict(claim, runs, passed):
    (result,) = evaluate([claim], runs)
    assert result.passed is passed
    assert result.measured  # always says what was measured


def test_measured_text_carries_the_numbers():
    (result,) = evaluate(
        [{'check': 'leaves_bound', 'runs': ['acbc']}],
        {'acbc': metrics((0.61, 1.27), (None, 38.5))},
    )
    assert '1.270' in result.measured and '38.50 s' in result.measured


def test_a_perfect_run_is_inside_and_a_truncated_one_proves_nothing():
    perfect = metrics((0.0, 0.0))
    truncated = dict(metrics((0.3, 0.3)), missing={'state_steps': 1200})
    (result,) = evaluate([{'check': 'inside_bound', 'runs': ['p']}], {'p': perfect})
    assert result.passed
    (result,) = evaluate([{'check': 'inside_bound', 'runs': ['t']}], {'t': truncated})
    assert not result.passed
