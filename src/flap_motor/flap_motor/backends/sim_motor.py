"""Simulated wingbeat motor: stepper ramps through the exact phase integrator, wing kinematics
(sinusoid or four-bar) and any pitch arm (simulated or real). Its WingState feeds the DAQ simulator."""
from __future__ import annotations

from flap_motor.backends.base import MotorReading, PitchArm
from flap_common.kinematics import KINEMATICS, TWO_PI, midstroke_phases
from flap_motor.ramp import PhaseIntegrator


class SimMotor:
    """MotorBackend without hardware; parks the wings at midstroke when stopped."""

    def __init__(self, t_ns: int, kinematics: str, pitch: PitchArm) -> None:
        if kinematics not in KINEMATICS:
            raise ValueError(f'unknown kinematics {kinematics!r}; use one of {KINEMATICS}')
        self.kinematics = kinematics
        mids = midstroke_phases(kinematics)
        self._parks = tuple(p / TWO_PI for p in mids)
        self.integrator = PhaseIntegrator(t_ns, phase_rad=mids[0])
        self.pitch = pitch
        self._setpoint = 0.0
        self.lease_s = 0.0         # no hardware: nothing moves without this process

    def set_frequency(self, t_ns: int, frequency_hz: float, rate_hzps: float) -> None:
        if frequency_hz == 0.0:
            self.stop(t_ns, rate_hzps)
            return
        self._setpoint = frequency_hz
        self.integrator.command(t_ns, frequency_hz, rate_hzps)

    def stop(self, t_ns: int, rate_hzps: float) -> None:
        self._setpoint = 0.0
        self.lease_s = 0.0         # no hardware: nothing moves without this process
        self.integrator.command(t_ns, 0.0, rate_hzps, park=self._parks)

    def estop(self, t_ns: int, rate_hzps: float) -> None:
        self._setpoint = 0.0
        self.lease_s = 0.0         # no hardware: nothing moves without this process
        self.integrator.command(t_ns, 0.0, rate_hzps)

    def set_pitch(self, t_ns: int, pitch_rad: float) -> None:
        self.pitch.command(t_ns, pitch_rad)

    def poll(self, t_ns: int) -> MotorReading:
        crossings = self.integrator.advance(t_ns)
        st = self.integrator.state(t_ns)
        try:
            fault = self.pitch.update(t_ns)
        except Exception as exc:   # a real pitch arm beside the sim motor
            fault = f'pitch arm: {exc}'
        return MotorReading(
            t_ns=t_ns, phase_rad=st.phase_rad, frequency_hz=st.frequency_hz,
            frequency_rate_hzps=st.frequency_rate_hzps, frequency_setpoint_hz=self._setpoint,
            frequency_settled=t_ns >= self.integrator.arrival_ns(),
            pitch_rad=self.pitch.position(t_ns), pitch_setpoint_rad=self.pitch.setpoint,
            pitch_settled=self.pitch.settled(t_ns), crossings=crossings, fault=fault,
            hold=self.pitch.hold)

    def close(self) -> None:
        self.pitch.close()

    def quantised_rate(self, rate_hzps: float) -> float:
        return rate_hzps
