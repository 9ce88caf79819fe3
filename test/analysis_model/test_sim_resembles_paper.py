"""The sim rig resembles the paper where it can (issue 12 section 5).

A noise-free campaign of the sim's physics (sim_rig.RigPhysics.loads: wing aerodynamics with
stall, wing inertia and weight with the lab's wing centre of mass, half body, gearbox) over the
paper's matrix (U = 3-6 m/s, f = 0 and 2-5 Hz, the lab's 49 angles), cycle-averaged, with
body-only replicates subtracted and reduced by the analysis' own code (coefficients, fit_sets,
the unweighted power law) must land within 20 % of the paper's fitted a and c
(-0.087 St^1.66 - 0.027 per degree). Noise, drift and transport are left out: they add scatter,
not bias, and are covered by the demo and the DAQ tests.
"""
import math

import numpy as np
import pytest

from flap_analysis import fits, stability
from flap_analysis.records import TrialRow
from flap_analysis.reduction import coefficients
from flap_common.kinematics import theta_of_phase
from flap_common.rig import Rig
from flap_daq.sim_rig import RigPhysics, RigState

RIG = Rig()
DEG = math.pi / 180
LAB_ANGLES_DEG = np.concatenate([np.arange(-16, -8), np.arange(-8, 8.01, 0.5), np.arange(9, 17)])
WINDS = (3.0, 4.0, 5.0, 6.0)
FREQS = (0.0, 2.0, 2.5, 3.0, 3.5, 3.75, 4.0, 4.5, 5.0)
N_PHASE = 128


def _state(u, f, alphas, kinematics):
    ph = 2 * np.pi * np.arange(N_PHASE) / N_PHASE
    h = 1e-4

    def theta(p):
        return theta_of_phase(p, RIG.amplitude_rad, kinematics)
    th = theta(ph) if f else np.zeros_like(ph)
    dth = (theta(ph + h) - theta(ph - h)) / (2 * h)
    ddth = (theta(ph + h) - 2 * th + theta(ph - h)) / h ** 2 if f else np.zeros_like(ph)
    w = 2 * np.pi * f
    n = alphas.size * N_PHASE
    rep = lambda v: np.tile(v, alphas.size)  # noqa: E731
    return RigState(theta=rep(th), theta_dot=rep(dth * w if f else np.zeros_like(ph)), theta_ddot=rep(ddth * w * w),
                    phase=rep(ph), frequency_hz=np.full(n, f), pitch=np.repeat(alphas, N_PHASE),
                    wind_mps=np.full(n, u), rho=np.full(n, 1.2))


def sim_campaign(kinematics='sinusoid'):
    phys = RigPhysics(RIG)
    alphas = np.radians(LAB_ANGLES_DEG)
    rows = []
    for u in WINDS:
        for f in FREQS:
            s = _state(u, f, alphas, kinematics)
            on = phys.loads(s, True, 'half').reshape(alphas.size, N_PHASE, 6).mean(axis=1)
            off = phys.loads(s, False, 'half').reshape(alphas.size, N_PHASE, 6).mean(axis=1)
            for a, w_on, w_off in zip(alphas, on, off):
                c_on = coefficients(w_on, a, u, 1.2, RIG)
                c_off = coefficients(w_off, a, u, 1.2, RIG)
                rows.append(TrialRow(trial_id=f'{u}-{f}-{a}', sweep_id='sim', body_config='half', wings_attached=True,
                                     wind_speed_mps=u, air_density_kgpm3=1.2, frequency_hz=f, pitch_rad=float(a),
                                     strouhal=RIG.strouhal(f, u), n_wingbeats_used=1,
                                     cl=float(c_on['cl'][0] - c_off['cl'][0]), cd=float(c_on['cd'][0] - c_off['cd'][0]),
                                     cm_le=float(c_on['cm_le'][0] - c_off['cm_le'][0]),
                                     cn=float(c_on['cn'][0] - c_off['cn'][0]), body_subtracted=True,
                                     nominal_wind_speed_mps=u))
    slopes = stability.fit_sets(rows, RIG)
    return slopes, fits.campaign_fits(slopes)


@pytest.mark.parametrize('kinematics', ['sinusoid', 'fourbar'])
def test_a_sim_campaign_over_the_paper_matrix_lands_within_20_percent_of_the_paper(kinematics):
    slopes, cf = sim_campaign(kinematics)
    fit = cf.data[('half', True)]
    a, c = fit.a * DEG, fit.c * DEG
    print(f'sim ({kinematics}): {fits.per_degree(fit)} per deg; QSBE at the same points: '
          f'{fits.per_degree(cf.qsbe[("half", True)])}')
    assert a == pytest.approx(-0.087, rel=0.20)
    assert c == pytest.approx(-0.027, rel=0.20)
    # and the stability grows with St, as in the paper
    flapping = sorted((s.strouhal, s.slope_per_rad) for s in slopes if s.frequency_hz > 0)
    assert flapping[-1][1] < 1.5 * flapping[0][1] < 0
