"""flap-analyze --gravity-model --drift-chain are wired into the analysis (issue 27)."""
from pathlib import Path

import truth
from flap_analysis.cli.analyze import build_parser, run
from support.synthetic import write_campaign
from flap_common.rig import Rig


def test_options_reach_the_analysis_and_a_missing_still_sweep_is_named(tmp_path: Path):
    args = build_parser().parse_args(['BAG', '--out', 'x', '--gravity-model', '--drift-chain'])
    assert args.gravity_model and args.drift_chain
    write_campaign(tmp_path / 'bag', truth.trials(), rig=Rig(), rate_hz=400, noise=0.002, periodic=0.5, seed=3)
    plain = run([str(tmp_path / 'bag')], tmp_path / 'plain', figures=False)
    fast = run([str(tmp_path / 'bag')], tmp_path / 'fast', figures=False,
               options={'gravity_model': True, 'drift_chain': True})
    # the synthetic night has no wind-off still sweep: each rig is named, its trials kept as they are
    assert any(p.startswith('gravity model') and 'wind-off angles' in p for p in fast['problems'])
    assert [r.cm_le for r in fast['rows']] == [r.cm_le for r in plain['rows']]
    assert 'gravity model' in (tmp_path / 'fast' / 'problems.txt').read_text()
