"""A stand-in node process for the supervisor tests.

--ready-after S: print 'standin <name> ready' after S s; --fail: exit 3 before that;
--never-ready; --ignore-signals: ignore SIGINT and SIGTERM (must be killed);
--stop-takes S: on SIGINT/SIGTERM take S s to stop (a motor ramping down);
--order FILE: append '<name> <signal> <time_ns>' when a stop signal arrives.
--spawn-child: start a grandchild sleeper in the same process group (must not survive).
"""
import argparse
import os
import signal
import subprocess
import sys
import time

ap = argparse.ArgumentParser()
ap.add_argument('name')
ap.add_argument('--ready-after', type=float, default=0.2)
ap.add_argument('--fail', action='store_true')
ap.add_argument('--never-ready', action='store_true')
ap.add_argument('--ignore-signals', action='store_true')
ap.add_argument('--stop-takes', type=float, default=0.1)
ap.add_argument('--order', default='')
ap.add_argument('--spawn-child', action='store_true')
a = ap.parse_args()

stop = []


def on_signal(signum, _frame):
    if a.order:
        with open(a.order, 'a') as fh:
            fh.write(f'{a.name} {signal.Signals(signum).name} {time.monotonic_ns()}\n')
    print(f'standin {a.name} got {signal.Signals(signum).name}', flush=True)
    if not a.ignore_signals:
        stop.append(signum)


signal.signal(signal.SIGINT, on_signal)
signal.signal(signal.SIGTERM, on_signal)
print(f'standin {a.name} pid {os.getpid()} starting', flush=True)
if a.spawn_child:
    child = subprocess.Popen(['sleep', '300'])
    print(f'standin {a.name} child {child.pid}', flush=True)
time.sleep(a.ready_after)
if a.fail:
    print(f'standin {a.name}: error: cannot open the device /dev/nothing', flush=True)
    sys.exit(3)
if not a.never_ready:
    print(f'standin {a.name} ready', flush=True)
while not stop:
    time.sleep(0.02)
time.sleep(a.stop_takes)
print(f'standin {a.name} stopped', flush=True)
sys.exit(0)
