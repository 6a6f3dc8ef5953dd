"""Campaign files: what they may say, and one clear line for what they may not."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ac_batch.campaign import CampaignError, TuneSpec, load_campaign, parse_campaign

REPO = Path(__file__).resolve().parents[2]
CAMPAIGN = REPO / 'config' / 'campaigns' / 'sec52_class.yaml'
BASE = str(REPO / 'config' / 'sec52.yaml')


def parse(doc):
    return parse_campaign(doc, REPO / 'config' / 'campaigns' / 'test.yaml')


def test_the_shipped_campaign_parses_as_the_issue_describes_the_class():
    campaign = load_campaign(CAMPAIGN)
    by_name = {d.name: d for d in campaign.distributions}
    assert by_name['uncertainty_amplitude'].args == ([0.0] * 3, [0.04, 0.04, 0.02])
    assert by_name['uncertainty_frequency'].args == ([0.2] * 3, [5.0] * 3)
    assert by_name['boom_mass_scale'].args == ([0.95] * 2, [1.05] * 2)
    assert by_name['initial_position_deg'].args == 0.9
    assert campaign.fixed['ac_sim']['uncertainty_profile'] == 'sinusoidal'
    assert set(campaign.tune.gains) == {'servo_gain', 'kappa', 'adaptation_gain',
                                        'adaptation_decay', 'phi'}  # fmt: skip


@pytest.mark.parametrize(
    'doc, message',
    [
        ([], 'the top level must be a mapping'),
        ({'scenario': 3}, "unknown key 'scenario'"),
        ({'scenarios': 0}, 'scenarios must be an integer ≥ 1'),
        ({'seed': -1}, 'seed must be an integer ≥ 0'),
        ({'duration': 0}, 'duration must be a positive number'),
        ({'params_file': 'nowhere.yaml'}, 'no such file'),
        ({'fixed': {'ac_plant': {}}}, "unknown node 'ac_plant'"),
        ({'fixed': {'ac_sim': {'dtt': 1}}}, "unknown parameter 'dtt'"),
        ({'fixed': {'ac_controller': {'kappa': -1.0}}}, "'kappa'"),
        ({'randomised': {'ac_sim': {'dt': 0.001}}}, 'needs a mapping with one of'),
        ({'randomised': {'ac_sim': {'dt': {'normal': [0, 1]}}}}, 'needs exactly one of'),
        ({'randomised': {'ac_sim': {'dt': {'uniform': [2, 1]}}}}, 'low ≤ high'),
        ({'randomised': {'ac_sim': {'dt': {'uniform': [0, 'x']}}}}, 'finite numbers'),
        (
            {'randomised': {'ac_sim': {'boom_mass_scale': {'uniform': [[1], [1, 2]]}}}},
            'of one length',
        ),
        ({'randomised': {'ac_controller': {'kappa': {'choice': []}}}}, 'non-empty list'),
        (
            {'randomised': {'ac_sim': {'dt': {'around_reference': 0.5}}}},
            'applies to ac_sim.initial_position_deg only',
        ),
        (
            {'randomised': {'ac_sim': {'initial_position_deg': {'around_reference': 1.0}}}},
            r'fraction of ϑ0 in \[0, 1\)',
        ),
        ({'randomised': {'ac_controller': {'kappa': {'uniform': [-2.0, -1.0]}}}}, "'kappa'"),
        ({'tune': {'gains': {'bound_initial_deg': [1, 2]}}}, 'is the bound'),
        ({'tune': {'gains': {'weight_matrix': [1, 2]}}}, 'not a tunable gain'),
        ({'tune': {'gains': {'kappa': [2, 1]}}}, 'low < high'),
        ({'tune': {'gains': {'kappa': [0.1, 1]}, 'log': ['phi']}}, 'which tune.gains does not'),
        ({'tune': {'gains': {'kappa': [0.1, 1]}, 'objective': 'mean'}}, 'tune.objective'),
        ({'tune': {'gains': {'kappa': [0.1, 1]}, 'limits': {'max_u': 1}}}, 'tune.limits'),
        ({'tune': {'gains': {'kappa': [0.1, 1]}, 'limits': {'tv_u': -1}}}, 'positive number'),
    ],
)
def test_bad_input_is_refused_in_one_line_naming_it(doc, message):
    if isinstance(doc, dict):
        doc.setdefault('params_file', BASE)
    with pytest.raises(CampaignError, match=message) as info:
        parse(doc)
    assert '\n' not in str(info.value)


def test_a_malformed_file_names_itself(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('randomised: [\n')
    with pytest.raises(CampaignError, match=f'{path}: malformed YAML'):
        load_campaign(path)


def test_an_empty_tune_section_leaves_the_defaults():
    assert parse({'params_file': BASE}).tune == TuneSpec()


JUNK = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=True)
    | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3)
    | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8,
)  # fmt: skip
KEYS = st.sampled_from(['fixed', 'randomised', 'tune', 'scenarios', 'seed', 'duration'])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(KEYS, JUNK, max_size=3))
def test_any_document_parses_or_is_refused_with_a_campaign_error(doc):
    doc = dict(doc, params_file=BASE)
    try:
        parse(doc)
    except CampaignError as exc:
        assert str(exc) and '\n' not in str(exc)


@settings(max_examples=60, deadline=None)
@given(
    low=st.floats(0.0, 0.5), width=st.floats(0.0, 0.4), seed=st.integers(0, 2**32),
    index=st.integers(1, 10**6),
)  # fmt: skip
def test_a_uniform_draw_stays_in_its_range(low, width, seed, index):
    campaign = parse({
        'params_file': BASE,
        'randomised': {'ac_sim': {'uncertainty_amplitude': {
            'uniform': [[low] * 3, [low + width] * 3]}}},
    })  # fmt: skip
    drawn = campaign.scenario(index, seed)['ac_sim']['uncertainty_amplitude']
    assert all(low <= a <= low + width for a in drawn)
