"""daq_node: F/T acquisition -> /ft/wrench (every sample), /ft/wrench_block, /ft/status, tare.

Two threads of its own, so that no reader can stall acquisition:

- acquisition reads blocks from the backend, feeds a tare in progress, checks saturation,
  applies the tare offsets and puts the block in a bounded ring (``flap_common.ring``); it never
  touches DDS.
- publishing takes blocks from the ring and publishes them as flap_msgs/WrenchBlock on the
  lossless /ft/wrench_block (reliable: the recorder and the live analysis). A DDS ``publish``
  may block (a killed reader's shared-memory buffers); then the ring fills, its oldest blocks
  are dropped and counted (``samples_publish_dropped``), and acquisition goes on.
- live hands every sample to /ft/wrench as a WrenchStamped pre-serialised to CDR (stamp = the
  sample's device time), best effort, for viewers, from a 1 s drop-oldest ring of its own: a
  viewer that slows this writer costs viewers samples (``live_samples_dropped`` on
  /diagnostics), never the blocks (docs/qos.md).

The executor (multi-threaded) handles the status timer, parameters and (sim) motor/tunnel
states; the tare service has its own callback group, so a tare never holds those up.

A managed (lifecycle) node (flap_common.ros.managed): configure makes the backend and reads the
device (Net F/T: its calibration counts and RDT rate; the serial), activate starts the stream
and the threads, deactivate stops streaming (the ring's backlog is published first), cleanup
releases the device, shutdown stops and leaves through safe_shutdown. ``autostart`` (default
true) configures and activates at start.
"""
from __future__ import annotations

import array
import math
import threading
import time
from collections import deque
from typing import Optional

import numpy as np
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import FluidPressure
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.lifecycle import LifecycleNode
from std_srvs.srv import Trigger

from flap_common import topics
from flap_common.rig import Rig
from flap_common.ros.inbox import Inbox
from flap_common.ros import qos
from flap_common.ros.time_rules import refuse_sim_time
from flap_common.frequency_status import FrequencyBounds, FrequencyStatus
from flap_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from flap_common.ros.main import run
from flap_common.ros.managed import (ManagedDevice, autostart, declare_autostart, inactive_refusal,
                                     state_label)
from flap_common.ros.params import ParameterError, declare
from flap_common.ros.threaded_publisher import ThreadedPublisher
from flap_common.timeutil import ns_to_sec_nanosec, stamp_to_ns
from flap_daq.backend import Backend, BackendFault, Block
from flap_daq.calibration import GAMMA_SI_65_5_MAX, CalibrationError, load_calibration
from flap_common.priority import raise_priority
from flap_common.ring import BlockRing, RingDrainer
from flap_common.wind_unsteadiness import WindUnsteadiness
from flap_common.wrench_cdr import WrenchStampedEncoder
from flap_daq.saturation import SaturationMonitor
from flap_daq.sim_rig import BODY_CONFIGS
from flap_daq.tare import (AXES, MotorSnapshot, TareCollector, TunnelSnapshot, tare_refusal,
                           unsteady_refusal, wind_refusal)
from flap_daq.pitot import PitotChannel
from flap_msgs.msg import AnalogBlock, DaqStatus, TrialEvent, TunnelState, WingState, WrenchBlock

BACKENDS = ('sim', 'nidaqmx', 'netft')
TERMINAL_CONFIG_NAMES = ('differential', 'rse', 'nrse', 'pseudo_differential')
MODE_NAMES = {0: 'IDLE', 1: 'RAMPING', 2: 'RUNNING', 3: 'FAULT', 4: 'ESTOP'}
DEFAULT_READ_RATE_HZ = 33.0     # read_rate_hz 0 = max(this, block_rate_hz)
DEFAULT_SAMPLE_RATE_HZ = 9000.0  # netft: the box's rate unless sample_rate_hz is set otherwise
SIM_PITOT_ZERO_V = 0.02         # the sim transducer's zero offset (a wind-off tare removes it)


