"""flap-analyze --scheduler: the same per-segment / per-bag reductions on a Dask cluster, bit-identical to local.

A LocalCluster of two worker processes on 127.0.0.1 stands in for a lab's cluster; it is closed
(workers and scheduler stopped) when the test ends.
"""
import math

import pytest

from flap_analysis.cli.analyze import main, run
from support.segmented import resegment
from support.synthetic import SetTruth, campaign_trials, write_campaign

distributed = pytest.importorskip('distributed')


@pytest.fixture(scope='module')
def cluster():
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address=None, scheduler_port=0, worker_dashboard_address=None) as lc:
        yield lc


def test_cluster_results_equal_the_local_run_to_the_bit(cluster, tmp_path):
    sets = {('full', 5.0, 3.0): SetTruth(-0.9, 0.0), ('full', 5.0, 0.0): SetTruth(-0.4, 0.0)}
    trials = campaign_trials(sets, [math.radians(a) for a in (-4, 0, 4)], SetTruth(0.05, 0.0),
                             n_wingbeats=5, glide_s=1.0)
    bags = []
    for k in range(3):
        bags.append(tmp_path / f'night{k}')
        write_campaign(bags[-1], trials[k::3], rate_hz=600, seed=k, sweep_id='c', t0_s=100.0 + 5000 * k)
    resegment(bags[1], tmp_path / 'night1-segments')       # as the recorder writes it: a unit per segment
    bags[1] = tmp_path / 'night1-segments'
    local = run(bags, tmp_path / 'local', jobs=1, figures=False)
    remote = run(bags, tmp_path / 'remote', scheduler=cluster.scheduler_address, figures=False)
    assert len(local['rows']) == len(trials) and all(r.valid for r in local['rows'])
    assert remote['reader'].units > len(bags) and remote['reader'].rejoined == []
    assert repr(remote['rows']) == repr(local['rows']) and repr(remote['slopes']) == repr(local['slopes'])
    for name in ('trials.csv', 'slopes.csv', 'problems.txt'):
        assert (tmp_path / 'remote' / name).read_bytes() == (tmp_path / 'local' / name).read_bytes(), name
    workers = cluster.scheduler_info['workers']
    assert len(workers) == 2


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, capsys, monkeypatch):
    from flap_analysis.parallel import executors
    monkeypatch.setattr(executors, 'SCHEDULER_CONNECT_TIMEOUT_S', 1.0)   # refused at once; no 10 s retries
    bag = tmp_path / 'b'
    write_campaign(bag, campaign_trials({('half', 4.0, 0.0): SetTruth(-0.3, 0.0)}, [0.0, 0.1],
                                        SetTruth(0.0, 0.0), glide_s=0.5, with_body=False), rate_hz=300)
    code = main([str(bag), '--out', str(tmp_path / 'o'), '--scheduler', 'tcp://127.0.0.1:9'])
    assert code == 2
    assert 'cannot reach the Dask scheduler tcp://127.0.0.1:9' in capsys.readouterr().err
