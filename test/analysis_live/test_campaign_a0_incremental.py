"""The live campaign's cached, a0-re-finished table is bit-identical to a fit from scratch.

Trials of a small plan (3 configs x wings on/off x 2 U x 4 f incl. gliding x 5 angles, some
repeated, some invalid) arrive in random order. After every trial the incremental table
(``Campaign.fit_changed`` applied as the live node applies it) is compared with
``stability.fit_sets`` run from scratch on a *fresh* Campaign holding the same rows, at several
points and at the end: the repr of every SlopeRow must be equal (repr is exact for floats, so
this is bit-identity, NaN included). Gliding trials move a0, which the campaign applies to its
cached set fits without refitting them; a wrong cache (a stale a0, a stale group, a missed
rig change) shows as a differing qsbe/a0/deviation field here.
"""
import math
import random
from dataclasses import replace

import pytest

from flap_analysis import stability
from flap_analysis.campaign import Campaign
from flap_analysis.live_analysis import LiveAnalysis, set_key
from flap_analysis.records import TrialRow
from flap_common.rig import Rig


def plan_rows(seed: int) -> list[TrialRow]:
    rnd = random.Random(seed)
    rows = []
    for config in ('half', 'full', 'tail'):
        for wings in (True, False):
            for u in (3.0, 5.0):
                for f in (0.0, 2.0, 3.0, 4.0):
                    for a in (-8, -4, 0, 4, 8):
                        alpha = math.radians(a)
                        gain = -0.3 * (1 + 0.1 * f) if wings else -0.02 * rnd.uniform(0.5, 1.5)
                        rows.append(TrialRow(
                            trial_id=f'{config}-{int(wings)}-{u:g}-{f:g}-{a}', sweep_id='s',
                            body_config=config, wings_attached=wings,
                            wind_speed_mps=u * (1 + 1e-3 * rnd.gauss(0, 1)), air_density_kgpm3=1.2,
                            frequency_hz=f, pitch_rad=alpha, strouhal=f * 0.257 / u,
                            n_wingbeats_used=10, cl=5 * alpha + rnd.gauss(0, 0.01), cd=0.1,
                            cm_le=gain * alpha + rnd.gauss(0, 0.003),
                            cn=5.1 * alpha + rnd.gauss(0, 0.01), cl_std=0.01, cd_std=0.01,
                            cm_le_std=0.002, nominal_wind_speed_mps=u, start_ns=len(rows)))
    # repeats (a later window replaces the earlier), invalid repeats (kept out), invalid trials
    extra = []
    for r in rnd.sample(rows, 25):
        extra.append(replace(r, cm_le=r.cm_le + rnd.gauss(0, 0.01), start_ns=10_000 + len(extra)))
    for r in rnd.sample(rows, 10):
        extra.append(replace(r, valid=False, message='bad', start_ns=20_000 + len(extra)))
    return rows + extra


def scratch(rows: list[TrialRow], rig: Rig) -> dict:
    c = Campaign(rig)
    c.extend(rows)
    return {set_key(s): repr(s) for s in stability.fit_sets(c.wings_rows(), rig, se_target=0.01)}


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_random_order_with_gliding_trials_equals_a_fit_from_scratch(seed):
    rows = plan_rows(seed)
    rnd = random.Random(100 + seed)
    rnd.shuffle(rows)
    live = LiveAnalysis(se_target_per_rad=0.01)
    gliding_seen = 0
    checks = set(rnd.sample(range(len(rows)), 12)) | {len(rows) - 1}
    for k, row in enumerate(rows):
        live.add_rows([row])
        gliding_seen += row.frequency_hz == 0      # wings-on gliding and their body-only replicates
        if k in checks:
            got = {key: repr(s) for key, s in live.current.items()}
            assert got == scratch(rows[:k + 1], live.campaign.rig), f'after {k + 1} trials'
    assert gliding_seen >= 60
    # the table is non-trivial: a0 is set and used (subtracted sets, finite predictions)
    final = list(live.current.values())
    assert len(final) == 24 and all(s.body_subtracted for s in final)     # 3 configs x 2 U x 4 f
    assert all(math.isfinite(s.a0_per_rad) and math.isfinite(s.qsbe_full_per_rad) for s in final)


def test_a_gliding_trial_re_finishes_the_other_groups_without_refitting_them(monkeypatch):
    rows = [r for r in plan_rows(4) if r.valid and r.start_ns < 10_000]
    c = Campaign()
    glide = [r for r in rows if r.wings_attached and r.frequency_hz == 0 and r.body_config == 'half'
             and r.pitch_rad == math.radians(4)]   # (a point at the mean angle would not move the slope)
    c.extend(r for r in rows if r is not glide[0])
    c.fit_changed()
    a0_before = {s.frequency_hz: s.a0_per_rad for s in c.fit() if s.body_config == 'half' and s.body_subtracted}
    fitted = []
    real = stability.fit_set
    monkeypatch.setattr(stability, 'fit_set', lambda key, m, rig, **kw: fitted.append(key) or real(key, m, rig, **kw))
    c.add(glide[0])
    upd = c.fit_changed()
    # only the gliding sets were refitted, but every set of 'half' (subtracted) came back
    assert fitted and all(k[0] == 'half' and k[3] == 0 for k in fitted)
    half = [s for s in upd.slopes if s.body_config == 'half' and s.body_subtracted]
    assert {s.frequency_hz for s in half} == {0.0, 2.0, 3.0, 4.0} and len(half) == 8
    assert all(s.a0_per_rad != a0_before[s.frequency_hz] for s in half)
    monkeypatch.undo()
    assert {repr(s) for s in half} == {repr(s) for s in c.fit() if s.body_config == 'half' and s.body_subtracted}


def test_a_new_rig_refits_every_set():
    rows = [r for r in plan_rows(5) if r.start_ns < 10_000]
    live = LiveAnalysis(se_target_per_rad=0.01)
    live.add_rows(rows)
    rig = replace(live.campaign.rig, amplitude_rad=live.campaign.rig.amplitude_rad * 0.9)
    live.campaign.rig = rig
    changed, _ = live.add_rows([])
    flapping = [k for k, s in live.current.items() if s.frequency_hz > 0]
    assert {set_key(s) for s in changed} >= set(flapping) and flapping  # every flapping prediction moved
    assert {k: repr(s) for k, s in live.current.items()} == scratch(rows, rig)
