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

Everything is indexed so that one more trial costs what the sets it touches hold, not what the
campaign holds (the paper's 14,112 trials are refitted live after every trial): valid rows sit
in buckets of (body_config, alpha / alpha_tol), so replicates are looked up among a few dozen
rows; every wings-on row caches its replicates, updated when a body-only row arrives or is
replaced; every set caches its body-subtracted rows. ``fit_changed`` refits only the sets a new
row touched, giving exactly the rows ``fit`` gives for them: the a0-free part of every group's
fit is cached, so a gliding trial (which moves a0 for its body config) re-finishes the other
groups' sets from the cache in O(1) each instead of refitting their rows.
"""
from __future__ import annotations

import bisect
import math
from collections import defaultdict
from dataclasses import dataclass, field, replace
from typing import Iterable, Optional

from flap_common.rig import Rig

from .records import SlopeRow, TrialRow, replicate_of

SUBTRACTED = ('cl', 'cd', 'cm_le', 'cn')
STDS = ('cl_std', 'cd_std', 'cm_le_std', 'cn_std')

SetKey = tuple[str, float, float]          # (body_config, nominal U rounded, f rounded)
Group = tuple[str, bool, float]            # (body_config, body_subtracted, f rounded)


def _nominal_u(row: TrialRow) -> float:
    return row.nominal_wind_speed_mps if math.isfinite(row.nominal_wind_speed_mps) else row.wind_speed_mps


def _set_key(row: TrialRow) -> SetKey:
    key = (row.body_config, round(_nominal_u(row), 6), round(row.frequency_hz, 6))
    rep = replicate_of(row.trial_id)
    return key if rep == 1 else (*key, rep)      # a -v2 replicate is a set of its own


@dataclass
class _Set:
    """One (body_config, U, f) set of valid wings-on rows and its cached subtraction."""

    members: list[int] = field(default_factory=list)     # row indices, sorted
    fit: list[TrialRow] = field(default_factory=list)     # rows it contributes to the fit
    left_out: list[TrialRow] = field(default_factory=list)
    note: str = ''
    subtracted: bool = False
    dirty: bool = True


@dataclass
class FitUpdate:
    """What ``fit_changed`` refitted: the new rows of the sets in ``covered`` (the full fit's rows
    for exactly those (body_config, body_subtracted, f) groups; a set of a covered group that is
    not in ``slopes`` no longer exists)."""

    slopes: list[SlopeRow]
    covered: set[Group]


class Campaign:
    """Rows in, body-subtracted rows and SlopeRows out."""

    def __init__(self, rig: Optional[Rig] = None, u_tol_mps: float = 0.05, u_tol_rel: float = 0.02,
                 f_tol_hz: float = 0.01, alpha_tol_rad: float = math.radians(0.05)) -> None:
        if not alpha_tol_rad > 0:
            raise ValueError('alpha_tol_rad must be > 0')
        self._rig = rig or Rig()
        self.u_tol_mps, self.u_tol_rel = u_tol_mps, u_tol_rel
        self.f_tol_hz, self.alpha_tol_rad = f_tol_hz, alpha_tol_rad
        self.rows: list[TrialRow] = []
        self._index: dict[tuple[str, str], int] = {}
        self._repeat_notes: list[str] = []
        # buckets (body_config, floor(alpha / tol)) -> {row index: row}, valid rows only
        self._bodies: dict[tuple, dict[int, TrialRow]] = defaultdict(dict)
        self._ons: dict[tuple, dict[int, TrialRow]] = defaultdict(dict)
        self._reps: dict[int, list[int]] = {}            # wings-on row index -> replicate indices
        self._sets: dict[SetKey, _Set] = {}
        self._set_of: dict[int, SetKey] = {}
        self._touched: set[Group] = set()                # groups to refit in fit_changed
        self._group_fits: dict[Group, list] = {}         # group -> its stability.SetFits (a0-free)

    @property
    def rig(self) -> Rig:
        return self._rig

    @rig.setter
    def rig(self, rig: Rig) -> None:
        """A different rig (geometry: St, QSBE factors) makes every cached fit stale."""
        if getattr(self, '_rig', None) != rig and hasattr(self, '_sets'):
            self._group_fits.clear()
            for key, s in self._sets.items():
                self._touched.add((key[0], s.subtracted, key[2]))
        self._rig = rig

    # ----- input --------------------------------------------------------------------------
    def add(self, row: TrialRow) -> None:
        """Add a row. A trial id seen before in the same sweep is a repeat (the sweep redoes a
        trial after a drift check or a suspender, or a later night records it again): the later
        window replaces the earlier one, unless the later one is invalid and the earlier valid.
        Either way ``notes`` says so."""
        key = (row.sweep_id, row.trial_id)
        idx = self._index.get(key)
        if idx is None:
            self._index[key] = len(self.rows)
            self.rows.append(row)
            self._insert(len(self.rows) - 1, row)
            return
        old = self.rows[idx]
        if row.valid or not old.valid:
            self._remove(idx, old)
            self.rows[idx] = row
            self._insert(idx, row)
            self._repeat_notes.append(f'trial {row.trial_id!r} was recorded again: the later window '
                                      'replaces the earlier one')
        else:
            self._repeat_notes.append(f'trial {row.trial_id!r} was recorded again but the repeat is '
                                      f'invalid ({row.message}); the earlier valid window is kept')

    def extend(self, rows: Iterable[TrialRow]) -> None:
        for row in rows:
            self.add(row)

    @property
    def notes(self) -> list[str]:
        """Repeats, then the sets with wings-on rows left out (in the order the sets appeared)."""
        self._refresh()
        return self._repeat_notes + [s.note for _, s in self._ordered_sets() if s.note]

    @property
    def valid_rows(self) -> list[TrialRow]:
        return [r for r in self.rows if r.valid]

    @property
    def invalid_rows(self) -> list[TrialRow]:
        return [r for r in self.rows if not r.valid]

    # ----- index --------------------------------------------------------------------------
    def _bucket(self, row: TrialRow) -> Optional[tuple]:
        if not math.isfinite(row.pitch_rad):
            return None                      # never matches anything
        return (row.body_config, math.floor(row.pitch_rad / self.alpha_tol_rad))

    def _near(self, table: dict, row: TrialRow) -> Iterable[tuple[int, TrialRow]]:
        b = self._bucket(row)
        if b is None:
            return
        for k in (b[1] - 1, b[1], b[1] + 1):
            yield from table.get((b[0], k), {}).items()

    def _insert(self, idx: int, row: TrialRow) -> None:
        if not row.valid or row.wind_off:    # wind-off trials have no coefficients: no set, no replicate
            return
        b = self._bucket(row)
        if row.wings_attached:
            if b is not None:
                self._ons[b][idx] = row
            self._reps[idx] = sorted(j for j, body in self._near(self._bodies, row)
                                     if self._matches(row, body))
            key = _set_key(row)
            s = self._sets.setdefault(key, _Set())
            bisect.insort(s.members, idx)
            self._set_of[idx] = key
            self._mark(key)
        else:
            if b is not None:
                self._bodies[b][idx] = row
            for i, on in self._near(self._ons, row):
                if self._matches(on, row):
                    bisect.insort(self._reps[i], idx)
                    self._mark(self._set_of[i])

    def _remove(self, idx: int, row: TrialRow) -> None:
        if not row.valid or row.wind_off:
            return
        b = self._bucket(row)
        if row.wings_attached:
            if b is not None:
                self._ons[b].pop(idx, None)
            self._reps.pop(idx, None)
            key = self._set_of.pop(idx)
            s = self._sets[key]
            s.members.remove(idx)
            self._mark(key)
            if not s.members:
                self._refresh_set(s)          # its groups are already marked; then forget it
                del self._sets[key]
        else:
            if b is not None:
                self._bodies[b].pop(idx, None)
            for i, on in self._near(self._ons, row):
                reps = self._reps[i]
                if idx in reps:
                    reps.remove(idx)
                    self._mark(self._set_of[i])

    def _mark(self, key: SetKey) -> None:
        s = self._sets[key]
        s.dirty = True
        self._touched.add((key[0], s.subtracted, key[2]))     # the group as it was fitted last

    # ----- body subtraction ---------------------------------------------------------------
    def _matches(self, on: TrialRow, body: TrialRow) -> bool:
        u1, u2 = _nominal_u(on), _nominal_u(body)
        return (body.body_config == on.body_config
                and replicate_of(on.trial_id) == replicate_of(body.trial_id)   # v2 minus v2, as the lab
                and abs(u1 - u2) <= max(self.u_tol_mps, self.u_tol_rel * abs(u1))
                and abs(on.frequency_hz - body.frequency_hz) <= max(self.f_tol_hz, 0.01 * on.frequency_hz)
                and abs(on.pitch_rad - body.pitch_rad) <= self.alpha_tol_rad)

    def replicates(self, row: TrialRow) -> list[TrialRow]:
        """Valid body-only rows matching a wings-on row (in the order they were added)."""
        return [self.rows[j] for j in sorted(j for j, body in self._near(self._bodies, row)
                                             if self._matches(row, body))]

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
        # the body's drift chain is its own (another rig block): its walk adds, at about the same
        # steps (both blocks sweep the angles in the same order)
        vals['drift_chain_var_nm2'] = on.drift_chain_var_nm2 + sum(b.drift_chain_var_nm2 for b in bodies) / n / n
        return replace(on, body_subtracted=True, message=msg, **vals)

    def _refresh_set(self, s: _Set) -> None:
        members = [self.rows[i] for i in s.members]
        reps = [[self.rows[j] for j in self._reps[i]] for i in s.members]
        key = _set_key(members[0]) if members else None
        s.note, s.left_out = '', []
        if not any(reps):
            s.fit, s.subtracted = members, False          # no replicate at all: the set stays raw
        else:
            s.fit = [self.subtract(r, b) for r, b in zip(members, reps) if b]
            s.subtracted = True
            missing = [r for r, b in zip(members, reps) if not b]
            if missing:
                s.left_out = missing
                s.note = (f'set {key[0]} U={key[1]:g} m/s f={key[2]:g} Hz: no valid body replicate '
                          f'for {", ".join(r.trial_id for r in missing)}; left out of the '
                          'body-subtracted fit (reported unsubtracted in trials.csv)')
        if key is not None:
            self._touched.add((key[0], s.subtracted, key[2]))  # the group as it is fitted now
        s.dirty = False

    def _refresh(self) -> None:
        for s in self._sets.values():
            if s.dirty:
                self._refresh_set(s)

    def _ordered_sets(self) -> list[tuple[SetKey, _Set]]:
        """Sets in the order of their first valid wings-on row (the order rows arrived)."""
        return sorted(self._sets.items(), key=lambda kv: kv[1].members[0])

    def _split(self) -> tuple[list[TrialRow], list[TrialRow]]:
        """(rows to fit, wings-on rows left out of the fit) after body subtraction."""
        self._refresh()
        fit: list[TrialRow] = []
        left_out: list[TrialRow] = []
        for _, s in self._ordered_sets():
            fit.extend(s.fit)
            left_out.extend(s.left_out)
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

    # ----- fits ---------------------------------------------------------------------------
    def fit(self, se_target: Optional[float] = None) -> list[SlopeRow]:
        from . import stability
        return stability.fit_sets(self.wings_rows(), self.rig, se_target=se_target)

    def fit_changed(self, se_target: Optional[float] = None) -> FitUpdate:
        """Refit only the groups touched since the last call; the rows equal ``fit``'s for them.

        A set is fitted within its (body_config, body_subtracted, f) group (sets with a NaN
        nominal U are clustered on measured U within it). Each group's a0-free fits
        (``stability.SetFit``) are cached and recomputed only when the group's rows changed; a
        changed gliding group moves a0, which touches every group of its (body_config,
        body_subtracted), but those are only re-finished from the cache with the new a0
        (``stability.slope_row``: O(1) per set, the same arithmetic as ``fit``, bit-identical).
        """
        from . import stability
        stability.check_options(se_target)
        self._refresh()
        touched, self._touched = self._touched, set()
        if not touched:
            return FitUpdate([], set())
        by_group: dict[Group, list[TrialRow]] = defaultdict(list)
        for key, s in self._ordered_sets():
            group = (key[0], s.subtracted, key[2])
            if group in touched:
                by_group[group].extend(s.fit)
        for group in touched:
            rows = by_group.get(group)
            if rows:
                self._group_fits[group] = [stability.fit_set(k, m, self.rig)
                                           for k, m in stability.group_sets(rows).items()]
            else:
                self._group_fits.pop(group, None)
        a0_moved = {(c, sub) for c, sub, f in touched if f == 0}
        covered = set(touched) | {g for g in self._group_fits if g[:2] in a0_moved}
        lookups: dict[tuple[str, bool], object] = {}
        out: list[SlopeRow] = []
        for group in covered:
            fits = self._group_fits.get(group, [])
            if not fits:
                continue
            a0_of = lookups.get(group[:2])
            if a0_of is None:
                a0_of = lookups[group[:2]] = stability.a0_lookup(self._group_fits.get((*group[:2], 0.0), []))
            out.extend(stability.slope_row(sf, a0_of(*sf.key[:3]), se_target) for sf in fits)
        out.sort(key=lambda r: (r.body_config, r.body_subtracted, r.wind_speed_mps, r.frequency_hz))
        return FitUpdate(out, covered)


def power_fits(slopes: Iterable[SlopeRow], notes: Optional[list] = None) -> dict:
    """{(body_config, body_subtracted): PowerLawFit of slope = a St^b + c} over the flapping sets,
    fitted exactly as flap-analyze fits them by default (``fits.power_fits``: unweighted, the lab's
    power2), so the live node's law and summary.md's agree. Groups with fewer than 4 flapping sets
    are skipped (with a note)."""
    from .fits import power_fits as offline_power_fits
    return offline_power_fits(slopes, weighted=False, notes=notes)
