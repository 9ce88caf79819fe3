"""Runs stand-ins under the Supervisor until interrupted (for the signal tests).

usage: sup_driver.py LOG_DIR ORDER_FILE
Prints 'driver ready' and the stand-ins' pids; exits 130 on SIGINT/SIGTERM after the ordered stop.
"""
import sys
import time
from pathlib import Path

from flap_sweep.supervisor import Interrupted, ProcessSpec, Supervisor

STANDIN = str(Path(__file__).parent / 'standin.py')
log_dir, order = Path(sys.argv[1]), sys.argv[2]


def spec(name, group, *extra):
    return ProcessSpec(name, [sys.executable, STANDIN, name, '--order', order, *extra],
                       ready_pattern=f'standin {name} ready', stop_group=group, stop_timeout_s=5)


sup = Supervisor(log_dir)
try:
    with sup.signals_raise():
        sup.start_all([spec('recorder', 3), spec('daq', 2), spec('motor', 1, '--stop-takes', '0.5'),
                       spec('sweep', 0)])
        print('driver ready ' + ' '.join(str(m.proc.pid) for m in sup.processes), flush=True)
        while True:
            sup.check()
            time.sleep(0.05)
except Interrupted:
    print('driver interrupted; outcomes ' + repr({m.name: m.outcome for m in sup.processes}),
          flush=True)
    sys.exit(130)
