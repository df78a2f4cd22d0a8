"""FiveBar's H, C, G, Gamma1, Gamma2 against the closed forms printed in Yun & Kumar (1991).

The paper prints, for l0 = l1 = l2 = l3 = l4 = l (Section II):

    H = m l^2 [[2(1+C2), 1+C2], [1+C2, 1]]        G = m g l [C1+C12, C12]
    C = m l^2 [-2 t1' t2' S2 - t2'^2 S2, t1'^2 S2]
    Gamma1 = l [[-(S1+S12), -S12], [C1+C12, C12]]  Gamma2 = the same with theta3, theta4.

The model evaluates its equations on sympy symbols, so the comparison is exact
(symbolic difference simplified to zero). For unequal lengths the same
expressions are re-derived by hand for a point mass at the tip of a 2-R arm:

    H = m [[l1^2 + l2^2 + 2 l1 l2 C2, l2^2 + l1 l2 C2], [l2^2 + l1 l2 C2, l2^2]]
    C = m l1 l2 S2 [-(2 t1' t2' + t2'^2), t1'^2]      G = m g [l1 C1 + l2 C12, l2 C12]
"""

from __future__ import annotations

import math

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

from _random_states import LINK_SETS, make_model  # noqa: E402
from closedchain import FiveBar  # noqa: E402

t1, t2, t3, t4 = sp.symbols("theta1:5", real=True)
w1, w2 = sp.symbols("theta1_dot theta2_dot", real=True)
THETA_L = sp.Matrix([t1, t2])
THETA_L_DOT = sp.Matrix([w1, w2])


def assert_zero(expr):
    """Assert that a sympy matrix/expression is identically zero.

    The model stores lengths, mass and g as floats, so its expressions carry
    Float coefficients, some of them products rounded to double (10 * 9.81 is
    98.10000000000001). Each Float is replaced by the simplest rational within
    1e-12 of it (nsimplify with tolerance), which forgives only that rounding
    (~1e-14) and maps 98.10000000000001 back to 981/10; any real coefficient
    error (>= 1e-12, e.g. g = 9.8 instead of 9.81) stays and, like a wrong
    angle, leaves a non-zero residue after the exact simplification.
    """
    exact = sp.nsimplify(expr, rational=True, tolerance=1e-12)
    simplified = sp.simplify(sp.expand_trig(exact))
    zero = sp.zeros(*simplified.shape) if hasattr(simplified, "shape") else 0
    assert simplified == zero, f"not identically zero: {simplified}"


def printed_forms(m, g, l):
    C1, S1 = sp.cos(t1), sp.sin(t1)
    C2, S2 = sp.cos(t2), sp.sin(t2)
    C12, S12 = sp.cos(t1 + t2), sp.sin(t1 + t2)
    S3, C3 = sp.sin(t3), sp.cos(t3)
    S34, C34 = sp.sin(t3 + t4), sp.cos(t3 + t4)
    return {
        "H": m * l**2 * sp.Matrix([[2 * (1 + C2), 1 + C2], [1 + C2, 1]]),
        "G": m * g * l * sp.Matrix([C1 + C12, C12]),
        "C": m * l**2 * sp.Matrix([-2 * w1 * w2 * S2 - w2**2 * S2, w1**2 * S2]),
        "Gamma1": l * sp.Matrix([[-(S1 + S12), -S12], [C1 + C12, C12]]),
        "Gamma2": l * sp.Matrix([[-(S3 + S34), -S34], [C3 + C34, C34]]),
    }


def general_forms(m, g, l1, l2):
    C1 = sp.cos(t1)
    C2, S2 = sp.cos(t2), sp.sin(t2)
    C12 = sp.cos(t1 + t2)
    return {
        "H": m
        * sp.Matrix(
            [[l1**2 + l2**2 + 2 * l1 * l2 * C2, l2**2 + l1 * l2 * C2], [l2**2 + l1 * l2 * C2, l2**2]]
        ),
        "C": m * l1 * l2 * S2 * sp.Matrix([-(2 * w1 * w2 + w2**2), w1**2]),
        "G": m * g * sp.Matrix([l1 * C1 + l2 * C12, l2 * C12]),
    }


