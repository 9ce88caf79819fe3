"""What a protocol costs and what it buys: tunnel time by kind of step, and the standard error
each set's stability slope can be expected to have under a stated noise model (issue 27).

Time: every step of the run order (flap_sweep.steps) is costed as the sweep's own estimate
costs it and filed under one kind: recording, fan ramps (SetWind), pitch moves (SetPitch),
wingbeat ramps (SetWingbeat), tares, wind-on offsets, rig changes (wings on/off, body) and the
settles (by what they wait for).

Precision: a set's slope dC_M/dalpha is fitted by ordinary least squares over its angles, as
flap-analyze does by default. Each trial's cycle-averaged C_M carries a variance

    var(C_M) = (sigma_cycle^2 / n_wingbeats + sigma_offset^2) / (q S c)^2      (flapping)
    var(C_M) = (sigma_glide^2 * tau_glide / T + sigma_offset^2) / (q S c)^2    (gliding, T s)

with sigma_cycle the wingbeat-to-wingbeat scatter of the cycle-averaged pitch moment (cycles
taken as independent), sigma_glide the scatter of the moment with correlation time tau_glide,
and sigma_offset what a tare or offset leaves (drift, a tare's own noise), all in N m about
the leading edge. The OLS slope's variance is sum (a_i - a_bar)^2 var_i / (sum (a_i - a_bar)^2)^2.
The defaults are stated assumptions, not measurements: give the rig's own with the options of
``flap-plan --compare``. Wind-off sets (q = 0) have no coefficients and no slope SE.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional, Sequence

from flap_sweep import steps as st
from flap_sweep.plan.model import Plan

AIR_DENSITY_KGPM3 = 1.2          # for q in the noise model only (the analysis uses TunnelState)

KINDS = ('recording', 'fan ramps', 'pitch moves', 'wingbeat ramps', 'tares', 'offsets',
         'rig changes', 'settles', 'other')
_KIND_OF_STEP = {st.Record: 'recording', st.SetWind: 'fan ramps', st.SetPitch: 'pitch moves',
                 st.SetWingbeat: 'wingbeat ramps', st.Tare: 'tares', st.Offsets: 'offsets',
                 st.SetRig: 'rig changes', st.Settle: 'settles'}


@dataclass(frozen=True)
class NoiseModel:
    """The scatter a slope's SE is computed from [N m about the leading edge]; see module doc."""
    sigma_cycle_nm: float = 2.0e-3     # cycle-averaged pitch moment, wingbeat to wingbeat
    sigma_glide_nm: float = 1.0e-3     # gliding moment samples, correlation time tau_glide_s
    tau_glide_s: float = 0.05
    sigma_offset_nm: float = 5.0e-4    # left by a tare / offset (drift, its own noise)
    rho_cycle: float = 0.0             # lag-1 correlation of consecutive wingbeats (stopping rules)

    def describe(self) -> str:
        return (f'sigma_cycle {self.sigma_cycle_nm:g} N m per wingbeat, sigma_glide '
                f'{self.sigma_glide_nm:g} N m over {self.tau_glide_s:g} s, sigma_offset '
                f'{self.sigma_offset_nm:g} N m per trial (assumed; OLS slope over each set\'s angles)')


def _stop_rule(plan: Plan, spec):
    """The plan's stopping rule for ``spec`` as a flap_analysis.stopping.StopRule and its
    target in N m (None: the window runs its planned count)."""
    rule = plan.stop_rule_for(spec)
    if rule is None or spec.n_wingbeats <= rule.min_wingbeats:
        return None
    from flap_analysis.stopping import StopRule
    if spec.wind_off:
        target = rule.se_moment_nm
    else:
        q = 0.5 * AIR_DENSITY_KGPM3 * spec.wind_speed_mps ** 2
        rig = plan.rig_or_default
        target = rule.se_cm * q * rig.wing_area_m2 * rig.chord_m if rule.se_cm is not None else rule.se_moment_nm
    if target is None:
        return None
    return StopRule(se_target=target, min_wingbeats=rule.min_wingbeats, max_wingbeats=rule.max_wingbeats)


