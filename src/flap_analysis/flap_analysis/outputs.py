"""Outputs of flap-analyze: trials.csv and slopes.csv (issue 3's columns first, new ones appended,
none renamed) and the same tables as MATLAB files (results/trials.mat, slopes.mat).

Angles and slopes are converted to degrees where the column name says ``_deg``; NaN is written
as ``nan``. trials.csv holds the valid trials (wings-on rows as fitted, i.e. body-subtracted
where a replicate exists; body-only replicates and wind-off trials as measured); invalid trials
go to problems. slopes.csv has a row per set and reading: raw (body_subtracted false) for every
set, body-subtracted where replicates exist.

The .mat files hold one 1 x N struct array each (``trials``, ``slopes``) whose fields are the CSV
columns (numbers as double, flags as logical, names as char), so the lab's MATLAB scripts load a
campaign with ``load('slopes.mat'); [slopes.strouhal]``.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Iterable, Optional, Union

from .records import SlopeRow, TrialRow, replicate_of

TRIAL_COLUMNS = ('trial_id', 'body_config', 'wings_attached', 'wind_speed_mps', 'frequency_hz',
                 'pitch_deg', 'strouhal', 'n_wingbeats_used', 'cl', 'cd', 'cm_le', 'cm_le_std',
                 'body_subtracted', 'wind_speed_note', 'drift_corrected',
                 # appended by issue 12 (never rename or reorder the ones above)
                 'cn', 'cl_std', 'cd_std', 'air_density_kgpm3', 'nominal_wind_speed_mps', 'sweep_id',
                 'wind_off', 'wind_off_subtracted', 'fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm',
                 # appended by issue 21
                 'trigger_offset_s', 'trigger_end_offset_s',
                 # appended by issue 26: SE(C_M_AC) the paper's way, replicates, provenance
                 'cn_std', 'n_std', 'replicate', 'wind_speed_source', 'daq_backend', 'sensor_serial',
                 'cal_file', 'motor_backend', 'pitch_backend', 'fan_backend',
                 # appended by issue 22: the stroke's phase offset of wind-off flapping trials
                 'phase_offset_deg', 'phase_offset_se_deg',
                 # appended by issue 27: did the flow settle before START (settle_check.py); the
                 # drift chain's step and step variance the slope SE adds (--drift-chain)
                 'settle_z', 'drift_chain_step', 'drift_chain_var_nm2')
PROVENANCE_COLUMNS = ('daq_backend', 'sensor_serial', 'cal_file', 'motor_backend', 'pitch_backend',
                      'fan_backend')
SLOPE_COLUMNS = ('body_config', 'wind_speed_mps', 'frequency_hz', 'strouhal', 'n_angles',
                 'slope_per_deg', 'slope_se_per_deg', 'intercept', 'body_subtracted',
                 'qsbe_full_per_deg', 'qsbe_reduced_per_deg', 'x_ac_chord',
                 # appended by issue 12
                 'x_ac_err_chord', 'cm_ac', 'cm_ac_se', 'slope_eff_per_deg', 'slope_eff_se_per_deg',
                 'a0_per_deg', 'deviation_se', 'cn_slope_per_deg', 'n_trials', 'effective_wind',
                 'reduced_convention', 'a0_weighting',
                 # appended by issue 26 (paper_tables.py says what each is)
                 'a0_se_per_deg', 'qsbe_full_se_per_deg', 'cm_ac_se_paper', 'cl_slope_per_deg',
                 'cl_slope_se_per_deg', 'cl0', 'sm_slope_per_deg', 'reynolds', 'stiffness_le_nm_per_rad',
                 'inertia_qs_min_kgm2', 'f_over_fn', 'u_rel_sd', 'rho_rel_sd')
_PER_DEG_EXTRAS = {'a0_se_per_deg': 'a0_se_per_rad', 'qsbe_full_se_per_deg': 'qsbe_full_se_per_rad',
                   'cl_slope_per_deg': 'cl_slope_per_rad', 'cl_slope_se_per_deg': 'cl_slope_se_per_rad',
                   'sm_slope_per_deg': 'sm_slope_per_rad'}
_PLAIN_EXTRAS = ('cm_ac_se_paper', 'cl0', 'reynolds', 'stiffness_le_nm_per_rad', 'inertia_qs_min_kgm2',
                 'f_over_fn', 'u_rel_sd', 'rho_rel_sd')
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
            'drift_corrected': row.drift_corrected,
            'cn': row.cn, 'cl_std': row.cl_std,
            'cd_std': row.cd_std, 'air_density_kgpm3': row.air_density_kgpm3,
            'nominal_wind_speed_mps': row.nominal_wind_speed_mps, 'sweep_id': row.sweep_id,
            'wind_off': row.wind_off, 'wind_off_subtracted': row.wind_off_subtracted,
            'fx_n': row.fx_n, 'fy_n': row.fy_n, 'fz_n': row.fz_n, 'tx_nm': row.tx_nm,
            'ty_nm': row.ty_nm, 'tz_nm': row.tz_nm,
            'trigger_offset_s': row.trigger_offset_s,
            'trigger_end_offset_s': row.trigger_end_offset_s,
            'cn_std': row.cn_std, 'n_std': row.n_std, 'replicate': replicate_of(row.trial_id),
            'wind_speed_source': row.wind_speed_source or 'unknown',
            **{k: (row.provenance or {}).get(k, 'unknown') for k in PROVENANCE_COLUMNS},
            'phase_offset_deg': row.phase_offset_deg, 'phase_offset_se_deg': row.phase_offset_se_deg,
            'settle_z': row.settle_z, 'drift_chain_step': row.drift_chain_step,
            'drift_chain_var_nm2': row.drift_chain_var_nm2}


def slope_record(s: SlopeRow) -> dict:
    return {'body_config': s.body_config, 'wind_speed_mps': s.wind_speed_mps,
            'frequency_hz': s.frequency_hz, 'strouhal': s.strouhal, 'n_angles': s.n_angles,
            'slope_per_deg': s.slope_per_rad * PER_DEG, 'slope_se_per_deg': s.slope_se_per_rad * PER_DEG,
            'intercept': s.intercept, 'body_subtracted': s.body_subtracted,
            'qsbe_full_per_deg': s.qsbe_full_per_rad * PER_DEG,
            'qsbe_reduced_per_deg': s.qsbe_reduced_per_rad * PER_DEG, 'x_ac_chord': s.x_ac_chord,
            'x_ac_err_chord': s.x_ac_err_chord, 'cm_ac': s.cm_ac, 'cm_ac_se': s.cm_ac_se,
            'slope_eff_per_deg': s.slope_eff_per_rad * PER_DEG,
            'slope_eff_se_per_deg': s.slope_eff_se_per_rad * PER_DEG, 'a0_per_deg': s.a0_per_rad * PER_DEG,
            'deviation_se': s.deviation_se,
            'cn_slope_per_deg': float(s.extra.get('cn_slope_per_rad', math.nan)) * PER_DEG,
            'n_trials': int(s.extra.get('n_trials', 0)),
            'effective_wind': str(s.extra.get('effective_wind', 'rms')),
            'reduced_convention': str(s.extra.get('reduced_convention', 'small_angle')),
            'a0_weighting': str(s.extra.get('a0_weighting', 'mean')),
            **{k: float(s.extra.get(v, math.nan)) * PER_DEG for k, v in _PER_DEG_EXTRAS.items()},
            **{k: float(s.extra.get(k, math.nan)) for k in _PLAIN_EXTRAS}}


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


def _write_mat(path: Path, name: str, columns: tuple, records: list[dict]) -> Path:
    import numpy as np
    from scipy.io import savemat
    path.parent.mkdir(parents=True, exist_ok=True)
    struct = np.zeros((1, len(records)), dtype=[(c, object) for c in columns])
    for i, rec in enumerate(records):
        for c in columns:
            v = rec[c]
            struct[0, i][c] = v if isinstance(v, str) else np.array(v)
    savemat(path, {name: struct}, do_compression=True, oned_as='row')
    return path


def write_trials_mat(path: Union[str, Path], rows: Iterable[TrialRow]) -> Path:
    """trials.mat: struct array ``trials`` with the trials.csv columns as fields (valid rows)."""
    return _write_mat(Path(path), 'trials', TRIAL_COLUMNS, [trial_record(r) for r in rows if r.valid])


def write_slopes_mat(path: Union[str, Path], slopes: Iterable[SlopeRow]) -> Path:
    """slopes.mat: struct array ``slopes`` with the slopes.csv columns as fields."""
    return _write_mat(Path(path), 'slopes', SLOPE_COLUMNS, [slope_record(s) for s in slopes])


def read_csv(path: Union[str, Path]) -> list[dict]:
    """Read one of these CSVs back (strings; for tests and tools)."""
    with open(path, newline='', encoding='utf-8') as fh:
        return list(csv.DictReader(fh))


def write_table_csv(path: Union[str, Path], records: list[dict], columns: Optional[tuple] = None) -> Path:
    """A CSV of plain records (power_laws.csv, repeatability.csv, budget.csv)."""
    cols = columns or (tuple(records[0]) if records else ())
    return _write(Path(path), cols, records)
