"""Campaign: collect TrialRows, subtract the body-only replicates, fit the stability sets.

Body subtraction subtracts the replicate's *coefficients* (each normalised by its own trial's q).
Cycle-averaged, the inertial content (gearbox vibration, shoulder motion) averages out over whole
wingbeats, so what remains of the body is aerodynamic and scales with q: subtracting coefficients
is subtracting the replicate's force rescaled to the wings-on dynamic pressure, which corrects for
U or rho drifting between the two runs. With equal q it equals subtracting the dimensional means.
Stds combine in quadrature (independent runs). When several replicates match, their mean is used.

A wings-on trial matches a body-only replicate with the same body_config and nominal U, f and
alpha within tolerances. In a (body_config, U, f) set where only some wings-on trials have a
replicate, those without one are left out of the fit (``notes`` names them); a set without any
replicate is fitted raw (body_subtracted false), as the paper's "no body subtraction" data.
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import replace
from typing import Iterable, Optional

from flap_common.rig import Rig

from .records import SlopeRow, TrialRow

SUBTRACTED = ('cl', 'cd', 'cm_le', 'cn')
STDS = ('cl_std', 'cd_std', 'cm_le_std')


def _nominal_u(row: TrialRow) -> float:
    return row.nominal_wind_speed_mps if math.isfinite(row.nominal_wind_speed_mps) else row.wind_speed_mps


class Campaign:
    """Rows in, body-subtracted rows and SlopeRows out."""

    def __init__(self, rig: Optional[Rig] = None, u_tol_mps: float = 0.05, u_tol_rel: float = 0.02,
                 f_tol_hz: float = 0.01, alpha_tol_rad: float = math.radians(0.05)) -> None:
        self.rig = rig or Rig()
        self.u_tol_mps, self.u_tol_rel = u_tol_mps, u_tol_rel
        self.f_tol_hz, self.alpha_tol_rad = f_tol_hz, alpha_tol_rad
        self.rows: list[TrialRow] = []
        self._index: dict[tuple[str, str], int] = {}
        self.notes: list[str] = []

    def add(self, row: TrialRow) -> None:
        """Add a row. A trial id seen before in the same sweep is a repeat (the sweep redoes a
        trial after a drift check or a suspender): the later window replaces the earlier one,
        unless the later one is invalid and the earlier valid. Either way ``notes`` says so."""
        key = (row.sweep_id, row.trial_id)
        idx = self._index.get(key)
        if idx is None:
            self._index[key] = len(self.rows)
            self.rows.append(row)
            return
        old = self.rows[idx]
        if row.valid or not old.valid:
            self.rows[idx] = row
            self.notes.append(f'trial {row.trial_id!r} was recorded again: the later window replaces '
                              'the earlier one')
        else:
            self.notes.append(f'trial {row.trial_id!r} was recorded again but the repeat is invalid '
                              f'({row.message}); the earlier valid window is kept')

    def extend(self, rows: Iterable[TrialRow]) -> None:
        for row in rows:
            self.add(row)

    @property
    def valid_rows(self) -> list[TrialRow]:
        return [r for r in self.rows if r.valid]

    @property
    def invalid_rows(self) -> list[TrialRow]:
        return [r for r in self.rows if not r.valid]

    def _matches(self, on: TrialRow, body: TrialRow) -> bool:
        u1, u2 = _nominal_u(on), _nominal_u(body)
        return (body.body_config == on.body_config
                and abs(u1 - u2) <= max(self.u_tol_mps, self.u_tol_rel * abs(u1))
                and abs(on.frequency_hz - body.frequency_hz) <= max(self.f_tol_hz, 0.01 * on.frequency_hz)
                and abs(on.pitch_rad - body.pitch_rad) <= self.alpha_tol_rad)

    def replicates(self, row: TrialRow) -> list[TrialRow]:
        """Valid body-only rows matching a wings-on row."""
        return [b for b in self.valid_rows if not b.wings_attached and self._matches(row, b)]

    @staticmethod
    def subtract(on: TrialRow, bodies: list[TrialRow]) -> TrialRow:
        """``on`` minus the mean of ``bodies`` (coefficients; stds in quadrature)."""
        n = len(bodies)
        vals = {k: getattr(on, k) - sum(getattr(b, k) for b in bodies) / n for k in SUBTRACTED}
        for k in STDS:
            body_var = sum(getattr(b, k) ** 2 for b in bodies) / n / n
            vals[k] = math.sqrt(getattr(on, k) ** 2 + body_var)
        ids = ','.join(b.trial_id for b in bodies)
        msg = '; '.join(x for x in (on.message, f'body replicate {ids} subtracted') if x)
        return replace(on, body_subtracted=True, message=msg, **vals)

    def _split(self) -> tuple[list[TrialRow], list[TrialRow]]:
        """(rows to fit, wings-on rows left out of the fit) after body subtraction."""
        sets: dict[tuple, list[TrialRow]] = defaultdict(list)
        for r in self.valid_rows:
            if r.wings_attached and not r.wind_off:   # wind-off trials have no coefficients
                sets[(r.body_config, round(_nominal_u(r), 6), round(r.frequency_hz, 6))].append(r)
        fit: list[TrialRow] = []
        left_out: list[TrialRow] = []
        self.notes = [n for n in self.notes if not n.startswith('set ')]
        for key, members in sets.items():
            reps = [self.replicates(r) for r in members]
            if not any(reps):
                fit.extend(members)                 # no replicate at all: the set stays raw
                continue
            missing = [r for r, b in zip(members, reps) if not b]
            fit.extend(self.subtract(r, b) for r, b in zip(members, reps) if b)
            if missing:
                left_out.extend(missing)
                self.notes.append(f'set {key[0]} U={key[1]:g} m/s f={key[2]:g} Hz: no valid body replicate '
                                  f'for {", ".join(r.trial_id for r in missing)}; left out of the '
                                  'body-subtracted fit (reported unsubtracted in trials.csv)')
        return fit, left_out

    def wings_rows(self) -> list[TrialRow]:
        """Valid wings-on rows to fit: body-subtracted where the set has replicates.

        In a set where some trials have a replicate and others not, the ones without are left
        out of the fit (a mixed set would mean nothing); a set with no replicate at all stays raw.
        """
        return self._split()[0]

    def all_rows(self) -> list[TrialRow]:
        """Every row for trials.csv: wings-on rows as fitted, the rest as measured."""
        fitted = {(r.sweep_id, r.trial_id, r.start_ns): r for r in self.wings_rows()}
        return [fitted.get((r.sweep_id, r.trial_id, r.start_ns), r) for r in self.rows]

    def fit(self, se_target: Optional[float] = None) -> list[SlopeRow]:
        from . import stability
        return stability.fit_sets(self.wings_rows(), self.rig, se_target=se_target)


def power_fits(slopes: Iterable[SlopeRow], notes: Optional[list] = None) -> dict:
    """{(body_config, body_subtracted): PowerLawFit of slope = a St^b + c} over the flapping sets.

    SE-weighted when every SE is finite; groups with fewer than 4 flapping sets are skipped
    (with a note).
    """
    from . import stability
    groups: dict[tuple, list[SlopeRow]] = defaultdict(list)
    for s in slopes:
        if s.frequency_hz > 0 and math.isfinite(s.slope_per_rad) and math.isfinite(s.strouhal):
            groups[(s.body_config, s.body_subtracted)].append(s)
    out = {}
    for key, ss in groups.items():
        ses = [s.slope_se_per_rad for s in ss]
        sigma = ses if all(math.isfinite(x) and x > 0 for x in ses) else None
        try:
            out[key] = stability.power_law_fit([s.strouhal for s in ss], [s.slope_per_rad for s in ss],
                                               sigma=sigma)
        except (ValueError, RuntimeError) as exc:
            if notes is not None:
                notes.append(f'power-law fit for {key[0]} skipped: {exc}')
    return out
