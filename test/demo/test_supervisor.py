"""The supervisor with stand-in processes: ready checks, ordered safe stop, Ctrl+C, failures."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flap_sweep.supervisor import ProcessDied, ProcessSpec, StartupError, Supervisor

HERE = Path(__file__).parent
STANDIN = str(HERE / 'standin.py')


def spec(name, group=0, *extra, order=None, **kw):
    argv = [sys.executable, STANDIN, name, *extra] + (['--order', str(order)] if order else [])
    kw.setdefault('ready_pattern', f'standin {name} ready')
    return ProcessSpec(name, argv, stop_group=group, **kw)


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); it is not running
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().split(')')[-1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


def order_of(path: Path) -> list[str]:
    rows = [ln.split() for ln in path.read_text().splitlines()]
    return [name for name, _sig, _t in sorted(rows, key=lambda r: int(r[2]))]


def test_starts_in_order_and_stops_sweep_motors_daq_recorder(tmp_path):
    order = tmp_path / 'order'
    with Supervisor(tmp_path / 'logs') as sup:
        sup.start_all([spec('recorder', 3, order=order), spec('daq', 2, order=order),
                       spec('motor', 1, '--stop-takes', '0.5', order=order),
                       spec('tunnel', 1, order=order), spec('sweep', 0, order=order)])
        pids = [m.proc.pid for m in sup.processes]
        assert all(pid_alive(p) for p in pids)
        sup.check()
    assert order_of(order)[0] == 'sweep'
    assert set(order_of(order)[1:3]) == {'motor', 'tunnel'}
    assert order_of(order)[3:] == ['daq', 'recorder']
    assert {m.name: m.outcome for m in sup.processes} == {n: 'exited 0' for n in
                                                         ('recorder', 'daq', 'motor', 'tunnel', 'sweep')}
    # the motor's 0.5 s ramp finished before the DAQ was asked to stop
    assert 'standin motor stopped' in sup.get('motor').log()
    t = {ln.split()[0]: int(ln.split()[2]) for ln in order.read_text().splitlines()}
    assert t['daq'] - t['motor'] >= 0.5e9
    assert not any(pid_alive(p) for p in pids)


def test_a_process_that_hangs_is_terminated_then_killed_with_its_children(tmp_path):
    with Supervisor(tmp_path / 'logs') as sup:
        sup.start_all([spec('stubborn', 0, '--ignore-signals', '--spawn-child', stop_timeout_s=0.5)])
        log = sup.get('stubborn').log()
        child = int(log.split('child ')[1].split()[0])
        main = sup.get('stubborn').proc.pid
    assert sup.get('stubborn').outcome == 'killed'
    assert not pid_alive(main) and not pid_alive(child)


def test_a_node_that_fails_to_start_is_named_with_its_log_tail_and_the_rest_stopped(tmp_path):
    sup = Supervisor(tmp_path / 'logs')
    with pytest.raises(StartupError) as err:
        with sup:
            sup.start_all([spec('recorder', 3), spec('daq', 2, '--fail')])
    assert err.value.name == 'daq'
    assert 'exited during start-up with code 3' in str(err.value)
    assert 'cannot open the device /dev/nothing' in err.value.log_tail
    assert sup.running() == []


def test_never_ready_times_out_naming_the_missing_line(tmp_path):
    sup = Supervisor(tmp_path / 'logs')
    with pytest.raises(StartupError, match="never matched 'standin slow ready'"):
        with sup:
            sup.start_all([spec('slow', 0, '--never-ready', ready_timeout_s=1.0)])
    assert sup.running() == []


def test_check_reports_a_node_that_died(tmp_path):
    with Supervisor(tmp_path / 'logs') as sup:
        m = sup.start(spec('victim', 0))
        sup.wait_ready(m)
        m.proc.send_signal(signal.SIGKILL)
        m.proc.wait(timeout=10)
        with pytest.raises(ProcessDied, match='victim exited unexpectedly'):
            sup.check()


def test_unknown_executable_is_a_startup_error(tmp_path):
    with Supervisor(tmp_path / 'logs') as sup:
        with pytest.raises(StartupError, match='could not be started'):
            sup.start(ProcessSpec('ghost', ['/nonexistent/daq_node']))


def _driver(tmp_path):
    order = tmp_path / 'order'
    log = open(tmp_path / 'driver.log', 'w')
    proc = subprocess.Popen([sys.executable, str(HERE / 'sup_driver.py'), str(tmp_path / 'logs'),
                             str(order)], stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while 'driver ready' not in (tmp_path / 'driver.log').read_text():
        assert proc.poll() is None, (tmp_path / 'driver.log').read_text()
        assert time.monotonic() < deadline, 'driver never ready'
        time.sleep(0.05)
    line = [ln for ln in (tmp_path / 'driver.log').read_text().splitlines() if 'driver ready' in ln][0]
    return proc, [int(p) for p in line.split()[2:]], order


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_ctrl_c_is_forwarded_in_safe_order_and_nothing_survives(tmp_path, sig):
    proc, pids, order = _driver(tmp_path)
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == 130, (tmp_path / 'driver.log').read_text()
    assert order_of(order) == ['sweep', 'motor', 'daq', 'recorder']
    assert all('SIGINT' in ln for ln in order.read_text().splitlines()), 'children get SIGINT'
    assert not any(pid_alive(p) for p in pids)


def test_kill9_of_the_supervisor_still_stops_the_children(tmp_path):
    proc, pids, _order = _driver(tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 20
    while any(pid_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(pid_alive(p) for p in pids), 'orphans left after the supervisor died'


def test_together_starts_every_process_before_waiting_for_any(tmp_path):
    """flap-demo starts its nodes together: the second is started before the first is ready
    (it takes 1 s here), and start_all returns once both are; a failure is still named."""
    ready = []
    with Supervisor(tmp_path / 'logs') as sup:
        sup.start_all([spec('recorder', 3, '--ready-after', '1.0'), spec('daq', 2, '--ready-after', '1.0')],
                      on_ready=lambda name, took: ready.append((name, took)), together=True)
        rec, daq = sup.get('recorder'), sup.get('daq')
        assert [n for n, _ in ready] == ['recorder', 'daq'] and all(t >= 1.0 for _, t in ready)
        assert daq.started_at < rec.started_at + ready[0][1], 'the daq waited for the recorder'
        assert 'standin recorder ready' in rec.log() and 'standin daq ready' in daq.log()
    sup = Supervisor(tmp_path / 'logs2')
    with pytest.raises(StartupError) as err:
        with sup:
            sup.start_all([spec('recorder', 3), spec('daq', 2, '--fail')], together=True)
    assert err.value.name == 'daq' and sup.running() == []
