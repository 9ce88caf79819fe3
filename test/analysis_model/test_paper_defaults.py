"""flap-analyze's defaults draw what the paper printed (issue 26): the dashed reduced-model line
-0.12 St^2 - 0.028 = a0 (0.93 + 3.95 St^2), grey points and curves by the mean effective wind as
the lab divides by mean(u_rel), and the text's 11-63 % gains reported with their convention."""
import math

import numpy as np
import pytest

from flap_analysis.figures.data import model_lines
from flap_analysis.paper_fits import FitOptions
from flap_analysis.summary import _gains
from flap_common.rig import Rig

PER_DEG = math.pi / 180
RIG = Rig()
A0 = -0.030 / PER_DEG          # the paper's gliding slope, per radian


def paper_dashed(st):
    return -0.12 * st ** 2 - 0.028


def test_default_dashed_line_is_the_papers():
    opts = FitOptions()
    st, red = model_lines(A0, RIG, 0.55, opts.reduced_convention, opts.effective_wind)['reduced']
    assert st.max() >= 0.55
    assert np.max(np.abs(red - paper_dashed(st))) < 0.005
    assert np.max(np.abs(red - paper_dashed(st))) < 0.001      # 0.9326 a0 and 3.947 a0 as printed
    # the other reading stays an option and is visibly a different line (4.33 St^2 in Table 1's St)
    _, other = model_lines(A0, RIG, 0.55, 'small_angle', opts.effective_wind)['reduced']
    assert np.max(np.abs(other - paper_dashed(st))) > 0.002


def mean_u_eff_ratio(st_table, n_phase=2000, n_span=400):
    """<|u_eff|>/U at alpha = 0 by brute force: |u_eff|/U = sqrt(1 + (pi St_sa rhat sin phi)^2)."""
    theta = math.pi / 6
    st_sa = st_table * theta / math.sin(theta)
    lhat = RIG.span_ratio
    rhat = np.linspace(1 - lhat, 1, n_span)
    phi = np.linspace(0, 2 * math.pi, n_phase, endpoint=False)
    k = math.pi * st_sa * rhat[None, :] * np.sin(phi)[:, None]
    return float(np.trapezoid(np.sqrt(1 + k * k).mean(axis=0), rhat) / lhat)


def test_grey_points_and_curves_use_the_mean_effective_wind():
    opts = FitOptions()
    assert opts.effective_wind == 'mean'
    lines = model_lines(A0, RIG, 0.55, opts.reduced_convention, opts.effective_wind)
    st, full = lines['full']
    _, full_eff = lines['full_eff']
    _, red_eff = lines['reduced_eff']
    _, red = lines['reduced']
    for i in (20, 80, 150):
        ratio = mean_u_eff_ratio(st[i]) ** 2
        assert full_eff[i] == pytest.approx(full[i] / ratio, rel=2e-4)
        assert red_eff[i] == pytest.approx(red[i] / ratio, rel=2e-4)
    # RMS and mean differ by a few per cent at the top of the paper's range (the issue: 3.8 % at St 0.52)
    rms2 = 1 + math.pi ** 2 / 6 * (RIG.span_ratio ** 2 - 3 * RIG.span_ratio + 3) * (0.52 * (math.pi / 6) / 0.5) ** 2
    assert 0.02 < rms2 / mean_u_eff_ratio(0.52) ** 2 - 1 < 0.06


def test_the_gains_are_reported_with_their_convention():
    text = _gains(RIG)
    # 0.9326 + 4.33 St^2 - 1 at St 0.2, 0.4 (small-angle St inside): 10.6 % and 62.6 %
    assert '11-63 % with small-angle St inside' in text
    # the printed 0.93 + 3.95 St^2 in Table 1's St: 9.1 % and 56.5 %
    assert '9-56 % with the printed 0.93 + 3.95 St^2' in text
