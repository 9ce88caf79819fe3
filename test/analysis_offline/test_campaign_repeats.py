"""A trial the sweep redoes (drift repeat, suspender) counts once: the later window wins."""
import math

from flap_analysis.campaign import Campaign
from flap_analysis.records import TrialRow


def _row(cm: float, valid: bool = True, start: int = 0) -> TrialRow:
    return TrialRow(trial_id='half-wings-U4-f2-a0', sweep_id='s', body_config='half', wings_attached=True,
                    wind_speed_mps=4.0, air_density_kgpm3=1.2, frequency_hz=2.0, pitch_rad=0.0,
                    strouhal=0.1, n_wingbeats_used=8, cl=0.1, cd=0.05, cm_le=cm, cn=0.1,
                    valid=valid, message='' if valid else 'drift', start_ns=start)


def test_repeat_replaces_the_earlier_window():
    c = Campaign()
    c.add(_row(-0.5, start=1))
    c.add(_row(-0.7, start=2))
    assert len(c.rows) == 1 and c.rows[0].cm_le == -0.7
    assert any('recorded again' in n for n in c.notes)


def test_invalid_repeat_keeps_the_valid_window():
    c = Campaign()
    c.extend([_row(-0.5, start=1), _row(math.nan, valid=False, start=2)])
    assert len(c.rows) == 1 and c.rows[0].cm_le == -0.5 and c.rows[0].valid
