"""Physics of the simulated rig: what the F/T sensor of the paper's robot would feel.

Pure numpy, vectorised over samples. Frames as DESIGN.md: ``ft_sensor`` fixed to the body,
x toward the leading edge, y to the left wing, z up; the body is pitched nose-up by alpha, so
the freestream reaches the body as (-U cos alpha, 0, +U sin alpha).

Contents (all deterministic for a given seed):
- two rigid flat-plate wings flapping about the body x axis (theta, + up), blade elements with
  the sim's OWN section model: thin-airfoil lift with a smooth stall to flat-plate values,
  induced + separated drag, centre of pressure moving aft after stall; the freestream is
  projected on each element in 3D (so cos(theta) enters the normal velocity), i.e. not the
  analysis' QSBE model;
- wing inertia (``wing_mass_kg`` per wing at the wing's centre of mass) and weight;
- body aerodynamics per body configuration (present with the wings removed) and body weight;
- with the tail body and the wings on, the flapping-driven flow over the tail (stabilising);
- gearbox vibration harmonics locked to the wing phase (repeatable, so body subtraction cancels);
- ATI-Gamma-like white noise and slow thermal drift (so that taring matters);
- optional (``SimNoise``; off by default, so existing figures stay as they are): cycle-to-cycle
  variation of the wings' aerodynamic load (an AR(1) multiplier per wingbeat) and mains pickup,
  a non-phase-locked line at 60 Hz whose amplitudes are the lab's own bench recording's
  (``NOISY``, used by bench/bench_protocols.py; docs/tunnel-time.md gives the derivation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flap_common.rig import Rig

G = 9.80665
BODY_CONFIGS = ('half', 'full', 'tail')


@dataclass(frozen=True)
class BodyAero:
    """Body coefficients, normalised like the wings' (q, S = 2 c l, c), moment about the LE."""

    cl_alpha: float         # per rad
    cd0: float
    cd_alpha2: float        # per rad^2
    cm0_le: float
    cm_alpha_le: float      # per rad (> 0: the body alone destabilises)
    mass_kg: float
    cg_x_m: float           # body centre of mass ahead of the sensor
    cg_z_m: float


BODIES = {
    'half': BodyAero(0.25, 0.06, 0.4, 0.004, 0.10, 0.55, 0.020, 0.015),
    'full': BodyAero(0.40, 0.09, 0.6, 0.006, 0.20, 0.70, 0.000, 0.015),
    'tail': BodyAero(0.70, 0.12, 0.8, 0.002, -0.30, 0.78, -0.030, 0.015),
}


