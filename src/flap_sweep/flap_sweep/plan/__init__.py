"""Sweep plans: the model (model.py), the YAML grammar (grammar.py, matrix.py) and the
incremental duration estimate (estimate.py)."""
from .grammar import load_plan, parse_plan, parse_plan_text, read_plan_text
from .model import (DEFAULT_ORDER, DRIFT_CORRECTIONS, DRIFT_OFFSETS, DRIFT_POLICIES, DUPLICATE_ANGLES,
                    LOOPS, MAX_ABS_PITCH_DEG, MAX_FREQUENCY_HZ, MAX_WIND_SPEED_MPS, TARE_WHEN,
                    DriftPolicy, Estimate, Exclusion, Plan, PlanError, Settle, Suspenders, TarePolicy)

__all__ = ['load_plan', 'parse_plan', 'parse_plan_text', 'read_plan_text', 'DEFAULT_ORDER', 'DRIFT_CORRECTIONS',
           'DRIFT_OFFSETS', 'DRIFT_POLICIES', 'DUPLICATE_ANGLES', 'LOOPS', 'MAX_ABS_PITCH_DEG',
           'MAX_FREQUENCY_HZ', 'MAX_WIND_SPEED_MPS', 'TARE_WHEN', 'DriftPolicy', 'Estimate',
           'Exclusion', 'Plan', 'PlanError', 'Settle', 'Suspenders', 'TarePolicy']
