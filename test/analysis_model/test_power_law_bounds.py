"""The power-law exponent stays in a physical range and says when the data do not fix it."""
import numpy as np

from flap_analysis.stability import B_MAX, B_MIN, power_law_fit


def test_paper_fit_is_recovered_inside_the_bounds():
    st = np.linspace(0.05, 0.5, 8)
    fit = power_law_fit(st, -0.087 * st ** 1.66 - 0.027)
    assert np.allclose((fit.a, fit.b, fit.c), (-0.087, 1.66, -0.027), rtol=1e-4)
    assert not fit.b_at_bound


def test_concave_data_pin_b_to_its_bound_and_say_so():
    # four sets of a sim rig whose wings stall at the highest St (a demo run): unbounded, the
    # fit ran b to 0.05 with c = +0.247 per deg, a curve that crosses zero as St -> 0
    st = np.array([0.188, 0.313, 0.313, 0.521])
    y = np.array([-0.03001, -0.03742, -0.03739, -0.04441])
    fit = power_law_fit(st, y)
    assert B_MIN <= fit.b <= B_MAX
    assert fit.b_at_bound
