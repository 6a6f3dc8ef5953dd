"""ac_analyze writes only the files it is told to, and replaces one only with --overwrite."""

from __future__ import annotations

import json

from ac_analysis.analyze import main


def test_an_existing_json_is_refused_untouched_then_replaced_with_overwrite(
    nominal_bag, tmp_path, capsys
):
    out = tmp_path / 'metrics.json'
    out.write_text('mine\n')
    assert main([str(nominal_bag), '--json', str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and str(out) in err and '--overwrite' in err, err
    assert out.read_text() == 'mine\n'

    assert main([str(nominal_bag), '--json', str(out), '--overwrite']) == 0
    assert json.loads(out.read_text())['bags'][0]['path'] == str(nominal_bag)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['metrics.json']  # nothing else written


def test_an_existing_plot_is_refused_before_any_bag_is_read(tmp_path, capsys):
    plot = tmp_path / 'plot.png'
    plot.write_bytes(b'mine')
    # The bag does not exist: the refusal comes first, so it is the one reported.
    assert main([str(tmp_path / 'absent'), '--plot', str(plot)]) == 2
    err = capsys.readouterr().err
    assert str(plot) in err and 'absent' not in err, err
    assert plot.read_bytes() == b'mine'


def test_a_directory_is_no_output_file(nominal_bag, tmp_path, capsys):
    assert main([str(nominal_bag), '--json', str(tmp_path), '--overwrite']) == 2
    assert 'is a directory' in capsys.readouterr().err
