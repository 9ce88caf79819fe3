"""flap-qsbe as a user runs it (the installed script)."""
import csv
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as ref  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / 'install' / 'flap_analysis' / 'bin' / 'flap-qsbe'


def run(*args):
    return subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, timeout=60)


def test_csv_reproduces_the_papers_reduced_model():
    out = run('--strouhal', '0', '0.2', '0.4', '--variants')
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader(io.StringIO(out.stdout)))
    assert list(rows[0]) == ['strouhal', 'factor_full', 'factor_reduced', 'factor_no_cos',
                             'factor_geometric_aoa', 'factor_no_wind']
    assert float(rows[0]['factor_full']) == 1.0 and float(rows[0]['factor_reduced']) == 1.0
    assert [round(100 * (float(r['factor_reduced']) - 1)) for r in rows[1:]] == [11, 63]
    assert float(rows[2]['factor_full']) == pytest.approx(ref.slope_factor(0.4), abs=1e-7)


def test_json_amplitude_and_rig(tmp_path):
    rig = tmp_path / 'rig.yaml'
    rig.write_text('rig:\n  span_m: 0.2\n  tip_radius_m: 0.3\n  amplitude_rad: 0.7\n')
    out = run('-s', '0.3', '--rig', str(rig), '--format', 'json', '--a0', '-1.5')
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data['amplitude_rad'] == 0.7 and data['span_ratio'] == pytest.approx(0.2 / 0.3)
    f = ref.frequency_for(0.3, 0.7, r_tip=0.3)
    h = 1e-4
    num = (ref.cycle_span_mean(lambda t, r: ref.blade_moment(t, r, h, f, 0.7), f, span=0.2, r_tip=0.3)
           - ref.cycle_span_mean(lambda t, r: ref.blade_moment(t, r, -h, f, 0.7), f, span=0.2, r_tip=0.3)) / (2 * h)
    row = data['rows'][0]
    assert row['factor_full'] == pytest.approx(num, abs=1e-7)
    assert row['qsbe_full_per_deg'] == pytest.approx(-1.5 * math.pi / 180 * num, abs=1e-8)
    out = run('-s', '0.3', '--amplitude-deg', '45', '--format', 'json')
    assert json.loads(out.stdout)['amplitude_rad'] == pytest.approx(math.pi / 4)


@pytest.mark.parametrize('args, words', [
    (('-s', '-0.1'), 'strouhal'),
    (('-s', '0.1', '--rig', '/nonexistent/rig.yaml'), 'rig.yaml'),
    (('-s', '0.1', '--amplitude-deg', '95'), 'amplitude'),
])
def test_bad_input_exits_2_with_a_message(args, words):
    out = run(*args)
    assert out.returncode == 2
    assert words in out.stderr and out.stdout == ''
