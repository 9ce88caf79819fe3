"""Outputs say where their data came from (issue 26): the DAQ backend, sensor serial and
calibration file, the actuators' backends and the wind-speed source per trial, from a sim bag and
from one recorded with non-sim backends (a fake: the synthetic campaign with the status and
/diagnostics messages such a rig publishes); simulated data say so in summary.md and on every
figure; a wind speed the operator confirmed without a reading is operator_setpoint, not measured."""
import csv

import numpy as np

import truth
from flap_analysis import provenance
from flap_analysis.cli.analyze import run
from flap_analysis.figures import _common
from flap_common import topics
from support import synthetic
from support.bagwriter import ContractBagWriter

NS = 1_000_000_000
LAB = dict(daq='nidaqmx', serial='FT43243', cal='/lab/cal/FT43243.cal', motor='galil', pitch='akd',
           fan='abb', wind='pitot')
SIM = dict(daq='sim', serial='SIM-0001', cal='', motor='sim', pitch='sim', fan='sim', wind='sim')


def writer_class(rig: dict):
    class RigWriter(ContractBagWriter):
        """The synthetic campaign plus /ft/status and /diagnostics as the rig's nodes publish them."""

        def open(self):
            super().open()
            for topic, t in ((topics.FT_STATUS, 'flap_msgs/msg/DaqStatus'),
                             (topics.DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray')):
                self._conns[topic] = self._writer.add_connection(topic, t, typestore=self.store)
            for t_s in (1.0, 2.0):
                self.status(int(t_s * NS))

        def status(self, t_ns):
            S = self.store.types['flap_msgs/msg/DaqStatus']
            vals = dict(header=self._header(t_ns), backend=rig['daq'], sensor_serial=rig['serial'],
                        sample_rate_hz=9000.0, effective_rate_hz=9000.0, samples_total=0, samples_dropped=0,
                        saturated=False, load_fraction=np.zeros(6), ok=True, message='')
            zero = {'str': '', 'bool': False, 'float': 0.0, 'int': 0}    # by the field's type
            extra = {k: np.zeros(6) if k == 'gauge_fraction' else zero[f.type]
                     for k, f in S.__dataclass_fields__.items()
                     if k not in vals and (k == 'gauge_fraction' or f.type in zero)}
            msg = S(**vals, **extra)
            self._writer.write(self._conns[topics.FT_STATUS], t_ns,
                               bytes(self.store.serialize_cdr(msg, 'flap_msgs/msg/DaqStatus')))
            T = self.store.types
            KV, St, Arr = (T['diagnostic_msgs/msg/KeyValue'], T['diagnostic_msgs/msg/DiagnosticStatus'],
                           T['diagnostic_msgs/msg/DiagnosticArray'])

            def status(name, **kv):
                return St(level=0, name=name, message='', hardware_id='x',
                          values=[KV(key=k, value=str(v)) for k, v in kv.items()])
            arr = Arr(header=self._header(t_ns), status=[
                status('daq_node: F/T acquisition', backend=rig['daq'], sensor_serial=rig['serial'],
                       cal_file=rig['cal']),
                status('motor_node: wingbeat motor', backend=rig['motor'], pitch_backend=rig['pitch']),
                status('tunnel_node: tunnel fan', backend=rig['fan'], wind_source=rig['wind'])])
            self._writer.write(self._conns[topics.DIAGNOSTICS], t_ns,
                               bytes(self.store.serialize_cdr(arr, 'diagnostic_msgs/msg/DiagnosticArray')))

        def tunnel(self, t_ns, wind_speed_mps, air_density_kgpm3=1.204, log_ns=None, **extra):
            super().tunnel(t_ns, wind_speed_mps, air_density_kgpm3, log_ns,
                           **{**extra, 'wind_speed_source': rig['wind']})
    return RigWriter


def record(tmp_path, monkeypatch, rig, name):
    monkeypatch.setattr(synthetic, 'ContractBagWriter', writer_class(rig))
    bag = tmp_path / name
    synthetic.write_campaign(bag, truth.trials()[:36], rate_hz=300, noise=0.002, seed=4)
    return bag


def figure_texts(monkeypatch):
    """Capture the texts drawn on every figure before it is closed."""
    seen = []
    close = _common.plt.close

    def spy(fig=None):
        if fig is not None and hasattr(fig, 'texts'):
            seen.append([t.get_text() for t in fig.texts])
        return close(fig)
    monkeypatch.setattr(_common.plt, 'close', spy)
    return seen


def _trials(out):
    with open(out / 'trials.csv', newline='') as fh:
        return list(csv.DictReader(fh))


def test_a_sim_bag_says_so_everywhere(tmp_path, monkeypatch):
    bag = record(tmp_path, monkeypatch, SIM, 'sim')
    texts = figure_texts(monkeypatch)
    res = run([str(bag)], tmp_path / 'out')
    summary = (tmp_path / 'out' / 'summary.md').read_text()
    assert summary.splitlines()[2].startswith('**SIMULATED DATA')
    assert '- DAQ backend (/ft/status): sim' in summary and '- wingbeat motor backend: sim' in summary
    rows = _trials(tmp_path / 'out')
    assert rows and all(r['daq_backend'] == 'sim' and r['wind_speed_source'] == 'sim'
                        and r['sensor_serial'] == 'SIM-0001' for r in rows)
    assert res['provenance'].simulated and texts
    assert all(any(t.startswith('SIMULATED DATA') for t in fig) for fig in texts), texts


def test_a_bag_of_the_lab_rig_is_not_called_simulated(tmp_path, monkeypatch):
    bag = record(tmp_path, monkeypatch, LAB, 'lab')
    texts = figure_texts(monkeypatch)
    res = run([str(bag)], tmp_path / 'out')
    summary = (tmp_path / 'out' / 'summary.md').read_text()
    assert 'SIMULATED' not in summary and not res['provenance'].simulated
    for line in ('- DAQ backend (/ft/status): nidaqmx', '- F/T sensor serial: FT43243',
                 '- calibration file: /lab/cal/FT43243.cal', '- wingbeat motor backend: galil',
                 '- pitch (AoA) backend: akd', '- tunnel fan backend: abb',
                 '- wind-speed source of the trials: pitot'):
        assert line in summary, line
    rows = _trials(tmp_path / 'out')
    assert {(r['daq_backend'], r['sensor_serial'], r['cal_file'], r['motor_backend'], r['pitch_backend'],
             r['fan_backend'], r['wind_speed_source']) for r in rows} == \
        {('nidaqmx', 'FT43243', '/lab/cal/FT43243.cal', 'galil', 'akd', 'abb', 'pitot')}
    assert texts and not any(t for fig in texts for t in fig if t.startswith('SIMULATED'))
    from scipy.io import loadmat
    mat = loadmat(tmp_path / 'out' / 'trials.mat')['trials']
    assert str(mat[0, 0]['daq_backend'][0]) == 'nidaqmx' and str(mat[0, 0]['fan_backend'][0]) == 'abb'


def test_operator_confirmation_without_a_reading_is_not_a_measurement(tmp_path, monkeypatch):
    from flap_motor.air import AirState
    from flap_motor.limits import TunnelLimits
    from flap_motor.tunnel import ManualTunnel
    from flap_motor.tunnel_controller import TunnelController
    from flap_motor.watchdog import Watchdog
    c = TunnelController('manual', 'operator', ManualTunnel(), TunnelLimits(6.0),
                         AirState(293.15, 101325.0, 10.0), Watchdog(0.0), 0.05)
    assert c.set_wind_speed(0, 3.0)[0]
    assert c.confirm(1)[0]                                  # Trigger: no reading given
    r = c.tick(2)
    assert r.source == 'operator_setpoint' and r.wind_speed_mps == 3.0
    assert c.set_wind_speed(3, 4.0)[0] and c.confirm(4, 3.97)[0]   # the display's reading
    assert c.tick(5).source == 'operator'
    # such trials are flagged like setpoint ones
    bag = record(tmp_path, monkeypatch, {**LAB, 'wind': 'operator_setpoint'}, 'op')
    run([str(bag)], tmp_path / 'out')
    rows = _trials(tmp_path / 'out')
    wind_on = [r for r in rows if float(r['nominal_wind_speed_mps']) > 0]
    assert wind_on and all(r['wind_speed_note'] == 'wind speed not measured'
                           and r['wind_speed_source'] == 'operator_setpoint' for r in wind_on)
    summary = (tmp_path / 'out' / 'summary.md').read_text()
    assert 'Wind speed not measured' in summary and 'operator_setpoint' in summary
    assert provenance.not_measured({'wind_speed_source': 'operator_setpoint'})


def test_the_chunk_index_reads_the_same_provenance_as_rosbags(tmp_path, monkeypatch):
    """read_provenance takes the statuses out of an indexed MCAP through its chunk index (it used
    to walk every /ft/wrench record); the timelines equal rosbags' message-by-message reading."""
    bag = record(tmp_path, monkeypatch, LAB, 'lab')
    slow = provenance.read_provenance([bag], fast=False)
    from rosbags.rosbag2 import Reader

    def walk(*a, **k):
        raise AssertionError('the fast provenance path walked the bag message by message')
    monkeypatch.setattr(Reader, 'messages', walk)
    fast = provenance.read_provenance([bag])
    assert fast.notes == slow.notes == []
    assert fast.by_bag.keys() == slow.by_bag.keys()
    for key, lines in slow.by_bag.items():
        assert lines and set(lines) == set(fast.by_bag[key])
        for name, line in lines.items():
            assert (fast.by_bag[key][name].stamps, fast.by_bag[key][name].values) == \
                (line.stamps, line.values), name