# ------------------------------------------------------------ equal lengths
M_NUM, G_NUM = sp.Integer(10), sp.Rational(981, 100)  # FiveBar() default 10 kg, 9.81 m/s^2
PRINTED = printed_forms(M_NUM, G_NUM, sp.Integer(1))


def test_default_model_is_the_papers():
    model = FiveBar()
    assert model.base_separation == 1.0
    assert model.left_links == (1.0, 1.0) and model.right_links == (1.0, 1.0)
    assert model.object_mass == 10.0 and model.gravity == 9.81


def test_H_printed_form():
    assert_zero(FiveBar().H(THETA_L) - PRINTED["H"])


def test_G_printed_form():
    assert_zero(FiveBar().G(THETA_L) - PRINTED["G"])


def test_C_printed_form():
    assert_zero(FiveBar().C(THETA_L, THETA_L_DOT) - PRINTED["C"])


def test_Gamma1_printed_form():
    assert_zero(FiveBar().Gamma1(THETA_L) - PRINTED["Gamma1"])


def test_Gamma2_printed_form_in_right_arm_angles():
    # Gamma2 as a function of (theta3, theta4), the form the paper prints.
    assert_zero(FiveBar().right_arm.jacobian(sp.Matrix([t3, t4])) - PRINTED["Gamma2"])


def test_printed_forms_with_other_mass_and_gravity():
    # The printed forms scale with m l^2 and m g l; m = 3.5 kg, g = 1.62 m/s^2 (the Moon)
    # would expose a hard-wired 10 kg or 9.81 m/s^2.
    model = FiveBar(object_mass=3.5, gravity=1.62)
    printed = printed_forms(sp.Rational(7, 2), sp.Rational(162, 100), sp.Integer(1))
    assert_zero(model.H(THETA_L) - printed["H"])
    assert_zero(model.G(THETA_L) - printed["G"])
    assert_zero(model.C(THETA_L, THETA_L_DOT) - printed["C"])


def _printed_numeric(theta_L, theta_L_dot, theta_R, m, g, l):
    """The paper's printed matrices evaluated in floating point (equal lengths l)."""
    subs = {
        t1: theta_L[0],
        t2: theta_L[1],
        w1: theta_L_dot[0],
        w2: theta_L_dot[1],
        t3: theta_R[0],
        t4: theta_R[1],
    }
    forms = printed_forms(m, g, l)
    return {key: np.array(value.evalf(subs=subs), dtype=float) for key, value in forms.items()}


