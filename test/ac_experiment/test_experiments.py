"""Experiment files: the shipped ones load, and a broken one says where and why."""

import pytest
import yaml

from ac_experiment.experiments import ExperimentError, available, load_experiment


def test_shipped_experiments_load_with_checked_parameters():
    assert {'fig5_6', 'fig7_8', 'fig9', 'paper'} <= set(available())
    paper = load_experiment('paper')
    ids = [r.run_id for r in paper.runs]
    assert len(ids) == len(set(ids)) == 10
    by_id = {r.run_id: r for r in paper.runs}
    assert by_id['fig5_6/lqr'].parameters['ac_sim']['uncertainty_profile'] == 'nominal'
    assert by_id['fig5_6/lqr'].parameters['ac_controller']['controller_type'] == 'lqr'
    # The base params file comes along: the paper's initial deviation in every run.
    assert by_id['fig9/kappa_0.5'].parameters['ac_sim']['initial_position_deg'] == [10.0, 118.0]
    assert by_id['fig9/kappa_0.5'].parameters['ac_controller']['kappa'] == 0.5
    assert (
        yaml.safe_load(by_id['fig7_8/acbc'].params_yaml())['ac_controller']['ros__parameters'][
            'controller_type'
        ]
        == 'acbc'
    )


@pytest.mark.parametrize(
    'doc, says',
    [
        ({'runs': [{'name': 'a', 'parameters': {'ac_controller': {'kappa': -1.0}}}]}, 'kappa'),
        ({'runs': [{'name': 'a', 'parameters': {'ac_controller': {'kapa': 1.0}}}]}, 'kapa'),
        ({'runs': [{'name': 'a', 'parameters': {'ac_plant': {}}}]}, 'ac_plant'),
        ({'runs': [{'name': 'a'}, {'name': 'a'}]}, 'repeat'),
        (
            {'runs': [{'name': 'a'}], 'claims': [{'check': 'inside_bound', 'runs': ['b']}]},
            'unknown runs',
        ),
        ({'runs': [{'name': 'a'}], 'claims': [{'check': 'faster'}]}, 'check must be'),
        (
            {
                'runs': [{'name': 'a'}],
                'figures': [{'kind': 'pie', 'runs': ['a'], 'file': 'x.png'}],
            },
            'kind',
        ),
        ({'include': ['broken']}, 'includes itself'),
        ({}, 'no runs'),
        (
            {
                'runs': [
                    {
                        'name': 'a',
                        'parameters': {'ac_sim': {'initial_position_deg': [16.0, 118.0]}},
                    }
                ]
            },
            'bound_initial_deg',
        ),
    ],
)
def test_broken_experiment_is_refused_with_the_reason(tmp_path, doc, says):
    path = tmp_path / 'broken.yaml'
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ExperimentError) as info:
        load_experiment(str(path))
    assert says in str(info.value)
