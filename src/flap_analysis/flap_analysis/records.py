"""Result records shared by the reduction, the stability fits, the CSV writers and the live node.

All angles in radians and slopes per radian inside; CSV writers convert to degrees where the
column name says ``_deg``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

_REPLICATE = re.compile(r'-v(\d+)$')


def replicate_of(trial_id: str) -> int:
    """The replicate number of a trial: 2 for the lab's "2 Hz v2" runs (a frequency a plan lists
    twice, ``duplicate_frequencies: repeat``; the sweep's trial ids end in ``-v2``), else 1.
    Replicates stay out of the stability sets (as the lab's freqs(1:end-2)) and are compared
    with the first run instead (repeatability.py)."""
    m = _REPLICATE.search(trial_id)
    return int(m.group(1)) if m else 1


@dataclass(frozen=True)
class TrialRow:
    """One cycle-averaged trial (after body subtraction when ``body_subtracted``)."""

    trial_id: str
    sweep_id: str
    body_config: str
    wings_attached: bool
    wind_speed_mps: float        # mean measured U over the window
    air_density_kgpm3: float
    frequency_hz: float          # nominal (spec) frequency
    pitch_rad: float             # nominal (spec) angle of attack
    strouhal: float              # St = 2 R sin(theta_m) f / U
    n_wingbeats_used: int        # 0 for gliding
    cl: float
    cd: float
    cm_le: float                 # pitch moment coefficient about the leading edge
    cn: float                    # normal force coefficient N / (q S) = Fz / (q S)
    cl_std: float = math.nan     # std across wingbeats (gliding: std of the window split in 1 s blocks)
    cd_std: float = math.nan
    cm_le_std: float = math.nan
    body_subtracted: bool = False
    valid: bool = True
    message: str = ''            # why a trial is invalid or flagged (e.g. 'drift', 'short')
    start_ns: int = 0            # window START stamp (ordering, provenance)
    source: str = ''             # where the trial came from (bag path), for messages
    nominal_wind_speed_mps: float = math.nan  # spec U; stability sets group on it (NaN: cluster measured U)
    wind_speed_note: str = ''    # 'wind speed not measured' when the tunnel reported its setpoint
    drift_corrected: bool = False   # linear drift correction applied (drift_correction.py)
    # mean wrench in body axes (after the sensor mounting rotation) [N, N m]; wind-off trials carry only this
    fx_n: float = math.nan
    fy_n: float = math.nan
    fz_n: float = math.nan
    tx_nm: float = math.nan
    ty_nm: float = math.nan
    tz_nm: float = math.nan
    wind_off: bool = False                    # U = 0 by the spec: coefficients undefined, mean wrench only
    wind_off_subtracted: bool = False         # the matching wind-off trial's mean wrench was subtracted
    # hardware trigger (issue 21): its rising / falling edge minus the START / END event [s]
    # (NaN: no trigger recorded); the window was placed from the edges
    trigger_offset_s: float = math.nan
    trigger_end_offset_s: float = math.nan
    wind_speed_source: str = ''  # /tunnel/state wind_speed_source of the window (pitot, operator, sim, setpoint, operator_setpoint)
    cn_std: float = math.nan     # std of C_N across wingbeats (as cm_le_std): SE(C_M_AC) through eq. 13
    n_std: int = 0               # how many wingbeats (gliding: 1 s blocks) the stds are over
    # wind-off flapping trials with wings: where the true top of stroke is after the reported one
    # (phase_calibration.py, fourbar kinematics) [deg]; moving between trials = lost steps
    phase_offset_deg: float = math.nan
    phase_offset_se_deg: float = math.nan
    # issue 27: first wingbeats vs the rest of the window, in SE units (settle_check.py)
    settle_z: float = math.nan
    # --drift-chain: pitch moves the chain crossed before this trial, and the variance of one
    # step of its random walk in the pitch moment [N^2 m^2] (drift_chain.chain_slope_variance)
    drift_chain_step: int = -1
    drift_chain_var_nm2: float = math.nan
    provenance: dict = field(default_factory=dict, compare=False)   # where the data came from (provenance.py)


@dataclass(frozen=True)
class SlopeRow:
    """Stability slope of one (body_config, U, f) set."""

    body_config: str
    wind_speed_mps: float        # nominal U of the set
    frequency_hz: float
    strouhal: float
    n_angles: int
    slope_per_rad: float         # d C_M_LE / d alpha
    slope_se_per_rad: float
    intercept: float             # C_M_LE at alpha = 0
    body_subtracted: bool
    qsbe_full_per_rad: float = math.nan     # a0 * factor_full(St), a0 from the gliding sets
    qsbe_reduced_per_rad: float = math.nan  # a0 * factor_reduced(St)
    x_ac_chord: float = math.nan            # aerodynamic centre aft of the LE, in chords
    x_ac_err_chord: float = math.nan        # the paper's error measure for x_ac
    cm_ac: float = math.nan                 # C_M about the AC (mean over the set's angles)
    cm_ac_se: float = math.nan
    slope_eff_per_rad: float = math.nan     # slope re-normalised by the mean effective wind
    slope_eff_se_per_rad: float = math.nan
    a0_per_rad: float = math.nan            # gliding slope used for the QSBE predictions
    deviation_se: float = math.nan          # (slope - qsbe_full) / slope_se
    se_target_met: bool = False             # slope SE at or below the early-stop target
    extra: dict = field(default_factory=dict, compare=False)