def stop_rule_notes(plan: Plan, trials: Sequence) -> list[str]:
    """What a plan's stopping rules will not do as written: flapping trials whose count is not
    above their rule's min_wingbeats (no early stop: they run their count) and trials whose
    count is below their rule's max_wingbeats (the count is the latest stop)."""
    never: dict[float, tuple[int, int, int]] = {}
    capped: dict[float, tuple[int, int, int]] = {}
    for spec in trials:
        rule = plan.stop_rule_for(spec)
        if rule is None:
            continue
        n = int(spec.n_wingbeats)
        into = never if n <= rule.min_wingbeats else capped if n < rule.max_wingbeats else None
        if into is not None:
            k, _, _ = into.get(spec.frequency_hz, (0, n, 0))
            into[spec.frequency_hz] = (k + 1, n, rule.min_wingbeats if into is never else rule.max_wingbeats)
    notes = []
    if never:
        notes.append(f'{sum(k for k, _, _ in never.values())} flapping trials ask for no more wingbeats than '
                     'their stopping rule\'s min_wingbeats, so the rule never stops them early ('
                     + ', '.join(f'{f:g} Hz: {n} <= {m}' for f, (_, n, m) in sorted(never.items())) + ')')
    if capped:
        notes.append(f'{sum(k for k, _, _ in capped.values())} flapping trials ask for fewer wingbeats than '
                     'their stopping rule\'s max_wingbeats; they stop at their count at the latest ('
                     + ', '.join(f'{f:g} Hz: {n} < {m}' for f, (_, n, m) in sorted(capped.items())) + ')')
    return notes


def expected_wingbeats(plan: Plan, spec, noise: NoiseModel) -> float:
    """Wingbeats the window of ``spec`` is expected to average under the plan's stopping rule
    and ``noise`` (its planned count without a rule)."""
    rule = _stop_rule(plan, spec)
    if rule is None:
        return float(spec.n_wingbeats)
    from flap_analysis.stopping import expected_wingbeats as expected
    return expected(noise.sigma_cycle_nm, noise.rho_cycle, rule, spec.n_wingbeats)


def record_time_s(plan: Plan, spec, noise: Optional[NoiseModel]) -> float:
    """Expected window length of ``spec`` [s], stopping rule included when ``noise`` is given."""
    if noise is None or spec.gliding or not plan.stop:
        return st.record_time_s(spec)
    n = int(round(expected_wingbeats(plan, spec, noise)))
    return st.record_time_s(replace(spec, n_wingbeats=n))    # the sweep's own window rule


def time_by_kind(plan: Plan, trials: Sequence, rig: st.RigState = st.UNKNOWN,
                 noise: Optional[NoiseModel] = None) -> dict:
    """Seconds of the run order by kind of step (KINDS), settles also by what they wait for
    (``settle:<what>``), plus ``total``; the final steps (fan off) are included. With ``noise``
    the windows of a plan with stopping rules last their expected length under it."""
    out = {k: 0.0 for k in KINDS}

    def add(steps: Sequence, rig: st.RigState) -> st.RigState:
        for step in steps:
            t = st.step_time_s(plan, step, rig)
            if isinstance(step, st.Record) and noise is not None and plan.stop:
                t = plan.estimate.overhead_s + record_time_s(plan, step.spec, noise)
            out[_KIND_OF_STEP.get(type(step), 'other')] += t
            if isinstance(step, st.Settle):
                key = f'settle:{step.what}'
                out[key] = out.get(key, 0.0) + t
            rig = st.apply(rig, step, plan=plan)
        return rig

    for spec in trials:
        steps, after = st.trial_steps(plan, spec, rig)
        add(steps, rig)
        rig = after
    add(st.final_steps(plan, rig), rig)
    out['total'] = sum(out[k] for k in KINDS)
    return out


def trial_cm_variance(plan: Plan, spec, noise: NoiseModel) -> float:
    """Expected variance of one trial's cycle-averaged C_M_LE (nan with the wind off)."""
    if spec.wind_off:
        return math.nan
    rig = plan.rig_or_default
    q = 0.5 * AIR_DENSITY_KGPM3 * spec.wind_speed_mps ** 2
    scale = q * rig.wing_area_m2 * rig.chord_m
    if spec.gliding:
        var_m = noise.sigma_glide_nm ** 2 * noise.tau_glide_s / max(spec.duration_s, noise.tau_glide_s)
    else:
        from flap_analysis.stopping import ar1_mean_variance_factor
        n = max(int(round(expected_wingbeats(plan, spec, noise))), 1)
        var_m = noise.sigma_cycle_nm ** 2 * ar1_mean_variance_factor(noise.rho_cycle, n) / n
    return (var_m + noise.sigma_offset_nm ** 2) / scale ** 2


def slope_se_by_set(plan: Plan, trials: Sequence, noise: NoiseModel) -> dict:
    """set_key -> expected SE of the set's OLS slope dC_M/dalpha [1/deg] (nan: wind off or
    fewer than two distinct angles)."""
    groups: dict = {}
    for spec in trials:
        groups.setdefault(spec.set_key(), []).append(spec)
    out = {}
    for key, specs in groups.items():
        alpha = [math.degrees(s.pitch_rad) for s in specs]
        var = [trial_cm_variance(plan, s, noise) for s in specs]
        mean = sum(alpha) / len(alpha)
        sxx = sum((a - mean) ** 2 for a in alpha)
        if sxx <= 0 or any(math.isnan(v) for v in var):
            out[key] = math.nan
            continue
        out[key] = math.sqrt(sum((a - mean) ** 2 * v for a, v in zip(alpha, var)) / sxx ** 2)
    return out
