"""The indexed Campaign equals a brute-force one, and fit_changed equals a full refit, row by row.

The reference below is the plain O(n^2) definition: every valid body-only row is compared with
every wings-on row, the sets are rebuilt from scratch, and everything is fitted at once.
"""
import math
import random
from collections import defaultdict
from dataclasses import replace

from flap_analysis import stability
from flap_analysis.campaign import Campaign
from flap_analysis.live_analysis import LiveAnalysis, set_key
from flap_analysis.records import TrialRow


def brute_wings_rows(c: Campaign) -> list[TrialRow]:
    valid = [r for r in c.rows if r.valid]
    sets = defaultdict(list)
    for r in valid:
        if r.wings_attached:
            u = r.nominal_wind_speed_mps if math.isfinite(r.nominal_wind_speed_mps) else r.wind_speed_mps
            sets[(r.body_config, round(u, 6), round(r.frequency_hz, 6))].append(r)
    out = []
    for members in sets.values():
        reps = [[b for b in valid if not b.wings_attached and c._matches(r, b)] for r in members]
        if not any(reps):
            out.extend(members)
        else:
            out.extend(Campaign.subtract(r, b) for r, b in zip(members, reps) if b)
    return out


def random_rows(seed: int, n: int) -> list[TrialRow]:
    rnd = random.Random(seed)
    rows = []
    for k in range(n):
        wings = rnd.random() < 0.6
        f = rnd.choice([0.0, 0.0, 1.0, 2.0, 2.005])
        nominal = rnd.choice([3.0, 4.0, 4.01, math.nan])
        u = (nominal if math.isfinite(nominal) else rnd.choice([3.0, 4.0])) * (1 + 0.003 * rnd.random())
        alpha = math.radians(rnd.choice([-8, -4, 0, 4, 8, 8.03]))
        tid = f'{"w" if wings else "b"}{rnd.randrange(n // 2)}'    # ids repeat: repeats replace
        valid = rnd.random() > 0.1
        rows.append(TrialRow(
            trial_id=tid, sweep_id='s', body_config=rnd.choice(['half', 'full']), wings_attached=wings,
            wind_speed_mps=u, air_density_kgpm3=1.2, frequency_hz=f, pitch_rad=alpha, strouhal=0.05 * f,
            n_wingbeats_used=4, cl=rnd.gauss(0, 1), cd=rnd.gauss(0, 1), cm_le=rnd.gauss(-0.3 * alpha, 0.01),
            cn=rnd.gauss(3 * alpha, 0.01), cl_std=0.01, cd_std=0.02, cm_le_std=0.003, valid=valid,
            message='' if valid else 'bad', nominal_wind_speed_mps=nominal, start_ns=k))
    return rows


def test_indexed_rows_equal_the_brute_force_definition():
    for seed in range(4):
        c = Campaign()
        for k, row in enumerate(random_rows(seed, 160)):
            c.add(row)
            if k % 16 == 0 or k == 159:
                assert repr(c.wings_rows()) == repr(brute_wings_rows(c)), (seed, k)
        want = [b for b in c.valid_rows if not b.wings_attached and c._matches(c.rows[0], b)]
        assert c.replicates(c.rows[0]) == want


def test_fit_changed_gives_the_full_fit_of_what_it_covers():
    for seed in range(2):
        c = Campaign()
        table: dict = {}
        for row in random_rows(100 + seed, 90):
            c.add(row)
            upd = c.fit_changed(se_target=0.5)
            for key in [k for k in table if (k[0], k[1], round(k[3], 6)) in upd.covered]:
                del table[key]
            for s in upd.slopes:
                table[(s.body_config, s.body_subtracted, s.wind_speed_mps, s.frequency_hz)] = s
            full = {(s.body_config, s.body_subtracted, s.wind_speed_mps, s.frequency_hz): s
                    for s in stability.fit_sets(brute_wings_rows(c), c.rig, se_target=0.5)}
            assert table.keys() == full.keys()
            assert all(repr(table[k]) == repr(full[k]) for k in full)
        assert c.fit_changed().slopes == []          # nothing new: nothing refitted


def test_live_table_and_power_laws_follow_the_full_fit():
    live = LiveAnalysis()
    rows = random_rows(7, 200)
    # enough flapping sets for a power law: four frequencies of one config, subtracted
    for k, f in enumerate((1.0, 1.5, 2.0, 3.0)):
        for j, a in enumerate((-4, 0, 4)):
            for wings in (True, False):
                rows.append(replace(rows[0], trial_id=f'p{wings}{k}{j}', body_config='tail', wings_attached=wings,
                                    frequency_hz=f, pitch_rad=math.radians(a), valid=True, strouhal=0.1 * f,
                                    cm_le=(-0.5 * f if wings else -0.01) * math.radians(a) + 0.001 * j,
                                    nominal_wind_speed_mps=4.0, wind_speed_mps=4.0, start_ns=1000 + 10 * k + j))
    sent = 0
    for row in rows:
        changed, _ = live.add_rows([row])
        sent += len(changed)
    full = {set_key(s): s for s in live.campaign.fit()}
    assert {k: repr(v) for k, v in live.current.items()} == {k: repr(v) for k, v in full.items()}
    from flap_analysis.campaign import power_fits
    want = power_fits(live.campaign.fit())
    got = live.power_law_fits()
    assert ('tail', True) in want and got.keys() == want.keys()
    assert all(got[k].a == want[k].a and got[k].b == want[k].b and got[k].c == want[k].c for k in want)
    assert sent < len(rows) * len(full)              # changed sets only, not the whole table