def test_A_B_D_from_printed_forms_numerically():
    """Eq. (4) and (6) assembled from the printed H, C, G, Gamma1, Gamma2 by hand.

    A = [H^-1, H^-1 Gamma1^T Gamma2^-T], B = -H^-1 (C + G), D = [Gamma1^-T, -Gamma2^-T],
    with theta3, theta4 the closure of theta_L. Both sides are double-precision
    evaluations of the same well-conditioned 2x2 algebra (|sin theta2|,
    |sin theta4| > 0.3 here, so cond(H) < ~1e2); rtol 1e-10 is ~1e4 times the
    expected rounding (cond * eps ~ 1e-14).
    """
    model = FiveBar()
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 20:
        theta_L = np.array([rng.uniform(0.3, 2.8), -rng.uniform(0.3, math.pi - 0.3)])
        try:
            theta_R = model.right_angles(theta_L)
        except ValueError:
            continue
        if abs(math.sin(theta_L[1])) < 0.3 or abs(math.sin(theta_R[1])) < 0.3:
            continue
        theta_L_dot = rng.uniform(-2, 2, 2)
        f = _printed_numeric(theta_L, theta_L_dot, theta_R, 10.0, 9.81, 1.0)
        h_inv = np.linalg.inv(f["H"])
        g1, g2 = f["Gamma1"], f["Gamma2"]
        a = np.hstack([h_inv, h_inv @ g1.T @ np.linalg.inv(g2.T)])
        b = -h_inv @ (f["C"].ravel() + f["G"].ravel())
        d = np.hstack([np.linalg.inv(g1.T), -np.linalg.inv(g2.T)])
        np.testing.assert_allclose(model.Gamma2(theta_L), g2, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(model.A(theta_L), a, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(model.B(theta_L, theta_L_dot), b, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(model.D(theta_L), d, rtol=1e-10, atol=1e-12)
        checked += 1


# ----------------------------------------------------------- general lengths
@pytest.mark.parametrize("lengths", LINK_SETS[1:])
def test_general_length_closed_forms_symbolic(lengths):
    """Exact symbolic check of the hand-derived general-length H, C, G.

    Lengths such as 0.9 m are stored as floats; nsimplify maps them (and their
    rounded products) back to exact rationals, see assert_zero.
    """
    model = make_model(lengths)
    l1, l2 = (sp.nsimplify(x, rational=True, tolerance=1e-12) for x in model.left_links)
    forms = general_forms(M_NUM, G_NUM, l1, l2)
    assert_zero(model.H(THETA_L) - forms["H"])
    assert_zero(model.C(THETA_L, THETA_L_DOT) - forms["C"])
    assert_zero(model.G(THETA_L) - forms["G"])


def _general_numeric(theta, rate, m, g, l1, l2):
    c1, c2, s2 = math.cos(theta[0]), math.cos(theta[1]), math.sin(theta[1])
    c12 = math.cos(theta[0] + theta[1])
    h = m * np.array(
        [[l1**2 + l2**2 + 2 * l1 * l2 * c2, l2**2 + l1 * l2 * c2], [l2**2 + l1 * l2 * c2, l2**2]]
    )
    c = m * l1 * l2 * s2 * np.array([-(2 * rate[0] * rate[1] + rate[1] ** 2), rate[0] ** 2])
    gv = m * g * np.array([l1 * c1 + l2 * c12, l2 * c12])
    return h, c, gv


@pytest.mark.parametrize("lengths", LINK_SETS[1:])
def test_general_lengths_numeric_and_not_the_equal_length_formula(lengths):
    """At random angles, H, C, G match the general closed forms to 1e-12 relative
    and differ from the equal-length printed formula (for l = l1 and l = l2).

    1e-12: both sides are a handful of products and sums of O(1) numbers, so
    their rounding differences are a few eps ~ 1e-15 relative to the entries'
    scale (m (l1 + l2)^2 for H, m g (l1 + l2) for G); the absolute part is 1e-12
    of that scale, for entries that happen to be near zero.
    """
    model = make_model(lengths)
    l1, l2 = model.left_links
    m, g = model.object_mass, model.gravity
    rng = np.random.default_rng(5)
    for _ in range(25):
        theta = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)])
        rate = rng.uniform(-3, 3, 2)
        h, c, gv = _general_numeric(theta, rate, m, g, l1, l2)
        scale_h = m * (l1 + l2) ** 2
        scale_c = scale_h * (1 + np.abs(rate).max()) ** 2
        scale_g = m * g * (l1 + l2)
        np.testing.assert_allclose(model.H(theta), h, rtol=1e-12, atol=1e-12 * scale_h)
        np.testing.assert_allclose(model.C(theta, rate), c, rtol=1e-12, atol=1e-12 * scale_c)
        np.testing.assert_allclose(model.G(theta), gv, rtol=1e-12, atol=1e-12 * scale_g)
        # The equal-length printed H (with l = l1 or l = l2) is wrong here. For
        # l = l1 the (2,2) entry differs by m |l1^2 - l2^2| (>= 0.32 m kg m^2 here);
        # for l = l2 the (1,1) and (1,2) entries differ by m |l1 - l2| |l1 + l2 +
        # 2 l2 C2| and m |l1 - l2| l2 |C2|, which cannot vanish together: the
        # larger of them is >= ~3 % of scale_h for both sets, above the 1 % asked.
        for l in (l1, l2):
            c2 = math.cos(theta[1])
            printed = m * l**2 * np.array([[2 * (1 + c2), 1 + c2], [1 + c2, 1]])
            assert np.abs(model.H(theta) - printed).max() > 1e-2 * scale_h
