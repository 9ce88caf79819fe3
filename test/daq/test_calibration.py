"""The ATI .cal parser against the real fixture files (values read off the files by hand)."""
from pathlib import Path

import numpy as np
import pytest

from flap_daq.calibration import CalibrationError, load_calibration

FIXTURES = Path(__file__).resolve().parents[1] / 'fixtures' / 'ati'
GAMMA = FIXTURES / 'FT43243-gamma-ip65-SI-65-5.cal'
NANO = FIXTURES / 'FT9042-nano17-SI-12-0.12.cal'


def test_gamma_n_and_n_m():
    cal = load_calibration(GAMMA)
    assert cal.serial == 'FT43243' and cal.body_style == 'Gamma IP65'
    assert cal.matrix.shape == (6, 6)
    # UserAxis rows, not the internal Axis rows
    assert cal.matrix[0, 0] == pytest.approx(0.21450)
    assert cal.matrix[2, 4] == pytest.approx(24.94441)
    assert cal.matrix[4, 0] == pytest.approx(0.83625)          # N-m: unchanged
    np.testing.assert_allclose(cal.rated_max, [65, 65, 200, 5, 5, 5])
    assert cal.output_range_v == 10


def test_nano17_torque_in_n_mm_becomes_n_m():
    cal = load_calibration(NANO)
    assert cal.torque_units == 'N-mm'
    assert cal.matrix[0, 3] == pytest.approx(-1.73175)          # forces in N stay
    assert cal.matrix[3, 1] == pytest.approx(12.89031e-3)       # Tx row: N-mm/V -> N m/V
    assert cal.matrix[5, 5] == pytest.approx(7.52888e-3)
    np.testing.assert_allclose(cal.rated_max, [12, 12, 17, 0.12, 0.12, 0.12])


def test_volts_to_wrench_one_gauge():
    cal = load_calibration(GAMMA)
    volts = np.zeros((2, 6))
    volts[0, 0] = 1.0                      # 1 V on gauge 0 -> first column of UserAxis
    volts[1, 3] = -2.0
    w = cal.volts_to_wrench(volts)
    np.testing.assert_allclose(w[0], [0.21450, -0.12461, 24.79528, -0.00249, 0.83625, 0.00056])
    np.testing.assert_allclose(w[1], -2 * np.array([-13.86796, -8.02087, 0.17155, -0.18285, 0.30917, -0.43866]))
    np.testing.assert_allclose(cal.wrench_to_volts(w), volts, atol=1e-12)


def test_lbf_file_is_converted(tmp_path):
    text = GAMMA.read_text().replace('ForceUnits="N"', 'ForceUnits="lbf"').replace(
        'TorqueUnits="N-m"', 'TorqueUnits="lbf-in"')
    p = tmp_path / 'lbf.cal'
    p.write_text(text)
    cal = load_calibration(p)
    assert cal.matrix[0, 0] == pytest.approx(0.21450 * 4.4482216152605)
    assert cal.rated_max[3] == pytest.approx(5 * 0.112984829027617)


@pytest.mark.parametrize('edit, words', [
    (lambda t: t.replace('<UserAxis Name="Tz"', '<Nothing Name="Tz"'), 'missing UserAxis'),
    (lambda t: t.replace('TorqueUnits="N-m"', 'TorqueUnits="furlong"'), 'TorqueUnits'),
    (lambda t: t.replace('0.21450  -0.01841', '0.21450'), '5 values'),
    (lambda t: t[:200], 'not a valid'),
])
def test_bad_files_name_the_problem(tmp_path, edit, words):
    p = tmp_path / 'bad.cal'
    p.write_text(edit(GAMMA.read_text()))
    with pytest.raises(CalibrationError, match=words):
        load_calibration(p)


def test_missing_file():
    with pytest.raises(CalibrationError, match='not found'):
        load_calibration('/nonexistent/x.cal')
