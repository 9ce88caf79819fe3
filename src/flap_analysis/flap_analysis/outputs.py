"""CSV outputs of flap-analyze: trials.csv and slopes.csv with exactly the columns of issue 3.

Angles and slopes are converted to degrees where the column name says ``_deg``; NaN is written
as ``nan``. trials.csv holds the valid trials (wings-on rows as fitted, i.e. body-subtracted
where a replicate exists; body-only replicates as measured); invalid trials go to problems.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Iterable, Union

from .records import SlopeRow, TrialRow

TRIAL_COLUMNS = ('trial_id', 'body_config', 'wings_attached', 'wind_speed_mps', 'frequency_hz',
                 'pitch_deg', 'strouhal', 'n_wingbeats_used', 'cl', 'cd', 'cm_le', 'cm_le_std',
                 'body_subtracted', 'wind_speed_note', 'drift_corrected')
SLOPE_COLUMNS = ('body_config', 'wind_speed_mps', 'frequency_hz', 'strouhal', 'n_angles',
                 'slope_per_deg', 'slope_se_per_deg', 'intercept', 'body_subtracted',
                 'qsbe_full_per_deg', 'qsbe_reduced_per_deg', 'x_ac_chord')
PER_DEG = math.pi / 180.0


def _fmt(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else f'{value:.10g}'
    return str(value)


def trial_record(row: TrialRow) -> dict:
    return {'trial_id': row.trial_id, 'body_config': row.body_config,
            'wings_attached': row.wings_attached, 'wind_speed_mps': row.wind_speed_mps,
            'frequency_hz': row.frequency_hz, 'pitch_deg': math.degrees(row.pitch_rad),
            'strouhal': row.strouhal, 'n_wingbeats_used': row.n_wingbeats_used, 'cl': row.cl,
            'cd': row.cd, 'cm_le': row.cm_le, 'cm_le_std': row.cm_le_std,
            'body_subtracted': row.body_subtracted, 'wind_speed_note': row.wind_speed_note,
            'drift_corrected': row.drift_corrected}


def slope_record(s: SlopeRow) -> dict:
    return {'body_config': s.body_config, 'wind_speed_mps': s.wind_speed_mps,
            'frequency_hz': s.frequency_hz, 'strouhal': s.strouhal, 'n_angles': s.n_angles,
            'slope_per_deg': s.slope_per_rad * PER_DEG, 'slope_se_per_deg': s.slope_se_per_rad * PER_DEG,
            'intercept': s.intercept, 'body_subtracted': s.body_subtracted,
            'qsbe_full_per_deg': s.qsbe_full_per_rad * PER_DEG,
            'qsbe_reduced_per_deg': s.qsbe_reduced_per_rad * PER_DEG, 'x_ac_chord': s.x_ac_chord}


def _write(path: Path, columns: tuple, records: Iterable[dict]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='', encoding='utf-8') as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for rec in records:
            w.writerow([_fmt(rec[c]) for c in columns])
    return path


def write_trials_csv(path: Union[str, Path], rows: Iterable[TrialRow]) -> Path:
    """Valid rows only, in the order given."""
    return _write(Path(path), TRIAL_COLUMNS, (trial_record(r) for r in rows if r.valid))


def write_slopes_csv(path: Union[str, Path], slopes: Iterable[SlopeRow]) -> Path:
    return _write(Path(path), SLOPE_COLUMNS, (slope_record(s) for s in slopes))


def read_csv(path: Union[str, Path]) -> list[dict]:
    """Read one of these CSVs back (strings; for tests and tools)."""
    with open(path, newline='', encoding='utf-8') as fh:
        return list(csv.DictReader(fh))