@dataclass(frozen=True)
class SectionModel:
    """The sim's 2D section: attached thin-airfoil flow, smooth stall to a flat plate."""

    # the LEV of a flapping wing delays stall; 65 +- 6 deg (issue 12) puts a full sim campaign over
    # the paper's matrix within 20 % of its fitted a and c (50 +- 8 bent the high-St slopes)
    stall_rad: float = math.radians(65.0)
    stall_width_rad: float = math.radians(6.0)
    cd0: float = 0.02
    aspect_ratio: float = 2.5
    oswald: float = 0.8

    def coefficients(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c_l, c_d, x_cp/c) at effective angle ``a`` [rad] (any sign, |a| <= pi)."""
        s, c = np.sin(a), np.cos(a)
        att = 1.0 / (1.0 + np.exp((np.abs(a) - self.stall_rad) / self.stall_width_rad))
        aa = np.where(np.abs(a) <= np.pi / 2, a, np.sign(a) * np.pi - a)   # fold: a and pi - a alike
        cl_att = 2 * np.pi * aa                   # thin airfoil
        cl_sep = 2.0 * s * c
        cl = att * cl_att + (1 - att) * cl_sep
        cd = self.cd0 + att * cl_att ** 2 / (np.pi * self.aspect_ratio * self.oswald) \
            + (1 - att) * 2.0 * s * s
        xcp = 0.25 + (1 - att) * 0.2 * np.abs(s)
        return cl, cd, xcp


@dataclass(frozen=True)
class SimNoise:
    """Scatter the sim adds beyond white sensor noise and drift (defaults: none).

    ``aero_cycle_sigma``: relative SD of a per-wingbeat multiplier (1 + e_k) on the wings'
    aerodynamic load, e_k AR(1) from wingbeat to wingbeat with lag-1 correlation
    ``aero_cycle_rho`` (wingbeat k = floor(phase / 2 pi): the motor's phase counts up).
    ``mains_amp``: amplitude per axis [N, N m] of a ``mains_hz`` line, not locked to the wings.
    """
    aero_cycle_sigma: float = 0.0
    aero_cycle_rho: float = 0.0
    mains_amp: tuple[float, ...] = (0.0,) * 6
    mains_hz: float = 60.0


# The lab's 1 kHz bench recording of its ATI Gamma (BreuerLab/wind-tunnel-Control-Daq,
# Flapperoo/Force Transducer/data/experiment data/force_transducer_test_experiment_061223.csv,
# 4 s, wind off, nothing moving): 96 % of the pitch-moment variance is a 60 Hz line of
# 2.2e-3 N m amplitude, the rest 3.4e-4 N m rms (the sim's white noise already covers it).
# Cycle-to-cycle aerodynamic variation: 3 % of the wings' load per wingbeat, rho 0.3 (assumed:
# a level at which a stopping rule is not flattered; the bench recording has no wind).
NOISY = SimNoise(aero_cycle_sigma=0.03, aero_cycle_rho=0.3,
                 mains_amp=(0.013, 0.0079, 0.040, 0.0017, 0.0022, 0.00027))


@dataclass(frozen=True)
class RigState:
    """Inputs per sample (arrays of equal length)."""

    theta: np.ndarray        # wing angle [rad]
    theta_dot: np.ndarray    # [rad/s]
    theta_ddot: np.ndarray   # [rad/s^2]
    phase: np.ndarray        # wing phase [rad] (drives the gearbox harmonics)
    frequency_hz: np.ndarray
    pitch: np.ndarray        # body alpha [rad]
    wind_mps: np.ndarray
    rho: np.ndarray


class RigPhysics:
    """Six-axis load on the sensor for a given rig state (``loads``), plus noise and drift."""

    def __init__(self, rig: Rig = Rig(), seed: int = 0, n_elements: int = 16,
                 wing_mass_kg: float = 0.010, section: SectionModel = SectionModel(),
                 wing_cm_radius_m: float = 0.143, extra_noise: SimNoise = SimNoise()) -> None:
        self.rig = rig
        self.extra_noise = extra_noise
        self._cycle_rng = np.random.default_rng([int(seed), 17])
        self._cycle_e = np.zeros(0)
        self._mains_phase = float(np.random.default_rng([int(seed), 19]).uniform(0, 2 * np.pi))
        self.section = section
        self.wing_mass_kg = wing_mass_kg
        root = rig.tip_radius_m - rig.span_m
        edges = np.linspace(root, rig.tip_radius_m, n_elements + 1)
        self.r = 0.5 * (edges[1:] + edges[:-1])          # element radii
        self.dr = float(edges[1] - edges[0])
        self.r_cm = wing_cm_radius_m      # the lab's measured wing centre of mass (not mid-span)
        self.x_le = rig.le_offset_m
        self.seed = int(seed)
        rng = np.random.default_rng([int(seed), 7])
        # ATI Gamma SI-65-5 like noise (1 sigma) and thermal drift per axis
        self.noise_sigma = np.array([0.008, 0.008, 0.012, 0.0004, 0.0004, 0.0003])
        self.drift_amp = np.array([0.12, 0.12, 0.25, 0.006, 0.006, 0.004]) * rng.uniform(-1, 1, 6)
        self.drift_wave = np.array([0.03, 0.03, 0.06, 0.0015, 0.0015, 0.001]) * rng.uniform(0.5, 1, 6)
        self.drift_phase = rng.uniform(0, 2 * np.pi, 6)
        self.drift_tau_s = 240.0
        self.drift_period_s = 1500.0 * rng.uniform(0.8, 1.2, 6)
        # gearbox harmonics: multiples of the wingbeat frequency, amplitude ~ f^2
        self.gear_orders = np.array([2.0, 4.0, 18.0])
        self.gear_amp = np.abs(rng.normal(1.0, 0.2, (3, 6))) * np.array(
            [0.004, 0.002, 0.006, 0.0002, 0.0003, 0.0001])        # per Hz^2
        self.gear_phase = rng.uniform(0, 2 * np.pi, (3, 6))
        self._noise_rng = np.random.default_rng([int(seed), 11])
        self.tail_interaction_gain = 1.5

    # ---- the pieces -------------------------------------------------------------------
    def wing_aero(self, s: RigState) -> np.ndarray:
        """(n, 6) aerodynamic load of both wings (symmetric: Fx, Fz, Ty only)."""
        if not (np.any(s.wind_mps) or np.any(s.theta_dot)):
            return np.zeros((s.theta.shape[0], 6))   # no air speed: exactly zero (wind off, parked)
        th = s.theta[:, None]
        r = self.r[None, :]
        a = s.pitch[:, None]
        U = s.wind_mps[:, None]
        u_c = U * np.cos(a)                                  # air toward -x along the chord
        w_n = U * np.sin(a) * np.cos(th) - r * s.theta_dot[:, None]   # air along + wing normal
        a_eff = np.arctan2(w_n, u_c)
        q = 0.5 * s.rho[:, None] * (u_c ** 2 + w_n ** 2)
        cl, cd, xcp = self.section.coefficients(a_eff)
        sa, ca = np.sin(a_eff), np.cos(a_eff)
        chord = self.rig.chord_m
        f_x = q * chord * self.dr * (cl * sa - cd * ca)      # along body x, per element
        f_n = q * chord * self.dr * (cl * ca + cd * sa)      # along the wing normal
        fz = f_n * np.cos(th)
        x_p = self.x_le - xcp * chord
        ty = r * np.sin(th) * f_x - x_p * fz                 # (p x F)_y, p = (x_p, ., r sin th)
        out = np.zeros((s.theta.shape[0], 6))
        out[:, 0] = 2 * f_x.sum(axis=1)
        out[:, 2] = 2 * fz.sum(axis=1)
        out[:, 4] = 2 * ty.sum(axis=1)
        return out

    def wing_inertia_and_weight(self, s: RigState) -> np.ndarray:
        """(n, 6) reaction of the two wings' mass (inertia of the flapping, and weight)."""
        m, rc = self.wing_mass_kg, self.r_cm
        x_cm = self.x_le - 0.5 * self.rig.chord_m
        th = s.theta
        # CoM acceleration, z component (y components cancel between the wings)
        az = rc * (s.theta_ddot * np.cos(th) - s.theta_dot ** 2 * np.sin(th))
        gx, gz = -G * np.sin(s.pitch), -G * np.cos(s.pitch)
        fx = 2 * m * gx * np.ones_like(th)
        fz = 2 * m * (gz - az)
        pz = rc * np.sin(th)
        ty = pz * fx - x_cm * fz
        out = np.zeros((th.shape[0], 6))
        out[:, 0], out[:, 2], out[:, 4] = fx, fz, ty
        return out

    def body(self, s: RigState, config: str) -> np.ndarray:
        """(n, 6) body aerodynamics (wind axes -> sensor frame) and body weight."""
        b = BODIES[config]
        a = s.pitch
        q = 0.5 * s.rho * s.wind_mps ** 2
        qs = q * self.rig.wing_area_m2
        lift = qs * b.cl_alpha * a
        drag = qs * (b.cd0 + b.cd_alpha2 * a * a)
        m_le = qs * self.rig.chord_m * (b.cm0_le + b.cm_alpha_le * a)
        # invert L = Fx sin a + Fz cos a, D = Fz sin a - Fx cos a
        fx = lift * np.sin(a) - drag * np.cos(a)
        fz = lift * np.cos(a) + drag * np.sin(a)
        m = m_le + self.x_le * fz                            # M_LE = M - le * Fz
        fx_g, fz_g = -b.mass_kg * G * np.sin(a), -b.mass_kg * G * np.cos(a)
        out = np.zeros((a.shape[0], 6))
        out[:, 0] = fx + fx_g
        out[:, 2] = fz + fz_g
        out[:, 4] = -m + (b.cg_z_m * fx_g - b.cg_x_m * fz_g)
        return out

    def wing_tail_interaction(self, s: RigState) -> np.ndarray:
        """(n, 6) extra tail moment from the flow the flapping wings drive over the tail.

        The tail sees the dynamic pressure of the flapping speed 2 R sin(theta_m) f on top of
        the freestream's, so its (stabilising) moment slope grows with f^2; it exists only with
        the wings on, so it survives body subtraction (the paper's "tail amplifies" finding).
        """
        tail = BODIES['tail']
        u_flap = 2 * self.rig.tip_radius_m * math.sin(self.rig.amplitude_rad) * s.frequency_hz
        q_flap = 0.5 * s.rho * u_flap ** 2
        m_le = self.tail_interaction_gain * q_flap * self.rig.wing_area_m2 * self.rig.chord_m \
            * tail.cm_alpha_le * s.pitch
        out = np.zeros((s.pitch.shape[0], 6))
        out[:, 4] = -m_le                      # no normal force: M = M_LE, Ty = -M
        return out

    def gearbox(self, s: RigState) -> np.ndarray:
        """(n, 6) vibration harmonics of the drive, phase-locked to the wingbeat."""
        if not np.any(s.frequency_hz):
            return np.zeros((s.phase.shape[0], 6))   # drive at rest: exactly zero
        f2 = (s.frequency_hz ** 2)[:, None]
        out = np.zeros((s.phase.shape[0], 6))
        for k, order in enumerate(self.gear_orders):
            out += f2 * self.gear_amp[k] * np.sin(order * s.phase[:, None] + self.gear_phase[k])
        return out

    def drift(self, t_s: np.ndarray) -> np.ndarray:
        """(n, 6) slow thermal drift at ``t_s`` seconds since the sensor was powered."""
        t = t_s[:, None]
        return self.drift_amp * (1 - np.exp(-t / self.drift_tau_s)) + self.drift_wave * np.sin(
            2 * np.pi * t / self.drift_period_s + self.drift_phase)

    def aux_noise(self, n: int) -> np.ndarray:
        """Noise of an extra analog input [V] (1 mV rms, its own stream: the F/T noise is unchanged)."""
        if not hasattr(self, '_aux_rng'):
            self._aux_rng = np.random.default_rng([int(self.seed), 13])
        return self._aux_rng.standard_normal(n) * 1e-3

    def cycle_variation(self, cycle: np.ndarray) -> np.ndarray:
        """e_k of SimNoise for wingbeat indices ``cycle`` (>= 0; the same k, the same e_k)."""
        sig, rho = self.extra_noise.aero_cycle_sigma, self.extra_noise.aero_cycle_rho
        if sig == 0.0:
            return np.zeros(cycle.shape)
        need = int(cycle.max()) + 1 if cycle.size else 0
        if need > self._cycle_e.size:
            old = self._cycle_e
            e = np.empty(need)
            e[:old.size] = old
            innov = self._cycle_rng.standard_normal(need - old.size) * sig * math.sqrt(1 - rho ** 2)
            prev = old[-1] if old.size else self._cycle_rng.standard_normal() * sig
            for i in range(old.size, need):
                prev = rho * prev + innov[i - old.size]
                e[i] = prev
            self._cycle_e = e
        return self._cycle_e[cycle]

    def mains(self, t_s: np.ndarray) -> np.ndarray:
        """(n, 6) mains pickup at ``t_s`` (zero unless SimNoise.mains_amp says otherwise)."""
        amp = np.asarray(self.extra_noise.mains_amp, dtype=float)
        if not np.any(amp):
            return np.zeros((t_s.shape[0], 6))
        return np.sin(2 * np.pi * self.extra_noise.mains_hz * t_s + self._mains_phase)[:, None] * amp

    def noise(self, n: int) -> np.ndarray:
        return self._noise_rng.standard_normal((n, 6)) * self.noise_sigma

    # ---- total ------------------------------------------------------------------------
    def loads(self, s: RigState, wings_attached: bool, body_config: str) -> np.ndarray:
        """Noise-free physical load (n, 6) on the sensor."""
        if body_config not in BODIES:
            raise ValueError(f'unknown body_config {body_config!r}; use one of {BODY_CONFIGS}')
        total = self.body(s, body_config) + self.gearbox(s)
        if wings_attached:
            aero = self.wing_aero(s)
            if self.extra_noise.aero_cycle_sigma:
                cycle = np.maximum(np.floor(s.phase / (2 * np.pi)), 0).astype(np.int64)
                aero = aero * (1.0 + self.cycle_variation(cycle))[:, None]
            total += aero + self.wing_inertia_and_weight(s)
            if body_config == 'tail':
                total += self.wing_tail_interaction(s)
        return total

    def measure(self, s: RigState, t_s: np.ndarray, wings_attached: bool,
                body_config: str) -> np.ndarray:
        """What the sensor reports: load + drift + noise (untared)."""
        return (self.loads(s, wings_attached, body_config) + self.drift(t_s) + self.noise(len(t_s))
                + self.mains(t_s))
