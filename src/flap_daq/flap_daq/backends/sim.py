"""Simulated rig backend: paced by the wall clock, physics from ``sim_rig``, a clock of its own.

The sim is a device with its own crystal: sample i is taken at true host time
``T(i) = T0 + i / (fs (1 + clock_drift_ppm 1e-6))`` (T0 = the host clock at start), its physics
(wing phase, tunnel, trigger) is computed at T(i), and a block is delivered ``delivery_jitter_s``
(uniform, per block) after its last sample was taken. The host clock read at start is
``clock_start_latency_s`` late, as a driver's start call that took that long. The samples are
stamped by the backend's clock model from their index and arrival only (as on hardware), so the
model has to recover T(i); with ``clock_drift_ppm`` 0 and no jitter the stamps are T(i) to the
model's precision. The wing phase of each sample is extrapolated from the latest wing state
whose stamp is <= T(i) (flap_common.kinematics), so it agrees with /motor/wingbeat.

Hidden from the graph: ``stroke_phase_offset_deg`` makes the phase-locked load (wings, gearbox)
behave as if the true top of stroke came that many degrees of phase *after* the phase the motor
reports: the physics uses ``phase_true = phase_reported - offset``. The trigger input (the lab's
Galil output on ai6) is high (5 V) between a trial's START and END stamps (``set_trigger``); the
pitot input is the volts of a transducer reading the sim tunnel's dynamic pressure.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from flap_common.frames import rotation_rpy as rpy_matrix, wrench_to_sensor as to_sensor_axes
from flap_common.rig import Rig
from flap_daq.backend import Backend, Block
from flap_daq.calibration import GAMMA_SI_65_5_MAX
from flap_daq.sim_rig import BODY_CONFIGS, RigPhysics, RigState
from flap_common.kinematics import extrapolate_ramp, theta_of_phase

from flap_common.fan_lag import FanLag
from flap_common.timeutil import NS
from flap_common.wind_unsteadiness import WindUnsteadiness


@dataclass(frozen=True)
class WingSample:
    """The part of a flap_msgs/WingState the sim needs (stamp in ns)."""

    stamp_ns: int
    phase_rad: float
    frequency_hz: float
    frequency_rate_hzps: float
    amplitude_rad: float
    kinematics: str
    pitch_rad: float
    frequency_setpoint_hz: Optional[float] = None   # where the ramp stops (None: no cap)


# Wings held at midstroke (theta = 0) when no motor has spoken yet.
IDLE_WING = WingSample(0, math.pi / 2, 0.0, 0.0, math.pi / 6, 'sinusoid', 0.0)


class SimBackend(Backend):
    """The embedded default: an idle wind-off rig until motor and tunnel states arrive."""

    name = 'sim'

    def __init__(self, sample_rate_hz: float, block_rate_hz: float, seed: int = 0,
                 rig: Rig = Rig(), wings_attached: bool = True, body_config: str = 'half',
                 rated_max: np.ndarray = GAMMA_SI_65_5_MAX, serial: str = 'SIM-GAMMA',
                 clock_ns: Callable[[], int] = time.time_ns, history_s: float = 2.0,
                 sensor_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 clock_drift_ppm: float = 0.0, clock_start_latency_s: float = 0.0,
                 delivery_jitter_s: float = 0.0, stroke_phase_offset_deg: float = 0.0,
                 trigger: bool = False, pitot_v_per_pa: float = 0.0,
                 pitot_zero_v: float = 0.0,
                 wind_unsteadiness: WindUnsteadiness = WindUnsteadiness()) -> None:
        super().__init__(sample_rate_hz, rated_max, serial)
        if not abs(clock_drift_ppm) < 1e5:
            raise ValueError(f'sim.clock_drift_ppm {clock_drift_ppm} is not a crystal\'s (|x| < 1e5)')
        self.device_rate_hz = float(sample_rate_hz) * (1.0 + clock_drift_ppm * 1e-6)
        self.start_latency_ns = int(round(clock_start_latency_s * NS))
        self.jitter_s = max(0.0, float(delivery_jitter_s))
        self._jitter_rng = np.random.default_rng([int(seed), 23])
        self._jitter_ns = 0
        self.phase_offset_rad = math.radians(stroke_phase_offset_deg)
        self.trigger = bool(trigger)
        self._trigger_windows: deque[list] = deque(maxlen=64)    # [start_ns, end_ns or None]
        self.pitot_v_per_pa, self.pitot_zero_v = float(pitot_v_per_pa), float(pitot_zero_v)
        # the load cell's axes in the body: the rig's loads (body frame) are measured as R^T F_b
        self.sensor_rotation = rpy_matrix(*sensor_rpy_rad)
        self._rotated = not np.array_equal(self.sensor_rotation, np.eye(3))
        self.block_rate_hz = float(block_rate_hz)
        self.physics = RigPhysics(rig, seed=seed)
        self.clock_ns = clock_ns
        self.set_config(wings_attached, body_config)
        self._wings: deque[WingSample] = deque()
        self._history_ns = int(history_s * NS)
        self._wind = (0.0, 1.204)
        self._fan = FanLag(tau_s=2.0)        # the modelled fan (pitot mode)
        self._fan_model = False
        self.wind_unsteadiness = wind_unsteadiness     # the modelled fan's air wanders (pitot mode)
        self._lock = threading.Lock()
        self._next_index = 0
        self.t0_ns = 0
        self._running = False

    # ---- inputs from the graph ------------------------------------------------------
    def set_config(self, wings_attached: bool, body_config: str) -> None:
        if body_config not in BODY_CONFIGS:
            raise ValueError(f'sim.body_config {body_config!r} is unknown; use one of {BODY_CONFIGS}')
        self.wings_attached = bool(wings_attached)
        self.body_config = body_config

    def add_wing_state(self, w: WingSample) -> None:
        with self._lock:
            if self._wings and w.stamp_ns < self._wings[-1].stamp_ns:
                return                                   # out of order: ignore
            self._wings.append(w)
            while len(self._wings) > 2 and self._wings[1].stamp_ns < w.stamp_ns - self._history_ns:
                self._wings.popleft()

    def set_trigger(self, high: bool, stamp_ns: int) -> None:
        """The Galil's trigger output as the lab wires it: high from a trial's START to its END."""
        with self._lock:
            if high:
                self._trigger_windows.append([int(stamp_ns), None])
            elif self._trigger_windows and self._trigger_windows[-1][1] is None:
                self._trigger_windows[-1][1] = int(stamp_ns)

    def trigger_volts(self, t_ns: np.ndarray) -> np.ndarray:
        with self._lock:
            wins = [tuple(w) for w in self._trigger_windows]
        v = np.zeros(t_ns.shape[0])
        for a, b in wins:
            v[(t_ns >= a) & ((t_ns < b) if b is not None else True)] = 5.0
        return v + self.physics.aux_noise(t_ns.shape[0])

    def set_tunnel(self, wind_speed_mps: float, air_density_kgpm3: float,
                   setpoint_mps: Optional[float] = None, t_ns: int = 0) -> None:
        """The tunnel's air. With ``setpoint_mps`` (the reported speed is this sim's own pitot,
        so it cannot drive the sim) the air follows the fan from the setpoint, first order with
        a 2 s time constant, and the pitot measures that."""
        if setpoint_mps is not None and math.isfinite(setpoint_mps):
            setpoint = max(0.0, float(setpoint_mps))
            if setpoint != self._fan.setpoint:
                self._fan.command(t_ns, setpoint)
            rho = air_density_kgpm3 if math.isfinite(air_density_kgpm3) and air_density_kgpm3 > 0 \
                else self._wind[1]
            self._wind = (self._wind[0], float(rho))
            self._fan_model = True
            return
        self._fan_model = False
        if math.isfinite(wind_speed_mps) and math.isfinite(air_density_kgpm3) and air_density_kgpm3 > 0:
            self._wind = (max(0.0, float(wind_speed_mps)), float(air_density_kgpm3))

    def _fan_speed(self, t_ns: int) -> float:
        return self._fan.speed(t_ns) * self.wind_unsteadiness.factor(t_ns)

    # ---- Backend ------------------------------------------------------------------------
    def start(self) -> None:
        self.t0_ns = int(self.clock_ns())          # true: the first sample is taken now
        self._next_index = 0
        self._running = True
        self._jitter_ns = self._draw_jitter()
        self.make_clock().start(self.t0_ns + self.start_latency_ns)   # what a driver would read
        self.health.good('simulated rig streaming')

    def stop(self) -> None:
        self._running = False

    def _draw_jitter(self) -> int:
        return int(self._jitter_rng.uniform(0.0, self.jitter_s) * NS) if self.jitter_s else 0

    def sample_time_ns(self, index: int) -> int:
        """True host time of sample ``index`` (the sim device's clock)."""
        return self.t0_ns + int(round(index * NS / self.device_rate_hz))

    def read_block(self, timeout_s: float) -> Optional[Block]:
        if not self._running:
            return None
        block_n = max(1, int(round(self.sample_rate_hz / self.block_rate_hz)))
        due_ns = self.sample_time_ns(self._next_index + block_n - 1) + self._jitter_ns
        wait = (due_ns - self.clock_ns()) / NS
        if wait > timeout_s:
            time.sleep(max(0.0, timeout_s))
            return None
        if wait > 0:
            time.sleep(wait)
        now = self.clock_ns()
        last = int(math.floor((now - self._jitter_ns - self.t0_ns) * self.device_rate_hz / NS))
        n = last - self._next_index + 1
        if n <= 0:
            return None
        block = self.generate(self._next_index, n, arrival_ns=int(self.clock_ns()))
        self._jitter_ns = self._draw_jitter()
        self._next_index += n
        with self.health.lock:
            self.health.samples_read += n
        return block

    # ---- physics --------------------------------------------------------------------
    def wing_kinematics(self, t_ns: np.ndarray):
        """theta, theta_dot, theta_ddot, phase, f, pitch at each sample time."""
        with self._lock:
            wings = list(self._wings) or [IDLE_WING]
        stamps = [w.stamp_ns for w in wings]
        n = t_ns.shape[0]
        theta = np.empty(n)
        dth = np.empty(n)
        ddth = np.empty(n)
        phase = np.empty(n)
        freq = np.empty(n)
        pitch = np.empty(n)
        # samples are sorted; split them by the wing state that governs each
        idx = np.searchsorted(np.asarray(stamps, dtype=np.int64), t_ns, side='right') - 1
        idx = np.maximum(idx, 0)
        h = 1e-4
        for j in ((idx[0],) if idx[0] == idx[-1] else np.unique(idx)):   # sorted: one state is common
            w = wings[int(j)]
            sel = idx == j
            dt = (t_ns[sel] - (w.stamp_ns if w is not IDLE_WING else t_ns[sel])) / NS
            ph, f, fdot = extrapolate_ramp(w.phase_rad, w.frequency_hz, w.frequency_rate_hzps, dt,
                                           w.frequency_setpoint_hz)
            if self.phase_offset_rad and w is not IDLE_WING:
                ph = ph - self.phase_offset_rad      # the true top of stroke comes later
            phdot = 2 * np.pi * f
            phddot = 2 * np.pi * fdot
            th0 = theta_of_phase(ph, w.amplitude_rad, w.kinematics)
            thp = theta_of_phase(ph + h, w.amplitude_rad, w.kinematics)
            thm = theta_of_phase(ph - h, w.amplitude_rad, w.kinematics)
            d1 = (thp - thm) / (2 * h)
            d2 = (thp - 2 * th0 + thm) / (h * h)
            theta[sel] = th0
            dth[sel] = d1 * phdot
            ddth[sel] = d2 * phdot ** 2 + d1 * phddot
            phase[sel] = ph
            freq[sel] = f
            pitch[sel] = w.pitch_rad
        return theta, dth, ddth, phase, freq, pitch

    def generate(self, first_index: int, n: int, arrival_ns: Optional[int] = None) -> Block:
        """Samples first_index .. first_index + n - 1 (deterministic given the inputs), their
        physics at their true host times, stamped by the clock model as arriving at
        ``arrival_ns`` (default: when the last one was taken)."""
        k = np.arange(first_index, first_index + n, dtype=np.float64)
        t_ns = self.t0_ns + np.round(k * (NS / self.device_rate_hz)).astype(np.int64)
        theta, dth, ddth, phase, freq, pitch = self.wing_kinematics(t_ns)
        wind, rho = self._wind
        if self._fan_model:
            wind = self._fan_speed(int(t_ns[-1]))
        state = RigState(theta, dth, ddth, phase, freq, pitch,
                         np.full(n, wind), np.full(n, rho))
        data = self.physics.measure(state, (t_ns - self.t0_ns) / NS + 60.0,
                                    self.wings_attached, self.body_config)
        if self._rotated:
            data = to_sensor_axes(data, self.sensor_rotation)
        aux = {}
        if self.trigger:
            aux['trigger'] = self.trigger_volts(t_ns)
        if self.pitot_v_per_pa:
            q = 0.5 * rho * wind * wind
            aux['pitot'] = self.pitot_zero_v + self.pitot_v_per_pa * q + self.physics.aux_noise(n)
        return self.stamped_block(first_index, data,
                                  int(t_ns[-1]) if arrival_ns is None else arrival_ns,
                                  aux=aux or None)