class DaqNode(ManagedDevice, LifecycleNode):
    def __init__(self) -> None:
        super().__init__('daq_node')
        refuse_sim_time(self)          # device time (flap_common.ros.time_rules)
        self.backend: Optional[Backend] = None      # None while unconfigured
        self.streaming = False                      # active: the acquisition threads run
        self.exit_requested = False                 # lifecycle shutdown: leave via safe_shutdown
        self.lifecycle_error = ''
        p = self._p = self._declare_parameters()
        self.autostart = declare_autostart(self)
        self.frame_id = p['frame_id']
        self.backend_name = p['backend']
        self.clock_event = ''
        self._clock_warn = ''           # the WARN a clock event raises on /diagnostics (held 60 s)
        self._clock_warn_until = 0.0
        self.trigger_channel = p['nidaqmx.trigger_channel'] if self.backend_name == 'nidaqmx' else \
            ('sim' if self.backend_name == 'sim' and p['sim.trigger'] else '')
        self.pitot = PitotChannel(p['pitot.channel'], p['pitot.pa_per_v'], p['pitot.zero_v']) \
            if p['pitot.channel'] else None
        self.encoder = WrenchStampedEncoder(self.frame_id)
        self.tare_samples = p['tare_samples']
        self.tare_settle_s = p['tare_settle_s']
        self.tare_not_before_ns = p['tare_not_before_ns']
        self.tare_timeout_s = p['tare_timeout_s']
        self.min_rate_fraction = p['min_rate_fraction']
        # before any acquisition thread starts (they inherit it): a viewer that takes a core must
        # not take the DAQ's share of the CPU with it (issue 23)
        self.priority = raise_priority(p['cpu_nice'])
        if not self.priority.ok:
            self.get_logger().warning(self.priority.error)
        self.publish_samples = p['publish_samples']
        self.block_rate_hz = p['block_rate_hz']
        self.drain_s = 5.0                      # at exit, publish the ring's backlog for up to this
        self.offsets = np.zeros(6)
        self._offsets_lock = threading.Lock()
        self._tare: Optional[TareCollector] = None
        self._motor: Optional[MotorSnapshot] = None
        self._tunnel: Optional[tuple] = None    # (TunnelState, monotonic arrival) of the latest
        self.samples_acquired = 0       # read from the backend (acquisition thread)
        self.samples_total = 0          # published (publishing thread)
        self._last_index: Optional[int] = None
        self.stream_gaps = 0
        self.late_blocks = 0            # published > 2 block periods after their last sample
        self._late_ns = int(2e9 / p['read_rate_hz'] + 50e6)
        self._rate_window_s = max(3.0, 3.0 / p['read_rate_hz'])
        self._dropped_prev = 0
        self._block_parts: list = []    # the reads of the WrenchBlock being assembled
        self._block_held = 0
        self._rate_hist: deque[tuple[float, int]] = deque()
        self._status_periods = 0

        # /ft/wrench is for viewers: best effort, so no viewer can throttle publishing; the
        # recorder and the live analysis read the lossless /ft/wrench_block (docs/qos.md)
        self.pub_wrench = self.create_publisher(WrenchStamped, topics.relative(topics.FT_WRENCH), qos.SENSOR_DATA)
        self.pub_block = self.create_publisher(WrenchBlock, topics.relative(topics.FT_BLOCK),
                                               qos.blocks(p['block_rate_hz']))
        self.pub_status = self.create_publisher(DaqStatus, topics.relative(topics.FT_STATUS), qos.STATE)
        self.pub_offsets = self.create_publisher(WrenchStamped, topics.relative(topics.FT_TARE_OFFSETS), qos.LATCHED)
        self.diag = DiagnosticsPublisher(self, hardware_id=self.backend_name)
        # '/ft/wrench topic status': the published rate against the sample rate, as
        # diagnostic_updater's FrequencyStatus reports it (10 % tolerance, 5 status periods)
        fs_nominal = float(p['sample_rate_hz'])
        self._wrench_rate = FrequencyStatus(FrequencyBounds(fs_nominal, fs_nominal), time.monotonic())
        self.pub_analog = self.create_publisher(AnalogBlock, topics.relative(topics.FT_ANALOG),
                                                qos.blocks(p['read_rate_hz'])) \
            if (self.trigger_channel or self.pitot) else None
        self.pub_q = self.create_publisher(FluidPressure, topics.relative(topics.TUNNEL_DYNAMIC_PRESSURE),
                                           qos.STATE) if self.pitot else None
        self.inbox = Inbox(self)    # an undecodable or unusable message is dropped and reported
        if self.backend_name == 'sim' and self.trigger_channel:
            # the sim's trigger input follows the trials as the lab's Galil output does
            self.inbox.subscribe(TrialEvent, topics.relative(topics.SWEEP_EVENTS),
                                 self._on_trial_event, qos.EVENTS)
        self.inbox.subscribe(WingState, topics.relative(topics.MOTOR_STATE), self._on_wing_state, qos.STATE)
        self.inbox.subscribe(TunnelState, topics.relative(topics.TUNNEL_STATE), self._on_tunnel, qos.STATE)
        self.create_service(Trigger, '~/tare', self._on_tare,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub_status = ThreadedPublisher(self, self.pub_status, capacity=10)   # never blocks the executor
        self.create_timer(1.0, self._publish_status)
        self._publish_offsets()

        if self.autostart:
            autostart(self)

    # ---- lifecycle ----------------------------------------------------------------------
    # ManagedDevice's transitions: configure = _connect, then these
    def _activate(self) -> None:
        self._start_streaming()

    def _deactivate(self) -> None:
        self._stop_streaming()

    def _cleanup(self) -> None:
        self.release()

    def _connect(self) -> None:
        """Make the backend and read the device: calibration, rate, serial (configure)."""
        p = {**self._p, **{name: self.get_parameter(name).value     # the writable ones as set now
                           for name in ('sim.wings_attached', 'sim.body_config')}}
        try:
            backend = self._make_backend(p)
            backend.clock_options = {
                'enabled': p['clock.model'], 'window_s': p['clock.window_s'],
                'max_drift_ppm': p['clock.max_drift_ppm'], 'max_slew_ppm': p['clock.max_slew_ppm'],
                'step_threshold_s': p['clock.step_threshold_s']}
            if hasattr(backend, 'configure'):      # Net F/T: READCALINFO and the RDT rate
                backend.configure()
        except (BackendFault, OSError, ValueError) as exc:
            raise ParameterError(f'daq_node: backend {self.backend_name} failed to start: {exc}') from exc
        self.saturation = SaturationMonitor(
            np.where(np.isfinite(backend.rated_max), backend.rated_max, 1e300),
            p['saturation_fraction'], p['saturation_gauge_fraction'])
        self.diag.hardware_id = backend.serial or self.backend_name
        fs_device = float(backend.sample_rate_hz)           # the box's own rate (Net F/T)
        self._wrench_rate = FrequencyStatus(FrequencyBounds(fs_device, fs_device), time.monotonic())
        self.backend = backend
        self._streams_started = 0
        self.get_logger().info(f'{self.backend_name} backend configured: sensor '
                               f'{backend.serial or "?"}, {backend.sample_rate_hz:g} Hz')

    def _start_streaming(self) -> None:
        """Start the device stream and the acquisition, publishing and live threads (activate)."""
        p = self._p
        try:
            if self.backend_name == 'netft' and self._streams_started:
                # a second activate: the box's new stream restarts rdt_sequence at 1, so it is
                # placed on the host clock afresh, as after a dropped link
                self.backend.reconnect()
            else:
                self.backend.start()
        except (BackendFault, OSError, ValueError) as exc:
            raise ParameterError(f'daq_node: backend {self.backend_name} failed to start: {exc}') from exc
        fs = self.backend.sample_rate_hz        # Net F/T: the box's RDT rate
        self.read_samples = max(1, int(round(fs / p['read_rate_hz'])))
        self.block_samples = max(self.read_samples, int(round(fs / p['block_rate_hz'])))
        self.ring: BlockRing = BlockRing(max(1, int(p['publish_buffer_s'] * fs)))
        self._last_index = None                 # a new stream, not a gap
        self._rate_hist.clear()
        self._status_periods = 0
        self._dropped_prev = 0
        self._stop = threading.Event()          # acquisition
        self._thread = threading.Thread(target=self._acquire, name='daq-acquire', daemon=True)
        self._publisher = RingDrainer(self.ring, lambda item: self._publish_block(*item), 'daq-publish',
                                      lambda exc: self.get_logger().error(f'publishing failed: {exc!r}'))
        # /ft/wrench has its own thread and a 1 s drop-oldest ring: a viewer that stalls the
        # per-sample writer (a SIGSTOPped best-effort reader slows Fast DDS's shared-memory
        # push to ~200 messages/s) costs the viewers samples, never the lossless blocks
        self.live_ring: BlockRing = BlockRing(max(1, int(fs)))
        self._live = RingDrainer(self.live_ring, lambda item: self._publish_samples(*item), 'daq-live',
                                 lambda exc: self.get_logger().error(f'/ft/wrench publishing failed: {exc!r}'))
        self.live_published = 0
        self._live.start()
        self._publisher.start()
        self._thread.start()
        self.streaming = True
        self._streams_started += 1
        self.get_logger().info(
            f'{self.backend_name} backend streaming {fs:g} Hz, '
            f'sensor {self.backend.serial or "?"}, frame {self.frame_id}')

    def release(self) -> None:
        """Stop streaming if it runs and let the device go (cleanup, a failed autostart)."""
        self._stop_streaming()
        self.backend = None

    def _leave(self) -> None:
        self.exit_requested = True        # run() leaves through safe_shutdown

    # ---- parameters -------------------------------------------------------------------
    def _declare_parameters(self) -> dict:
        d = {}
        d['backend'] = declare(self, 'backend', 'sim', 'F/T source: sim | nidaqmx | netft',
                               choices=BACKENDS, read_only=True)
        d['sample_rate_hz'] = declare(self, 'sample_rate_hz', DEFAULT_SAMPLE_RATE_HZ,
                                      'Sample rate [Hz] (the paper: 9000; Net F/T: the box\'s '
                                      'comrdtrate, a different value is refused)',
                                      range=(1.0, 100000.0), read_only=True)
        d['block_rate_hz'] = declare(self, 'block_rate_hz', 10.0,
                                     'WrenchBlocks published per second',
                                     range=(1.0, 200.0), read_only=True)
        d['read_rate_hz'] = declare(self, 'read_rate_hz', 0.0,
                                    'Device reads per second: a sample waits up to one read '
                                    'period before /ft/wrench carries it (latency); at least '
                                    'block_rate_hz; 0 = max(33, block_rate_hz)',
                                    range=(0.0, 200.0), read_only=True)
        if d['read_rate_hz'] == 0.0:
            # 33 reads/s: p99 stamp-to-subscriber 35-48 ms at 9 kHz and no more CPU than one read
            # per block (10/s); 50 reads/s is faster (p99 25 ms) but costs 5-15 % more CPU end to
            # end (node and subscriber: per-burst DDS work). bench_daq_throughput measures both.
            d['read_rate_hz'] = max(DEFAULT_READ_RATE_HZ, d['block_rate_hz'])
        d['cal_file'] = declare(self, 'cal_file', '',
                                'ATI .cal file of the sensor (required for nidaqmx; gives rated '
                                'ranges and serial for all backends)', read_only=True)
        d['tare_samples'] = declare(self, 'tare_samples', 4500,
                                    'Samples averaged by ~/tare', range=(1, 10_000_000), read_only=False)
        d['tare_settle_s'] = declare(self, 'tare_settle_s', 0.0,
                                     '~/tare averages only samples stamped at least this long '
                                     'after the request', range=(0.0, 600.0), read_only=False)
        d['tare_not_before_ns'] = declare(self, 'tare_not_before_ns', 0,
                                          '~/tare averages only samples stamped at or after this '
                                          'time [ns since the epoch] (the rig settled); 0 = unused',
                                          range=(0, 2**63 - 1), read_only=False)
        d['tare_timeout_s'] = declare(self, 'tare_timeout_s', 0.0,
                                      '~/tare gives up (refuses) after this long without enough '
                                      'settled samples; 0 = 3x the tare window + 5 s',
                                      range=(0.0, 3600.0), read_only=False)
        d['min_rate_fraction'] = declare(self, 'min_rate_fraction', 0.5,
                                         '/ft/status ok = false and /diagnostics ERROR while the '
                                         'published rate is below this fraction of sample_rate_hz',
                                         range=(0.0, 1.0), read_only=False)
        d['cpu_nice'] = declare(self, 'cpu_nice', -5,
                                'Nice value asked for every thread of this node at start, so that '
                                'a busy viewer cannot starve acquisition of CPU (needs CAP_SYS_NICE '
                                'or limits.conf "nice"; refused: a warning and /diagnostics say so)',
                                range=(-20, 0), read_only=True)
        d['publish_buffer_s'] = declare(self, 'publish_buffer_s', 60.0,
                                        'Seconds of samples acquisition holds for the publishing '
                                        'thread (then the oldest are dropped and counted)',
                                        range=(0.1, 600.0), read_only=True)
        d['saturation_fraction'] = declare(self, 'saturation_fraction', 0.8,
                                           'Fraction of the rated range above which an axis is '
                                           'saturated', range=(0.05, 1.0), read_only=True)
        d['saturation_gauge_fraction'] = declare(self, 'saturation_gauge_fraction', 0.95,
                                                 'Fraction of the input range above which a gauge '
                                                 'voltage is saturated (nidaqmx)',
                                                 range=(0.05, 1.0), read_only=True)
        d['seed'] = declare(self, 'seed', 0, 'Seed of the sim backend (noise, drift)',
                            range=(0, 2**31 - 1), read_only=True)
        d['frame_id'] = declare(self, 'frame_id', topics.FT_FRAME, 'frame_id of the wrench stamps',
                                read_only=True)
        d['netft.host'] = declare(self, 'netft.host', '', 'Net F/T address (required for '
                                  'backend netft: the box\'s IP, e.g. the lab rig file\'s)',
                                  read_only=True)
        d['netft.port'] = declare(self, 'netft.port', 49152, 'Net F/T RDT UDP port',
                                  range=(1, 65535), read_only=True)
        d['netft.counts_per_force'] = declare(self, 'netft.counts_per_force', 0.0,
                                              'Net F/T counts per N; 0 = read from the box '
                                              '(TCP READCALINFO)', range=(0.0, 1e12), read_only=True)
        d['netft.counts_per_torque'] = declare(self, 'netft.counts_per_torque', 0.0,
                                               'Net F/T counts per N m; 0 = read from the box',
                                               range=(0.0, 1e12), read_only=True)
        d['netft.rdt_rate_hz'] = declare(self, 'netft.rdt_rate_hz', 0.0,
                                         'Net F/T RDT output rate [Hz]; 0 = read from the box '
                                         '(netftapi2.xml comrdtrate)', range=(0.0, 7000.0),
                                         read_only=True)
        d['netft.calinfo_port'] = declare(self, 'netft.calinfo_port', 49151,
                                          'Net F/T TCP command port (READCALINFO)',
                                          range=(1, 65535), read_only=True)
        d['netft.http_port'] = declare(self, 'netft.http_port', 80,
                                       'Net F/T web server port (netftapi2.xml)',
                                       range=(1, 65535), read_only=True)
        d['nidaqmx.device'] = declare(self, 'nidaqmx.device', 'Dev1', 'DAQmx device name',
                                      read_only=True)
        d['nidaqmx.channels'] = declare(self, 'nidaqmx.channels', 'ai0:5',
                                        'Six AI channels, gauges G0..G5', read_only=True)
        d['nidaqmx.terminal_config'] = declare(self, 'nidaqmx.terminal_config', 'differential',
                                               'AI terminal configuration',
                                               choices=tuple(TERMINAL_CONFIG_NAMES), read_only=True)
        d['nidaqmx.range_v'] = declare(self, 'nidaqmx.range_v', 0.0,
                                       'AI input range +-V; 0 = +-OutputRange/2 of the .cal '
                                       '(OutputRange is the span)', range=(0.0, 10.0),
                                       read_only=True)
        d['nidaqmx.trigger_channel'] = declare(
            self, 'nidaqmx.trigger_channel', '', 'Analog input recorded as the hardware trigger '
            '(the Galil output the lab wires to ai6; "" = none), e.g. ai6', read_only=True)
        d['pitot.channel'] = declare(self, 'pitot.channel', '', 'Analog input of the pitot '
                                     'pressure transducer (e.g. ai7; "" = none): published as '
                                     '/tunnel/dynamic_pressure', read_only=True)
        d['pitot.pa_per_v'] = declare(self, 'pitot.pa_per_v', 100.0, 'Pitot transducer '
                                      'calibration [Pa per V] (q = pa_per_v (V - zero))',
                                      range=(1e-6, 1e7), read_only=True)
        d['pitot.zero_v'] = declare(self, 'pitot.zero_v', 0.0, 'Pitot zero [V] until the first '
                                    'wind-off tare (each wind-off tare re-zeroes it)',
                                    range=(-10.0, 10.0), read_only=True)
        d['clock.model'] = declare(self, 'clock.model', True, 'Map the device sample clock onto '
                                   'the host timeline with the clock model (false: naive start '
                                   'reading + index / rate; for diagnosis and tests only)',
                                   read_only=True)
        d['clock.window_s'] = declare(self, 'clock.window_s', 300.0, 'Clock model: sliding '
                                      'window of the arrival envelope fit [s]', range=(10.0, 7200.0),
                                      read_only=True)
        d['clock.max_drift_ppm'] = declare(self, 'clock.max_drift_ppm', 500.0, 'A fitted device '
                                           'clock drift beyond this is a WARN [ppm]',
                                           range=(1.0, 1e5), read_only=True)
        d['clock.max_slew_ppm'] = declare(self, 'clock.max_slew_ppm', 5000.0, 'Fastest rate at '
                                          'which the stamps slew onto a corrected mapping [ppm]',
                                          range=(10.0, 1e5), read_only=True)
        d['clock.step_threshold_s'] = declare(self, 'clock.step_threshold_s', 0.25, 'A block '
                                              'arriving this far off the clock fit (for 1 s) is '
                                              'a host clock step [s]', range=(0.01, 3600.0),
                                              read_only=True)
        d['sim.clock_drift_ppm'] = declare(self, 'sim.clock_drift_ppm', 0.0, 'Sim: the device '
                                           'crystal runs this fast [ppm]', range=(-50000.0, 50000.0),
                                           read_only=True)
        d['sim.clock_start_latency_s'] = declare(self, 'sim.clock_start_latency_s', 0.0,
                                                 'Sim: the host clock read at start is this late [s]',
                                                 range=(0.0, 10.0), read_only=True)
        d['sim.delivery_jitter_s'] = declare(self, 'sim.delivery_jitter_s', 0.0, 'Sim: blocks '
                                             'arrive up to this long (uniform) after their last '
                                             'sample [s]', range=(0.0, 1.0), read_only=True)
        d['sim.stroke_phase_offset_deg'] = declare(
            self, 'sim.stroke_phase_offset_deg', 0.0, 'Sim (hidden from the analysis, for the '
            'phase calibration): the true top of stroke comes this many degrees of phase after '
            'the phase the motor reports', range=(-360.0, 360.0), read_only=True)
        d['sim.wind_wander_fraction'] = declare(
            self, 'sim.wind_wander_fraction', 0.0015, 'Sim, with a sim pitot (pitot.channel): rms of '
            'the slow wander of the modelled fan\'s mean speed (flap_common.wind_unsteadiness)',
            range=(0.0, 0.05), read_only=True)
        d['sim.trigger'] = declare(self, 'sim.trigger', False, 'Sim: record a trigger input, '
                                   'high (5 V) from each trial START to its END, as the lab\'s '
                                   'Galil output on ai6', read_only=True)
        d['publish_samples'] = declare(self, 'publish_samples', True,
                                       'Publish every sample on /ft/wrench (false: blocks only, '
                                       'for rates beyond what per-sample messages sustain)',
                                       read_only=True)
        d['sim.wings_attached'] = declare(self, 'sim.wings_attached', True,
                                          'Sim rig: wings on (false = body-only replicate)',
                                          read_only=False)
        d['sim.body_config'] = declare(self, 'sim.body_config', 'half',
                                       'Sim rig body configuration', choices=BODY_CONFIGS,
                                       read_only=False)
        d['sim.sensor_rpy_rad'] = declare(self, 'sim.sensor_rpy_rad', [0.0, 0.0, 0.0],
                                          'Sim rig: orientation of the load cell axes in the body '
                                          '(roll, pitch, yaw; R = Rz Ry Rx); /ft/wrench is in the '
                                          'sensor axes', read_only=True)
        rpy = list(d['sim.sensor_rpy_rad'])
        if len(rpy) != 3 or not all(math.isfinite(float(v)) for v in rpy):
            raise ParameterError(f"daq_node: parameter 'sim.sensor_rpy_rad'={rpy} must be three "
                                 'finite angles [rad] (roll, pitch, yaw)')
        if not d['frame_id'].strip():
            raise ParameterError("daq_node: parameter 'frame_id' is empty; use ft_sensor")
        fs = d['sample_rate_hz']
        if d['read_rate_hz'] < d['block_rate_hz']:
            raise ParameterError(f"daq_node: read_rate_hz={d['read_rate_hz']} is below "
                                 f"block_rate_hz={d['block_rate_hz']}; a WrenchBlock is made of "
                                 'whole reads: raise read_rate_hz or lower block_rate_hz')
        if d['read_rate_hz'] > fs:
            raise ParameterError(f"daq_node: read_rate_hz={d['read_rate_hz']} exceeds "
                                 f'sample_rate_hz={fs}; a read holds at least one sample')
        if d['block_rate_hz'] > fs:
            raise ParameterError(f"daq_node: block_rate_hz={d['block_rate_hz']} exceeds "
                                 f'sample_rate_hz={fs}; a block holds at least one sample')
        if d['backend'] == 'netft' and not d['netft.host'].strip():
            raise ParameterError("daq_node: backend netft needs netft.host, the Net F/T box's "
                                 'address (its web page / the rig file): there is no default')
        if d['pitot.channel'] and d['backend'] == 'netft':
            raise ParameterError("daq_node: pitot.channel needs an analog input of the F/T DAQ "
                                 '(backend nidaqmx or sim); the Net F/T box has none')
        if d['backend'] == 'nidaqmx':
            for key in ('nidaqmx.trigger_channel', 'pitot.channel'):
                if d[key] and not d[key].strip().lower().startswith('ai'):
                    raise ParameterError(f"daq_node: parameter '{key}'={d[key]!r} must be an "
                                         'analog input of the device, e.g. ai6')
            if d['nidaqmx.trigger_channel'] and d['nidaqmx.trigger_channel'] == d['pitot.channel']:
                raise ParameterError('daq_node: nidaqmx.trigger_channel and pitot.channel are the '
                                     f"same input {d['pitot.channel']!r}")
        if d['backend'] == 'nidaqmx' and not d['cal_file']:
            raise ParameterError('daq_node: backend nidaqmx needs cal_file (the sensor\'s ATI .cal '
                                 'file) to turn gauge volts into forces')
        self.calibration = None
        self.cal_file = d['cal_file']        # in /diagnostics: where the data came from (issue 26)
        if d['cal_file']:
            try:
                self.calibration = load_calibration(d['cal_file'])
            except CalibrationError as exc:
                raise ParameterError(f"daq_node: parameter 'cal_file': {exc}") from exc
        return d

    def _make_backend(self, p: dict) -> Backend:
        fs, br = p['sample_rate_hz'], p['read_rate_hz']     # the backend reads at read_rate_hz
        rated = self.calibration.rated_max if self.calibration else GAMMA_SI_65_5_MAX
        serial = self.calibration.serial if self.calibration else ''
        if p['backend'] == 'sim':
            from flap_daq.backends.sim import SimBackend
            return SimBackend(fs, br, seed=p['seed'], rig=Rig(), rated_max=rated,
                              serial=serial or 'SIM-GAMMA', wings_attached=p['sim.wings_attached'],
                              body_config=p['sim.body_config'],
                              sensor_rpy_rad=tuple(float(v) for v in p['sim.sensor_rpy_rad']),
                              clock_drift_ppm=p['sim.clock_drift_ppm'],
                              clock_start_latency_s=p['sim.clock_start_latency_s'],
                              delivery_jitter_s=p['sim.delivery_jitter_s'],
                              stroke_phase_offset_deg=p['sim.stroke_phase_offset_deg'],
                              trigger=p['sim.trigger'],
                              pitot_v_per_pa=(1.0 / p['pitot.pa_per_v']) if p['pitot.channel'] else 0.0,
                              pitot_zero_v=SIM_PITOT_ZERO_V,
                              wind_unsteadiness=WindUnsteadiness(p['sim.wind_wander_fraction'], p['seed']))
        if p['backend'] == 'netft':
            from flap_daq.backends.netft import NetFTBackend
            asked = p['netft.rdt_rate_hz'] or (p['sample_rate_hz'] if p['sample_rate_hz']
                                               != DEFAULT_SAMPLE_RATE_HZ else 0.0)
            if p['netft.rdt_rate_hz'] and p['sample_rate_hz'] != DEFAULT_SAMPLE_RATE_HZ and \
                    p['sample_rate_hz'] != p['netft.rdt_rate_hz']:
                raise ParameterError(f"daq_node: sample_rate_hz={p['sample_rate_hz']} and "
                                     f"netft.rdt_rate_hz={p['netft.rdt_rate_hz']} disagree; give one")
            return NetFTBackend(p['netft.host'], p['netft.port'],
                                asked or None,
                                p['netft.counts_per_force'] or None,
                                p['netft.counts_per_torque'] or None,
                                rated_max=rated, serial=serial, block_rate_hz=br,
                                calinfo_port=p['netft.calinfo_port'],
                                http_port=p['netft.http_port'])
        from flap_daq.backends.nidaqmx_backend import NidaqmxBackend
        return NidaqmxBackend(self.calibration, p['nidaqmx.device'], p['nidaqmx.channels'], fs, br,
                              range_v=p['nidaqmx.range_v'],
                              terminal_config=p['nidaqmx.terminal_config'],
                              aux_channels={k: v for k, v in (
                                  ('trigger', p['nidaqmx.trigger_channel'].strip()),
                                  ('pitot', p['pitot.channel'].strip())) if v})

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
            elif prm.name == 'tare_settle_s':
                self.tare_settle_s = float(prm.value)
            elif prm.name == 'tare_timeout_s':
                self.tare_timeout_s = float(prm.value)
            elif prm.name == 'tare_not_before_ns':
                self.tare_not_before_ns = int(prm.value)
            elif prm.name == 'min_rate_fraction':
                self.min_rate_fraction = float(prm.value)
        if self.backend_name == 'sim':
            if self.backend is None:      # unconfigured: configure reads the parameters
                return SetParametersResult(successful=True)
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
        if self.backend_name == 'sim' and self.backend is not None:
            from flap_daq.backends.sim import WingSample
            self.backend.add_wing_state(WingSample(
                stamp_to_ns(msg.header.stamp), msg.phase_rad, msg.frequency_hz,
                msg.frequency_rate_hzps, msg.amplitude_rad or math.pi / 6,
                msg.kinematics or 'sinusoid', msg.pitch_rad, msg.frequency_setpoint_hz))

    def _on_trial_event(self, msg: TrialEvent) -> None:
        if self.backend is None:
            return
        if msg.event == TrialEvent.START:
            self.backend.set_trigger(True, stamp_to_ns(msg.header.stamp))
        else:
            self.backend.set_trigger(False, stamp_to_ns(msg.header.stamp))

    def _on_tunnel(self, msg: TunnelState) -> None:
        self._tunnel = (msg, time.monotonic())
        if self.backend_name == 'sim' and self.backend is not None:
            own_pitot = self.pitot is not None and msg.wind_speed_source == 'pitot'
            self.backend.set_tunnel(msg.wind_speed_mps, msg.air_density_kgpm3 or 1.204,
                                    msg.wind_speed_setpoint_mps if own_pitot else None,
                                    stamp_to_ns(msg.header.stamp))

    # ---- acquisition thread -------------------------------------------------------------
    def _acquire(self) -> None:
        backend = self.backend            # release() drops the node's reference after the join
        while not self._stop.is_set():
            try:
                block = backend.read_block(timeout_s=0.5)
            except BackendFault as exc:
                # health says ERROR on the next status; no DDS traffic from this thread
                self.get_logger().error(f'F/T backend fault: {exc}')
                self._stop.wait(1.0)
                if self._stop.is_set():
                    break
                try:
                    backend.restart()
                except Exception as exc2:  # keep trying; the fault is on /diagnostics
                    backend.health.fault(f'restart failed: {exc2}')
                continue
            except Exception as exc:   # a bug must not silently stop the stream
                backend.health.fault(f'acquisition error: {exc!r}')
                self.get_logger().error(f'acquisition error: {exc!r}')
                self._stop.wait(0.5)
                continue
            if block is None or len(block) == 0:
                continue
            self._ingest(block)

    def _ingest(self, block: Block) -> None:
        """Acquisition side: tare, saturation, offsets, then hand the block to the ring."""
        raw = block.data
        stamps = block.stamps_ns()
        tare = self._tare
        if tare is not None:
            if self.pitot is not None and block.aux and 'pitot' in block.aux:
                self.pitot.feed_tare(tare, block.aux['pitot'], stamps)   # the same samples
            tare.feed(raw, stamps)
        self.saturation.update(raw, block.gauge_fraction)
        with self._offsets_lock:
            tared = raw - self.offsets
        if self._last_index is not None and block.first_index != self._last_index:
            self.stream_gaps += 1
        self._last_index = block.first_index + len(block)
        self.samples_acquired += len(block)
        # the ring holds the tared samples only (the raw ones are not needed any more)
        slim = Block(block.first_index, block.t0_ns, block.sample_rate_hz, tared,
                     stamp_rate_hz=block.host_rate_hz, aux=block.aux)
        clock = self.backend.clock
        if clock is not None:
            for ev in clock.pop_events():    # into the bag via /ft/status and /diagnostics
                self.clock_event = ev.message
                self._clock_warn, self._clock_warn_until = ev.message, time.monotonic() + 60.0
                if ev.kind == 'drift_ok':
                    self._clock_warn_until = 0.0
        self.ring.put((slim, stamps, tared), len(block))

    def _publish_samples(self, stamps: np.ndarray, tared: np.ndarray) -> None:
        """The live /ft/wrench (its own thread): every sample of a read, pre-serialised."""
        # one handle hold per read, not per sample: Publisher.publish re-enters the handle and
        # type-checks each of the 9000 messages/s (about half its Python cost); the saving pays
        # for the per-read work of faster reads (bench_daq_throughput prints both paths)
        handle = self.pub_wrench.handle
        with handle:
            for raw_msg in self.encoder.encode(stamps, tared):
                handle.publish_raw(raw_msg)
        self.live_published += len(stamps)

    def _publish_block(self, block: Block, stamps: np.ndarray, tared: np.ndarray) -> None:
        """The read to the live /ft/wrench ring (latency), and into the WrenchBlock being assembled."""
        if self.publish_samples:
            self.live_ring.put((stamps, tared), len(block))
        if block.aux and (self.pub_analog is not None or self.pub_q is not None):
            self._publish_aux(block, stamps)
        parts = self._block_parts
        if parts and (parts[-1][0].first_index + len(parts[-1][0]) != block.first_index
                      or parts[-1][0].host_rate_hz != block.host_rate_hz):
            # a WrenchBlock holds contiguous samples of one clock segment only (one stamp rule)
            self._flush_block()
            parts = self._block_parts
        parts.append((block, stamps, tared))
        self._block_held += len(block)
        if self._block_held >= self.block_samples - self.read_samples // 2:
            self._flush_block()
        self.samples_total += len(block)
        if time.time_ns() - int(stamps[-1]) > self._late_ns:
            self.late_blocks += 1

    def _flush_block(self) -> None:
        parts, self._block_parts, self._block_held = self._block_parts, [], 0
        if not parts:
            return
        first, stamps = parts[0][0], parts[0][1]
        tared = parts[0][2] if len(parts) == 1 else np.concatenate([t for _, _, t in parts])
        msg = WrenchBlock()
        msg.header.frame_id = self.frame_id
        sec, nsec = ns_to_sec_nanosec(int(stamps[0]))
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
        msg.sample_rate_hz = float(first.host_rate_hz)
        msg.device_rate_hz = float(first.sample_rate_hz)
        msg.first_index = int(first.first_index)
        cols = np.ascontiguousarray(tared.T)
        msg.fx, msg.fy, msg.fz, msg.tx, msg.ty, msg.tz = (array.array('d', c.tobytes()) for c in cols)
        self.pub_block.publish(msg)

    def _publish_aux(self, block: Block, stamps: np.ndarray) -> None:
        """The trigger / pitot volts of a read (/ft/analog) and its dynamic pressure."""
        names = [n for n in ('trigger', 'pitot') if n in block.aux]
        if self.pub_analog is not None and names:
            msg = AnalogBlock()
            msg.header.frame_id = self.frame_id
            msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(int(stamps[0]))
            msg.sample_rate_hz = float(block.host_rate_hz)
            msg.device_rate_hz = float(block.sample_rate_hz)
            msg.first_index = int(block.first_index)
            msg.channels = [f'{n}:{self.trigger_channel if n == "trigger" else self.pitot.channel}'
                            for n in names]
            v = np.column_stack([block.aux[n] for n in names]).astype(np.float32)
            msg.volts = array.array('f', v.tobytes())
            self.pub_analog.publish(msg)
        if self.pub_q is not None and 'pitot' in block.aux:
            q = FluidPressure()
            q.header.frame_id = 'pitot'
            mid = int(stamps[len(stamps) // 2])      # the read's samples' own time
            q.header.stamp.sec, q.header.stamp.nanosec = ns_to_sec_nanosec(mid)
            q.fluid_pressure = self.pitot.pressure_pa(block.aux['pitot'])
            q.variance = 0.0
            self.pub_q.publish(q)

    # ---- tare -------------------------------------------------------------------------
    @property
    def _wind_on(self) -> Optional[bool]:
        """The latest /tunnel/state says the wind is on (None: no state heard)."""
        snap = self._tunnel_snapshot()
        return None if snap is None else snap.wind_on

    def _tunnel_snapshot(self) -> Optional[TunnelSnapshot]:
        if self._tunnel is None:
            return None
        msg, at = self._tunnel
        return TunnelSnapshot(msg.wind_speed_setpoint_mps, msg.wind_speed_mps, msg.wind_speed_source,
                              time.monotonic() - at)

    def _on_tare(self, request, response):
        if not self.streaming:
            response.success, response.message = False, 'refused: ' + inactive_refusal(self)
            self.get_logger().warning(f'tare {response.message}')
            return response
        reason = tare_refusal(self._motor, self.saturation.saturated) or wind_refusal(self._tunnel_snapshot())
        if reason is None:
            # only settled data: stamped after the request (+ tare_settle_s) and after the
            # settle stamp the sweep may have set
            not_before = max(time.time_ns() + int(self.tare_settle_s * 1e9), self.tare_not_before_ns)
            collector = TareCollector(self.tare_samples, not_before)
            wait_s = max(0.0, (not_before - time.time_ns()) / 1e9)
            timeout = wait_s + (self.tare_timeout_s or
                                self.tare_samples / self.backend.sample_rate_hz * 3 + 5.0)
            if wait_s > 600.0:
                reason = (f'refused: the settle stamp tare_not_before_ns is {wait_s:.0f} s in the '
                          'future; set it to when the rig settled (ns since the epoch) or 0')
                done = False
            else:
                self._tare = collector
                done = collector.wait(timeout)
                self._tare = None
            if reason is not None:
                pass
            elif not done:
                reason = (f'refused: only {collector.count} of {self.tare_samples} samples stamped '
                          f'after the settle time arrived in {timeout:.1f} s; is the backend '
                          'streaming? (see /diagnostics); tare again')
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
        pitot_note = ''
        if self.pitot is not None:
            if self.pitot.tared(collector, self._wind_on):
                pitot_note = f'; pitot zeroed at {self.pitot.zero_v:.5f} V'
            else:
                pitot_note = ('; pitot zero kept (' + ('wind on' if self._wind_on else
                              'no /tunnel/state heard yet') + f'): {self.pitot.zero_v:.5f} V')
        self._publish_offsets()
        response.success = True
        response.message = 'tared over {} samples from t={} ns: {}'.format(
            self.tare_samples, collector.first_ns,
            ', '.join(f'{a}={v:.6g}' for a, v in zip(AXES, offsets))) + pitot_note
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
    def _rate(self) -> float:
        """Published samples per second over the last ``_rate_window_s``."""
        now, total = time.monotonic(), self.samples_total
        hist = self._rate_hist
        hist.append((now, total))
        while len(hist) > 2 and now - hist[1][0] >= self._rate_window_s:
            hist.popleft()
        t0, n0 = hist[0]
        return (total - n0) / (now - t0) if now > t0 else 0.0

    def _publish_status(self) -> None:
        if not self.streaming:        # nothing streams: /diagnostics says why, /ft/status waits
            state = state_label(self)
            text = f'{state}: ' + ('not connected' if self.backend is None else 'not streaming')
            if self.lifecycle_error:
                text += f' ({self.lifecycle_error})'
            self.diag.publish('F/T acquisition', ERROR if self.lifecycle_error else WARN, text,
                              {'backend': self.backend_name, 'lifecycle_state': state,
                               'samples_acquired': self.samples_acquired,
                               'samples_total': self.samples_total})
            return
        rate = self._rate()
        self._status_periods += 1
        load = self.saturation.take_period()
        gauge = self.saturation.take_gauge_period()
        h = self.backend.health
        fs = float(self.backend.sample_rate_hz)
        # the first period after start has no full window yet
        slow = self._status_periods > 1 and rate < self.min_rate_fraction * fs
        dropped = self.ring.dropped_samples
        dropping = dropped > self._dropped_prev        # samples lost to a stalled publisher now
        self._dropped_prev = dropped
        ok = bool(h.ok) and not slow and not dropping
        text = h.message
        if h.ok and (slow or dropping):
            text = (f'effective rate {rate:.0f} Hz' +
                    (f' is below {self.min_rate_fraction:.0%} of {fs:g} Hz' if slow else '') +
                    (' and' if slow and dropping else '') +
                    (' samples dropped for publishing' if dropping else '') +
                    f' (acquired {self.samples_acquired}, published {self.samples_total}, '
                    f'dropped for publishing {dropped}): the lossless stream is falling behind '
                    '(CPU starvation, or a stalled /ft/wrench_block reader)')
        msg = DaqStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.backend = self.backend_name
        msg.sensor_serial = self.backend.serial
        msg.sample_rate_hz = fs
        msg.effective_rate_hz = float(rate)
        msg.samples_total = int(self.samples_total)
        msg.samples_dropped = int(h.samples_dropped)
        msg.saturated = bool(self.saturation.saturated)
        msg.load_fraction = [float(min(v, 1e9)) for v in load]
        msg.ok = ok
        msg.message = text
        msg.min_rate_fraction = float(self.min_rate_fraction)
        msg.samples_acquired = int(self.samples_acquired)
        msg.samples_publish_dropped = int(self.ring.dropped_samples)
        msg.samples_duplicate = int(h.samples_duplicate)
        msg.overruns = int(h.overruns)
        msg.stream_gaps = int(self.stream_gaps)
        msg.gauge_saturated = bool(self.saturation.saturated_gauges)
        msg.gauge_fraction = [float(v) for v in gauge]
        msg.sensor_status = int(h.last_status) & 0xFFFFFFFF
        msg.status_errors = int(h.status_errors)
        cs = self.backend.clock.status() if self.backend.clock is not None else None
        if cs is not None:
            msg.clock_drift_ppm, msg.clock_offset_s = float(cs.drift_ppm), float(cs.offset_s)
            msg.clock_latency_s, msg.clock_residual_s = float(cs.latency_s), float(cs.residual_s)
            msg.clock_slew_s, msg.clock_steps = float(cs.slew_s), int(cs.steps)
            msg.measured_rate_hz = fs * (1.0 + cs.drift_ppm * 1e-6) if math.isfinite(cs.drift_ppm) \
                else math.nan
        msg.clock_model = bool(self.backend.clock_options.get('enabled', True))
        msg.clock_event = self.clock_event
        msg.trigger_channel = self.trigger_channel
        msg.pitot_channel = self.pitot.channel if self.pitot else ''
        self.pub_status.publish(msg)
        level = OK
        if not ok:
            level = ERROR
        elif self.saturation.saturated:
            level, text = WARN, 'saturated: ' + self.saturation.describe()
        elif np.any(load > self.saturation.fraction) or np.any(gauge >= self.saturation.gauge_fraction):
            level, text = WARN, 'an axis or gauge exceeded its saturation fraction in the last period'
        elif time.monotonic() < self._clock_warn_until:
            level, text = WARN, self._clock_warn
        elif not msg.clock_model:
            level, text = WARN, ('clock.model is off: stamps are the start reading + index / rate '
                                 'and drift with the device clock')
        self._publish_diag(level, text, rate=rate, load=load, clock=cs)
        self._wrench_rate.set_total(self.samples_total)
        self.diag.publish(f'{topics.FT_WRENCH} topic status', *self._wrench_rate.status(time.monotonic()))

    def _publish_diag(self, level: int, text: str, rate: float = math.nan,
                      load: Optional[np.ndarray] = None, clock=None) -> None:
        h = self.backend.health
        values = {
            'lifecycle_state': state_label(self),
            'backend': self.backend_name, 'sample_rate_hz': self.backend.sample_rate_hz,
            'effective_rate_hz': f'{rate:.1f}', 'min_rate_fraction': self.min_rate_fraction,
            'samples_acquired': self.samples_acquired, 'samples_total': self.samples_total,
            'samples_dropped': h.samples_dropped,
            'samples_publish_dropped': self.ring.dropped_samples,
            'live_samples_published': self.live_published,
            'live_samples_dropped': self.live_ring.dropped_samples,
            'samples_duplicate': h.samples_duplicate, 'overruns': h.overruns,
            'sensor_status': f'0x{h.last_status:08x}', 'status_errors': h.status_errors,
            'stream_gaps': self.stream_gaps, 'late_blocks': self.late_blocks,
            'faults': h.faults, 'reconnects': h.reconnects,
            'saturated': self.saturation.saturated,
            'tare_offsets': ' '.join(f'{v:.6g}' for v in self.offsets),
            'sensor_serial': self.backend.serial, 'cal_file': getattr(self, 'cal_file', ''),
            'cpu_nice': self.priority.nice}
        if not self.priority.ok:
            values['cpu_priority'] = self.priority.error
        if load is not None:
            values['load_fraction'] = ' '.join(f'{v:.3f}' for v in load)
        if clock is not None:
            values.update({'clock_model': clock.enabled,
                           'clock_drift_ppm': f'{clock.drift_ppm:.2f}',
                           'clock_offset_s': f'{clock.offset_s:.6f}',
                           'clock_latency_s': f'{clock.latency_s:.6f}',
                           'clock_residual_s': f'{clock.residual_s:.6f}',
                           'clock_slew_s': f'{clock.slew_s:.6f}', 'clock_steps': clock.steps,
                           'clock_event': self.clock_event})
        if self.trigger_channel:
            values['trigger_channel'] = self.trigger_channel
        if self.pitot is not None:
            values.update(self.pitot.diagnostics())
        self.diag.publish('F/T acquisition', level, text, values)

    # ---- shutdown -------------------------------------------------------------------------
    def safe_shutdown(self, executor) -> None:
        """Stop acquisition, publish what the ring still holds (bounded), release the device."""
        self._stop_streaming()

    def _stop_streaming(self) -> None:
        """Stop acquisition and the device stream, publish the ring's backlog (deactivate)."""
        if not self.streaming:
            return
        self.streaming = False
        self._stop.set()
        self._thread.join(timeout=3.0)
        self.backend.stop()
        left = self._publisher.drain(self.drain_s)   # readers (the recorder) stop after us
        self._live.stop(1.0)                         # viewers: nothing to wait for
        if left:
            self.get_logger().warning(f'{left} acquired samples were not published before exit')
        if self._publisher.stop(3.0):
            try:
                self._flush_block()             # the last partial WrenchBlock
            except Exception:                   # the context may be gone already
                pass


def main(args=None) -> int:
    return run(DaqNode, args=args, multi_threaded=True)


if __name__ == '__main__':
    raise SystemExit(main())
