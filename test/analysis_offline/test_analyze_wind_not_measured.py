"""flap-analyze marks trials whose tunnel reported its setpoint (no measured wind speed)."""
import csv
import subprocess

import numpy as np
import pytest

from flap_analysis.assembler import END, START
from support.bagwriter import ContractBagWriter
from support.synthetic import wrench_from_coefficients
from flap_analysis.trialspec import TrialSpec
from flap_common.rig import Rig
from rosproc import executable

NS = 10 ** 9
RIG = Rig()


def test_setpoint_windows_are_marked_wind_speed_not_measured(tmp_path):
    rho, u = 1.2, 4.0
    trials = [('measured', 'pitot', 0.0), ('unmeasured', 'setpoint', 0.1)]
    with ContractBagWriter(tmp_path / 'bag') as bag:
        bag.rig(NS, RIG)
        t0 = 10 * NS
        for k, (tid, source, pitch) in enumerate(trials):
            spec = TrialSpec(trial_id=tid, body_config='half', wings_attached=True,
                             wind_speed_mps=u, frequency_hz=0.0, pitch_rad=pitch, duration_s=2.0)
            start, end = t0 + k * 5 * NS, t0 + k * 5 * NS + 2 * NS
            ts = np.arange(start - NS, end + NS, NS // 500, dtype=np.int64)
            w = np.tile(wrench_from_coefficients(0.5, 0.1, -0.02, pitch, u, rho, RIG), (ts.size, 1))
            for tt in range(start - NS, end + NS, NS // 10):
                bag.tunnel(tt, u, rho, wind_speed_source=source)
            bag.event(start, START, 's', spec)
            bag.wrench(ts, w)
            bag.event(end, END, 's', spec)
    out = tmp_path / 'out'
    proc = subprocess.run([executable('flap_analysis', 'flap_analyze'), str(tmp_path / 'bag'),
                           '--out', str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    with open(out / 'trials.csv') as fh:
        header = fh.readline().strip().split(',')
        fh.seek(0)
        rows = {r['trial_id']: r for r in csv.DictReader(fh)}
    assert 'wind_speed_note' in header[13:] and header[:13][-1] == 'body_subtracted'   # appended, none renamed
    assert rows['unmeasured']['wind_speed_note'] == 'wind speed not measured'
    assert rows['measured']['wind_speed_note'] == ''
    for r in rows.values():     # the numbers themselves are reduced as before
        assert float(r['cl']) == pytest.approx(0.5, rel=1e-6)
        assert float(r['wind_speed_mps']) == pytest.approx(u)
    summary = (out / 'summary.md').read_text()
    assert 'Wind speed not measured** in 1 trial(s)' in summary and 'unmeasured' in summary
