"""daq_node: F/T acquisition -> /ft/wrench (every sample), /ft/wrench_block, /ft/status, tare.

A dedicated acquisition thread reads blocks from the backend, applies the tare offsets, checks
saturation and publishes: the block as one flap_msgs/WrenchBlock, and every sample as a
WrenchStamped pre-serialised to CDR (stamp = the sample's device time). The executor thread
handles the tare service, the status timer, parameter changes and (sim) motor/tunnel states.
"""
from __future__ import annotations

import array
import math
import threading
import time
from typing import Optional

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from std_srvs.srv import Trigger

from flap_common import topics
from flap_common.rig import Rig
from flap_common.ros import qos
from flap_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from flap_common.ros.main import run
from flap_common.ros.params import ParameterError, declare
from flap_common.timeutil import ns_to_sec_nanosec, stamp_to_ns
from flap_daq.backend import Backend, BackendFault
from flap_daq.calibration import GAMMA_SI_65_5_MAX, CalibrationError, load_calibration
from flap_common.wrench_cdr import WrenchStampedEncoder
from flap_daq.saturation import SaturationMonitor
from flap_daq.sim_rig import BODY_CONFIGS
from flap_daq.tare import AXES, MotorSnapshot, TareCollector, tare_refusal, unsteady_refusal
from flap_msgs.msg import DaqStatus, TunnelState, WingState, WrenchBlock

BACKENDS = ('sim', 'nidaqmx', 'netft')
MODE_NAMES = {0: 'IDLE', 1: 'RAMPING', 2: 'RUNNING', 3: 'FAULT', 4: 'ESTOP'}


