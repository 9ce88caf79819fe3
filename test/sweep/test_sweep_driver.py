"""The pure sweep driver (flap_sweep.driver) on a hand-driven clock: a rig that goes silent
mid-trial is suspended and made safe, and the sweep resumes once it publishes again."""
from types import SimpleNamespace

from flap_sweep import state_machine as sm
from flap_sweep.driver import Driver, SweepRun
from flap_sweep.phases import Phase
from flap_sweep.rig_steps import StepConfig
from flap_sweep.rig_view import FT_STATUS, MOTOR, TUNNEL, ManualClock, RigView
from flap_sweep.trials import expand
from test_sweep_rig_steps import Requests, Server
from test_sweep_state_machine import make_plan


class Shell:
    def __init__(self):
        self.events, self.states, self.result = [], [], None
        self.log = SimpleNamespace(debug=lambda *a: None, info=lambda *a: None, warn=lambda *a: None,
                                   error=lambda *a: None)

    def publish_event(self, kind, spec, stamp_ns, window=None):
        self.events.append(kind)

    def publish_drift(self, run, completed):
        pass

    def publish_status(self, run):
        self.states.append(run.machine.state)

    def finished(self, run, result):
        self.result = result


class Journal:
    def __init__(self):
        self.lines = []

    def __getattr__(self, name):
        return lambda *a, **k: self.lines.append(name)


def test_a_silent_rig_suspends_the_sweep_and_it_resumes_when_the_rig_is_back():
    clock = ManualClock()
    view = RigView(clock.now, clock.now_ns)
    ok = lambda: SimpleNamespace(success=True, message='')  # noqa: E731
    stop, wind, wingbeat = Server(ok), Server(ok), Server()   # the motor never answers the spin-down
    shell = Shell()
    port = SimpleNamespace(view=view, cfg=StepConfig(), clients=SimpleNamespace(stop=stop, wind=wind, wingbeat=wingbeat,
                                                                          daq_params=Server()),
                           requests=Requests, warn=lambda text: None)
    driver = Driver(port, shell, state_stale_s=2.0)
    port.open_window, port.close_window = driver.open_window, driver.close_window
    plan = make_plan(settle={'resume_s': 3.0})
    machine = sm.SweepMachine(plan, expand(plan))
    journal = Journal()
    driver.run = SweepRun('s', plan, machine.trials, machine, journal)

    def publish(freq=0.0):
        view.put(FT_STATUS, SimpleNamespace(ok=True, saturated=False, message=''))
        view.put(MOTOR, SimpleNamespace(mode=0, fault='', frequency_hz=freq, at_setpoint=True))
        view.put(TUNNEL, SimpleNamespace(wind_speed_mps=0.0, wind_speed_setpoint_mps=0.0))
    publish()
    driver.feed(sm.Start())                       # SPIN_DOWN: waits for the motor's answer
    assert machine.state == 'SPIN_DOWN' and journal.lines == ['trial_started']
    for _ in range(10):                           # the rig goes silent: /motor/state stale after 2 s
        clock.advance(0.3)
        driver.tick()
    assert machine.phase == Phase.SAFING and machine.state == 'MAKE_SAFE'
    assert machine.suspend_reasons[0].startswith('motor state stale') and journal.lines[-1] == 'trial_aborted'
    assert stop.calls                              # MAKE_SAFE sent the stop
    while machine.phase != Phase.RESUME_SETTLE:   # the rig is back: safe, clear, resume settle
        clock.advance(0.05)
        publish()
        driver.tick()
        assert clock.now() < 1100, machine.state
    assert shell.states[-2:] == ['MAKE_SAFE', 'RESUME_SETTLE'] and machine.step.seconds == 3.0
    t0 = clock.now()
    while machine.phase == Phase.RESUME_SETTLE:
        clock.advance(0.05)
        publish()
        driver.tick()
    assert 3.0 <= clock.now() - t0 < 3.2           # the settle took its resume delay on the clock
    assert machine.phase == Phase.TRIAL and journal.lines.count('trial_started') == 2
