"""Pure parts of flap-demo: progress display, slope table, trend verdict, argument errors."""
import io
import math
from types import SimpleNamespace as NS

import pytest

from flap_sweep.cli.demo import _node_params, main, slope_table, stiffness_trend
from flap_sweep.progress_display import ProgressDisplay, format_eta


def fb(i, state, n=3, eta=65.0):
    spec = NS(trial_id=f't{i}', wind_speed_mps=4.0, frequency_hz=2.0, pitch_rad=math.radians(-6),
              wings_attached=True)
    return NS(trial_index=i, n_trials=n, spec=spec, state=state, eta_s=eta)


def test_progress_off_a_terminal_is_one_line_per_trial_plus_notable_states():
    out = io.StringIO()
    d = ProgressDisplay(out, tty=False)
    for i, state in [(0, 'SET_WIND'), (0, 'RECORD'), (0, 'SUSPENDED'), (0, 'RECORD'), (1, 'SET_WIND'),
                     (1, 'RECORD')]:
        d.feedback(fb(i, state))
    d.result(NS(spec=NS(trial_id='t0'), valid=True, strouhal=0.25, cm_le=-0.01, cl=0.5, cd=0.1,
                n_wingbeats_used=180, body_subtracted=True, message=''))
    d.result(NS(spec=NS(trial_id='t1'), valid=False, message='no samples'))
    lines = out.getvalue().splitlines()
    assert [ln[:7] for ln in lines[:4]] == ['[1/3] S', '[1/3] S', '[1/3] R', '[2/3] S']
    assert 'SUSPENDED' in lines[1] and 'alpha -6 deg' in lines[0] and 'ETA 1:05' in lines[0]
    assert 'St 0.250' in lines[4] and 'body-subtracted' in lines[4]
    assert 'not reduced: no samples' in lines[5]


def test_progress_on_a_terminal_redraws_one_line_and_prints_results_above_it():
    out = io.StringIO()
    d = ProgressDisplay(out, tty=True)
    d.feedback(fb(0, 'RECORD'))
    d.feedback(fb(0, 'SPIN_DOWN'))
    d.message('hello')
    d.finish()
    text = out.getvalue()
    assert text.count('\r\x1b[2K') == 3, 'two redraws and one print above the status line'
    assert 'hello\n[1/3] SPIN_DOWN' in text and text.endswith('\n')


def test_format_eta():
    assert format_eta(5) == '0:05' and format_eta(3725) == '1:02:05' and format_eta(math.nan) == '?'


def test_trend_and_table():
    rows = [{'body_config': 'half', 'strouhal': '0.5', 'slope_per_deg': '-0.04', 'slope_se_per_deg': '0.001',
             'wind_speed_mps': '3', 'frequency_hz': '5', 'n_angles': '5', 'qsbe_full_per_deg': '-0.05',
             'qsbe_reduced_per_deg': '-0.057', 'x_ac_chord': '0.35'},
            {'body_config': 'half', 'strouhal': '0', 'slope_per_deg': '-0.027', 'slope_se_per_deg': 'nan',
             'wind_speed_mps': '3', 'frequency_hz': '0', 'n_angles': '5', 'qsbe_full_per_deg': '-0.027',
             'qsbe_reduced_per_deg': '-0.027', 'x_ac_chord': '0.25'}]
    assert stiffness_trend(rows) == 1.0
    assert stiffness_trend([dict(rows[0], slope_per_deg='-0.01'), rows[1]]) == -1.0
    assert stiffness_trend(rows[:1]) is None
    table = slope_table(rows).splitlines()
    assert 'QSBE full' in table[0]
    assert table[2].split()[3] == '0.000' and table[3].split()[3] == '0.500', 'sorted by St'
    assert '-0.04000' in table[3] and '-0.05000' in table[3]


def test_bad_arguments_are_refused(tmp_path, capsys):
    with pytest.raises(ValueError, match='NODE.NAME=VALUE'):
        _node_params(['tunnel=3'])
    assert _node_params(['tunnel.sim.tau_s=0.5']) == {'tunnel': {'sim.tau_s': '0.5'}}
    assert main(['--plan', str(tmp_path / 'missing.yaml'), '--out', str(tmp_path / 'o')]) == 2
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nwind_speeds_mps: [-1]\n')
    assert main(['--plan', str(bad), '--out', str(tmp_path / 'o2')]) == 2
    assert 'error' in capsys.readouterr().err
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('')
    assert main(['--out', str(tmp_path / 'full')]) == 2
    assert 'not empty' in capsys.readouterr().err