class DaqNode(Node):
    def __init__(self) -> None:
        super().__init__('daq_node')
        p = self._declare_parameters()
        self.frame_id = p['frame_id']
        self.backend_name = p['backend']
        self.backend = self._make_backend(p)
        self.encoder = WrenchStampedEncoder(self.frame_id)
        self.saturation = SaturationMonitor(
            np.where(np.isfinite(self.backend.rated_max), self.backend.rated_max, 1e300),
            p['saturation_fraction'])
        self.tare_samples = p['tare_samples']
        self.publish_samples = p['publish_samples']
        self.offsets = np.zeros(6)
        self._offsets_lock = threading.Lock()
        self._tare: Optional[TareCollector] = None
        self._motor: Optional[MotorSnapshot] = None
        self.samples_total = 0
        self._last_index: Optional[int] = None
        self.stream_gaps = 0
        self.late_blocks = 0            # published > 2 block periods after their last sample
        self._late_ns = int(2e9 / p['block_rate_hz'] + 50e6)
        self._status_prev = (time.monotonic(), 0)

        self.pub_wrench = self.create_publisher(WrenchStamped, topics.FT_WRENCH, qos.SENSOR)
        self.pub_block = self.create_publisher(WrenchBlock, topics.FT_BLOCK, qos.SENSOR)
        self.pub_status = self.create_publisher(DaqStatus, topics.FT_STATUS, qos.STATE)
        self.pub_offsets = self.create_publisher(WrenchStamped, topics.FT_TARE_OFFSETS, qos.LATCHED)
        self.diag = DiagnosticsPublisher(self, hardware_id=self.backend.serial or self.backend_name)
        self.create_subscription(WingState, topics.MOTOR_STATE, self._on_wing_state, qos.STATE)
        self.create_subscription(TunnelState, topics.TUNNEL_STATE, self._on_tunnel, qos.STATE)
        self.create_service(Trigger, '~/tare', self._on_tare)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0, self._publish_status)
        self._publish_offsets()

        try:
            self.backend.start()
        except (BackendFault, OSError) as exc:
            raise ParameterError(f'daq_node: backend {self.backend_name} failed to start: {exc}') from exc
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._acquire, name='daq-acquire', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'{self.backend_name} backend streaming {self.backend.sample_rate_hz:g} Hz, '
            f'sensor {self.backend.serial or "?"}, frame {self.frame_id}')

    # ---- parameters -------------------------------------------------------------------
    def _declare_parameters(self) -> dict:
        d = {}
        d['backend'] = declare(self, 'backend', 'sim', 'F/T source: sim | nidaqmx | netft',
                               choices=BACKENDS, read_only=True)
        d['sample_rate_hz'] = declare(self, 'sample_rate_hz', 9000.0,
                                      'Sample rate [Hz] (the paper: 9000; Net F/T at most 7000)',
                                      range=(1.0, 100000.0), read_only=True)
        d['block_rate_hz'] = declare(self, 'block_rate_hz', 10.0,
                                     'Blocks read (and WrenchBlocks published) per second',
                                     range=(1.0, 200.0), read_only=True)
        d['cal_file'] = declare(self, 'cal_file', '',
                                'ATI .cal file of the sensor (required for nidaqmx; gives rated '
                                'ranges and serial for all backends)', read_only=True)
        d['tare_samples'] = declare(self, 'tare_samples', 4500,
                                    'Samples averaged by ~/tare', range=(1, 10_000_000))
        d['saturation_fraction'] = declare(self, 'saturation_fraction', 0.8,
                                           'Fraction of the rated range above which an axis is '
                                           'saturated', range=(0.05, 1.0), read_only=True)
        d['seed'] = declare(self, 'seed', 0, 'Seed of the sim backend (noise, drift)',
                            range=(0, 2**31 - 1), read_only=True)
        d['frame_id'] = declare(self, 'frame_id', topics.FT_FRAME, 'frame_id of the wrench stamps',
                                read_only=True)
        d['netft.host'] = declare(self, 'netft.host', '192.168.1.1', 'Net F/T address',
                                  read_only=True)
        d['netft.port'] = declare(self, 'netft.port', 49152, 'Net F/T RDT UDP port',
                                  range=(1, 65535), read_only=True)
        d['netft.counts_per_force'] = declare(self, 'netft.counts_per_force', 1e6,
                                              'Net F/T counts per N (its configuration page)',
                                              range=(1.0, 1e12), read_only=True)
        d['netft.counts_per_torque'] = declare(self, 'netft.counts_per_torque', 1e6,
                                               'Net F/T counts per N m (its configuration page)',
                                               range=(1.0, 1e12), read_only=True)
        d['nidaqmx.device'] = declare(self, 'nidaqmx.device', 'Dev1', 'DAQmx device name',
                                      read_only=True)
        d['nidaqmx.channels'] = declare(self, 'nidaqmx.channels', 'ai0:5',
                                        'Six differential AI channels, gauges G0..G5', read_only=True)
        d['publish_samples'] = declare(self, 'publish_samples', True,
                                       'Publish every sample on /ft/wrench (false: blocks only, '
                                       'for rates beyond what per-sample messages sustain)',
                                       read_only=True)
        d['sim.wings_attached'] = declare(self, 'sim.wings_attached', True,
                                          'Sim rig: wings on (false = body-only replicate)')
        d['sim.body_config'] = declare(self, 'sim.body_config', 'half',
                                       'Sim rig body configuration', choices=BODY_CONFIGS)
        if not d['frame_id'].strip():
            raise ParameterError("daq_node: parameter 'frame_id' is empty; use ft_sensor")
        fs = d['sample_rate_hz']
        if d['block_rate_hz'] > fs:
            raise ParameterError(f"daq_node: block_rate_hz={d['block_rate_hz']} exceeds "
                                 f'sample_rate_hz={fs}; a block holds at least one sample')
        if d['backend'] == 'netft' and fs > 7000.0:
            raise ParameterError(f'daq_node: sample_rate_hz={fs:g} is above what Net F/T RDT '
                                 'can stream (7000 Hz); set sample_rate_hz:=7000 or lower '
                                 '(and the same rate on the Net F/T)')
        if d['backend'] == 'nidaqmx' and not d['cal_file']:
            raise ParameterError('daq_node: backend nidaqmx needs cal_file (the sensor\'s ATI .cal '
                                 'file) to turn gauge volts into forces')
        self.calibration = None
        if d['cal_file']:
            try:
                self.calibration = load_calibration(d['cal_file'])
            except CalibrationError as exc:
                raise ParameterError(f"daq_node: parameter 'cal_file': {exc}") from exc
        return d

    def _make_backend(self, p: dict) -> Backend:
        fs, br = p['sample_rate_hz'], p['block_rate_hz']
        rated = self.calibration.rated_max if self.calibration else GAMMA_SI_65_5_MAX
        serial = self.calibration.serial if self.calibration else ''
        if p['backend'] == 'sim':
            from flap_daq.backends.sim import SimBackend
            return SimBackend(fs, br, seed=p['seed'], rig=Rig(), rated_max=rated,
                              serial=serial or 'SIM-GAMMA', wings_attached=p['sim.wings_attached'],
                              body_config=p['sim.body_config'])
        if p['backend'] == 'netft':
            from flap_daq.backends.netft import NetFTBackend
            return NetFTBackend(p['netft.host'], p['netft.port'], fs,
                                p['netft.counts_per_force'], p['netft.counts_per_torque'],
                                rated_max=rated, serial=serial, block_rate_hz=br)
        from flap_daq.backends.nidaqmx_backend import NidaqmxBackend
        return NidaqmxBackend(self.calibration, p['nidaqmx.device'], p['nidaqmx.channels'], fs, br)

    def _on_set_parameters(self, params) -> SetParametersResult:
        for prm in params:
            if prm.name == 'sim.body_config' and prm.value not in BODY_CONFIGS:
                return SetParametersResult(successful=False, reason=(
                    f'sim.body_config {prm.value!r} is unknown; use one of {list(BODY_CONFIGS)}'))
            if prm.name == 'sim.wings_attached' and not isinstance(prm.value, bool):
                return SetParametersResult(successful=False, reason='sim.wings_attached is a bool')
        for prm in params:
            if prm.name == 'tare_samples':
                self.tare_samples = int(prm.value)
        if self.backend_name == 'sim':
            cfg = {'sim.wings_attached': self.backend.wings_attached,
                   'sim.body_config': self.backend.body_config}
            for prm in params:
                if prm.name in cfg:
                    cfg[prm.name] = prm.value
            self.backend.set_config(cfg['sim.wings_attached'], cfg['sim.body_config'])
        return SetParametersResult(successful=True)

    # ---- inputs -----------------------------------------------------------------------
    def _on_wing_state(self, msg: WingState) -> None:
        self._motor = MotorSnapshot(int(msg.mode), float(msg.frequency_hz),
                                    MODE_NAMES.get(int(msg.mode), str(msg.mode)))
        if self.backend_name == 'sim':
            from flap_daq.backends.sim import WingSample
            self.backend.add_wing_state(WingSample(
                stamp_to_ns(msg.header.stamp), msg.phase_rad, msg.frequency_hz,
                msg.frequency_rate_hzps, msg.amplitude_rad or math.pi / 6,
                msg.kinematics or 'sinusoid', msg.pitch_rad))

    def _on_tunnel(self, msg: TunnelState) -> None:
        if self.backend_name == 'sim':
            self.backend.set_tunnel(msg.wind_speed_mps, msg.air_density_kgpm3 or 1.204)

    # ---- acquisition thread -------------------------------------------------------------
    def _acquire(self) -> None:
        while not self._stop.is_set():
            try:
                block = self.backend.read_block(timeout_s=0.5)
            except BackendFault as exc:
                self.get_logger().error(f'F/T backend fault: {exc}')
                self._publish_diag(ERROR, str(exc))
                self._stop.wait(1.0)
                if self._stop.is_set():
                    break
                try:
                    self.backend.restart()
                except Exception as exc2:  # keep trying; the fault is on /diagnostics
                    self.backend.health.fault(f'restart failed: {exc2}')
                continue
            except Exception as exc:   # a bug must not silently stop the stream
                self.backend.health.fault(f'acquisition error: {exc!r}')
                self.get_logger().error(f'acquisition error: {exc!r}')
                self._stop.wait(0.5)
                continue
            if block is None or len(block) == 0:
                continue
            self._handle(block)

    def _handle(self, block) -> None:
        raw = block.data
        tare = self._tare
        if tare is not None:
            tare.feed(raw)
        self.saturation.update(raw)
        with self._offsets_lock:
            tared = raw - self.offsets
        if self._last_index is not None and block.first_index != self._last_index:
            self.stream_gaps += 1
        self._last_index = block.first_index + len(block)
        stamps = block.stamps_ns()
        msg = WrenchBlock()
        msg.header.frame_id = self.frame_id
        sec, nsec = ns_to_sec_nanosec(int(stamps[0]))
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
        msg.sample_rate_hz = float(block.sample_rate_hz)
        msg.first_index = int(block.first_index)
        cols = np.ascontiguousarray(tared.T)
        msg.fx, msg.fy, msg.fz, msg.tx, msg.ty, msg.tz = (array.array('d', c.tobytes()) for c in cols)
        self.pub_block.publish(msg)
        if self.publish_samples:
            publish = self.pub_wrench.publish
            for raw_msg in self.encoder.encode(stamps, tared):
                publish(raw_msg)
        self.samples_total += len(block)
        if time.time_ns() - int(stamps[-1]) > self._late_ns:
            self.late_blocks += 1

    # ---- tare -------------------------------------------------------------------------
    def _on_tare(self, request, response):
        reason = tare_refusal(self._motor, self.saturation.saturated)
        if reason is None:
            collector = TareCollector(self.tare_samples)
            self._tare = collector
            timeout = self.tare_samples / self.backend.sample_rate_hz * 3 + 5.0
            done = collector.wait(timeout)
            self._tare = None
            if not done:
                reason = (f'refused: only {collector.count} of {self.tare_samples} samples arrived '
                          f'in {timeout:.1f} s; is the backend streaming? (see /diagnostics)')
            elif self.saturation.saturated:
                reason = tare_refusal(None, True)
            else:
                reason = unsteady_refusal(collector.std(), self.backend.rated_max) or \
                    tare_refusal(self._motor, False)
        if reason is not None:
            response.success = False
            response.message = reason
            self.get_logger().warning(f'tare {reason}')
            return response
        offsets = collector.offsets()
        with self._offsets_lock:
            self.offsets = offsets
        self._publish_offsets()
        response.success = True
        response.message = 'tared over {} samples: {}'.format(
            self.tare_samples, ', '.join(f'{a}={v:.6g}' for a, v in zip(AXES, offsets)))
        self.get_logger().info(response.message)
        return response

    def _publish_offsets(self) -> None:
        msg = WrenchStamped()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        o = [float(v) for v in self.offsets]
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = o[:3]
        msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = o[3:]
        self.pub_offsets.publish(msg)

    # ---- status -------------------------------------------------------------------------
    def _publish_status(self) -> None:
        now, total = time.monotonic(), self.samples_total
        t_prev, n_prev = self._status_prev
        self._status_prev = (now, total)
        rate = (total - n_prev) / (now - t_prev) if now > t_prev else 0.0
        load = self.saturation.take_period()
        h = self.backend.health
        msg = DaqStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.backend = self.backend_name
        msg.sensor_serial = self.backend.serial
        msg.sample_rate_hz = float(self.backend.sample_rate_hz)
        msg.effective_rate_hz = float(rate)
        msg.samples_total = int(total)
        msg.samples_dropped = int(h.samples_dropped)
        msg.saturated = bool(self.saturation.saturated)
        msg.load_fraction = [float(min(v, 1e9)) for v in load]
        msg.ok = bool(h.ok)
        msg.message = h.message
        self.pub_status.publish(msg)
        level, text = OK, h.message
        if not h.ok:
            level = ERROR
        elif self.saturation.saturated:
            level = WARN
            axes = ', '.join(AXES[i] for i in self.saturation.saturated_axes)
            text = f'saturated: {axes} above {self.saturation.fraction:.0%} of rated range'
        elif np.any(load > self.saturation.fraction):
            level, text = WARN, 'an axis exceeded the saturation fraction in the last period'
        self._publish_diag(level, text, rate=rate, load=load)

    def _publish_diag(self, level: int, text: str, rate: float = math.nan,
                      load: Optional[np.ndarray] = None) -> None:
        h = self.backend.health
        values = {
            'backend': self.backend_name, 'sample_rate_hz': self.backend.sample_rate_hz,
            'effective_rate_hz': f'{rate:.1f}', 'samples_total': self.samples_total,
            'samples_dropped': h.samples_dropped, 'stream_gaps': self.stream_gaps,
            'late_blocks': self.late_blocks,
            'faults': h.faults, 'reconnects': h.reconnects,
            'saturated': self.saturation.saturated,
            'tare_offsets': ' '.join(f'{v:.6g}' for v in self.offsets)}
        if load is not None:
            values['load_fraction'] = ' '.join(f'{v:.3f}' for v in load)
        self.diag.publish('F/T acquisition', level, text, values)

    # ---- shutdown -------------------------------------------------------------------------
    def safe_shutdown(self, executor) -> None:
        """Stop the acquisition thread and release the device."""
        self._stop.set()
        self._thread.join(timeout=3.0)
        self.backend.stop()


def main(args=None) -> int:
    return run(DaqNode, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
