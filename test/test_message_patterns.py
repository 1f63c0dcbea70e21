"""The bare message-pattern measurement: each pattern's loop completes every tick it counts."""

from pathlib import Path
import sys

import pytest

# A measurement of the repository (benchmarks/), not of the package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'benchmarks'))
import message_patterns  # noqa: E402, I100, I202


@pytest.mark.parametrize('pattern, deliveries', [
    # /clock to 4 nodes; r to 2, y_m, y, u to 1 each; r, y_m, y, u to the clock
    ('clock', 4 + 5 + 4),
    # /clock to the generator; the loop's 5; r, y_m, y, u to the clock
    ('inputs', 1 + 5 + 4),
    # /clock to the generator; the loop's 5; u to the clock
    ('inputs-bare', 1 + 5 + 1),
])
def test_each_pattern_runs_every_tick_with_its_deliveries(pattern, deliveries):
    ticks = 40
    microseconds, counted = message_patterns.run(pattern, ticks, timeout=60.0)
    assert microseconds > 0
    # a tick's deliveries, whatever the ends add or leave in flight: y_0, published at the
    # start, and the last tick's samples to readers other than the clock (at most 5 of 520)
    assert round(counted) == deliveries, counted


def test_the_table_has_every_pattern_and_a_bad_option_is_refused(capsys):
    assert message_patterns.main(['--ticks', '10', '--repeat', '1', '--timeout', '60']) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[0] == '| pattern | deliveries a tick | us a tick: min | median | max |'
    assert [row.split(' | ')[0] for row in rows[2:]] == ['| clock', '| inputs',
                                                         '| inputs-bare']
    with pytest.raises(SystemExit) as refused:
        message_patterns.main(['--patterns', 'clock,nothing'])
    assert refused.value.code == 2
    assert ("--patterns must name ['clock', 'inputs', 'inputs-bare'], --ticks and --repeat be "
            '>= 1, --timeout > 0') in capsys.readouterr().err
