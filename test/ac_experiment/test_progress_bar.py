"""ac_experiment's progress: simulated seconds from the plants' logs, an ETA, stderr only."""

from __future__ import annotations

import io

from ac_experiment.experiment_cli import Progress, bag_name
from ac_experiment.experiments import Run

RUNS = [Run('sec/a', 'A', 'sec', {}), Run('sec/b', 'B', 'sec', {})]
DURATIONS = {'sec/a': 60.0, 'sec/b': 60.0}


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class Terminal(io.StringIO):
    def isatty(self):
        return True


def plant_log(out_dir, run, *simulated):
    """The lines ac_sim logs as it goes (the format ac_experiment reads)."""
    log = out_dir / 'logs' / bag_name(run) / 'ac_sim.log'
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_text(''.join(f'[INFO] [ac_sim]: simulated {s:.1f} s of 60.0 s\n' for s in simulated))


def test_the_line_counts_simulated_seconds_and_extrapolates_the_eta(tmp_path):
    clock, stream = Clock(), io.StringIO()
    progress = Progress(RUNS, tmp_path, DURATIONS, stream=stream, clock=clock)
    progress.started['sec/a'] = True
    plant_log(tmp_path, RUNS[0], 10.0, 30.0)
    clock.now += 10.0
    progress.show()
    line = stream.getvalue()
    # 30 of 120 simulated seconds in 10 s of wall time: 25 %; 90 more at 3 sim s per s take 30 s.
    assert '25%' in line and '00:10<00:30' in line, line
    assert 'runs 0/2' in line and 'sec/a 30/60 s' in line, line
    assert '\r' not in line  # not a terminal: plain lines for a log


def test_a_finished_run_counts_whole_and_lines_are_rate_limited(tmp_path):
    clock, stream = Clock(), io.StringIO()
    progress = Progress(RUNS, tmp_path, DURATIONS, stream=stream, clock=clock)
    progress.show()
    clock.now += 1.0
    progress.show()  # within LOG_PERIOD of the last line: nothing new
    assert len(stream.getvalue().splitlines()) == 1
    progress.done['sec/a'] = 'ok'  # its log may lag; a finished run is its whole duration
    clock.now += 1.0
    progress.show(final=True)
    last = stream.getvalue().splitlines()[-1]
    assert len(stream.getvalue().splitlines()) == 2
    assert '50%' in last and 'runs 1/2' in last, last


def test_on_a_terminal_it_is_a_tqdm_bar(tmp_path):
    stream = Terminal()
    progress = Progress(RUNS, tmp_path, DURATIONS, stream=stream)
    progress.started['sec/b'] = True
    plant_log(tmp_path, RUNS[1], 60.0)
    progress.show()
    progress.show(final=True)
    text = stream.getvalue()
    assert '\r' in text and '60/120 sim s' in text and ' 50%' in text, text
    assert 'runs 0/2' in text and 'sec/b 60/60 s' in text, text
