"""hankel against numbers nobody on this project wrote: closed-form discretisations and
frequency responses, the poles of a second-order system, and SLICOT's IB01AD/IB01BD results."""

import json
import math

import numpy as np
import pytest

import hankel


def oscillator(wn, zeta):
    """The continuous second-order system x'' + 2 zeta wn x' + wn^2 x = wn^2 u."""
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
    b = np.array([[0.0], [wn * wn]])
    c = np.array([[1.0, 0.0]])
    d = np.array([[0.0]])
    return a, b, c, d


def test_zoh_of_an_undamped_oscillator_is_the_closed_form():
    # x'' = -w^2 x + u: Ad = [[cos wT, sin wT / w], [-w sin wT, cos wT]],
    # Bd = [(1 - cos wT) / w^2, sin wT / w].
    w, T = 2.0 * math.pi * 3.0, 0.01
    m = hankel.Model([[0.0, 1.0], [-w * w, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    d = m.to_discrete(T)
    wt = w * T
    ad = np.array([[math.cos(wt), math.sin(wt) / w], [-w * math.sin(wt), math.cos(wt)]])
    bd = np.array([[(1.0 - math.cos(wt)) / w**2], [math.sin(wt) / w]])
    assert d.dt == T
    np.testing.assert_allclose(d.a, ad, rtol=0, atol=1e-13 * w)
    np.testing.assert_allclose(d.b, bd, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(d.c, m.c)


def test_zoh_of_a_first_order_lag_and_back():
    # x' = -x/tau + u/tau: Ad = exp(-T/tau), Bd = 1 - exp(-T/tau).
    tau, T = 0.37, 0.05
    m = hankel.Model([[-1 / tau]], [[1 / tau]], [[1.0]], [[0.0]])
    d = m.to_discrete(T)
    assert d.a[0, 0] == pytest.approx(math.exp(-T / tau), rel=1e-14)
    assert d.b[0, 0] == pytest.approx(1 - math.exp(-T / tau), rel=1e-13)
    back = d.to_continuous()
    assert back.dt is None
    np.testing.assert_allclose(back.a, m.a, rtol=1e-12)
    np.testing.assert_allclose(back.b, m.b, rtol=1e-12)


def test_tustin_is_the_bilinear_map_of_the_pole():
    # s -> (2/T)(z - 1)/(z + 1): the pole s = -a maps to z = (1 - aT/2)/(1 + aT/2).
    a, T = 3.0, 0.1
    d = hankel.Model([[-a]], [[1.0]], [[1.0]], [[0.0]]).to_discrete(T, method="tustin")
    assert d.poles()[0].real == pytest.approx((1 - a * T / 2) / (1 + a * T / 2), rel=1e-14)


def test_freqresp_is_the_transfer_function():
    # Discrete: G(z) = C (zI - A)^-1 B + D at z = exp(j 2 pi f dt); continuous: at s = j 2 pi f.
    a, b, c, dd = oscillator(2 * math.pi * 5, 0.2)
    cont = hankel.Model(a, b, c, dd)
    f = np.array([0.0, 1.0, 5.0, 20.0])
    s = 2j * math.pi * f
    want = np.array([(c @ np.linalg.solve(si * np.eye(2) - a, b) + dd)[0, 0] for si in s])
    got = cont.freqresp(f)
    assert got.shape == (1, 1, 4)
    np.testing.assert_allclose(got[0, 0], want, rtol=1e-12)
    assert abs(got[0, 0, 0] - 1.0) < 1e-13  # DC gain wn^2 / wn^2
    disc = cont.to_discrete(0.01)
    z = np.exp(2j * math.pi * f * 0.01)
    want = np.array([(disc.c @ np.linalg.solve(zi * np.eye(2) - disc.a, disc.b))[0, 0] for zi in z])
    np.testing.assert_allclose(disc.freqresp(f)[0, 0], want, rtol=1e-11)


def test_a_second_order_systems_poles_are_recovered():
    # A lightly damped 4 Hz resonance sampled at 100 Hz: z = exp(s T), s = -zeta wn +- j wn sqrt(1 - zeta^2).
    wn, zeta, T = 2 * math.pi * 4.0, 0.05, 0.01
    disc = hankel.Model(*oscillator(wn, zeta)).to_discrete(T)
    s = complex(-zeta * wn, wn * math.sqrt(1 - zeta**2))
    z = np.exp(s * T)
    rng = np.random.default_rng(7)
    u = rng.standard_normal(4000)
    # The output by numpy's own recursion, not by hankel's simulate.
    x = np.zeros(2)
    y = np.empty_like(u)
    for k, uk in enumerate(u):
        y[k] = (disc.c @ x)[0]
        x = disc.a @ x + disc.b[:, 0] * uk
    m = hankel.identify(u, y, T, order=2, method="moesp")
    p = np.sort_complex(m.poles())
    np.testing.assert_allclose(p, np.sort_complex(np.array([z, z.conjugate()])), rtol=0, atol=1e-9)
    assert m.order == 2 and m.dt == T
    # The same resonance seen from the continuous-time model.
    sc = m.to_continuous().poles()
    np.testing.assert_allclose(np.abs(sc), wn, rtol=1e-8)
    np.testing.assert_allclose(-sc.real / np.abs(sc), zeta, rtol=1e-7)


@pytest.mark.parametrize("case", ["mimo2x2_n4", "mimo2x2_n5", "mimo2x2_n6"])
def test_slicot_ib01ad_singular_values_and_poles(data_dir, case):
    # SLICOT's IB01AD (METH='M', ALG='C') + IB01BD (METH='C') on a noisy 2x2 record.
    ref = json.loads((data_dir / "slicot_noisy" / f"{case}.slicot.json").read_text())
    d = np.loadtxt(data_dir / "slicot_noisy" / ref["data"], delimiter=",", skiprows=1)
    u, y = d[:, :2], d[:, 2:]
    m = hankel.identify(
        u, y, 1.0, order=ref["order"], horizon=ref["horizon"], method="moesp", bd="n4sid", stable=False
    )
    sv = np.array(ref["singular_values"])
    assert m.singular_values.shape == sv.shape
    np.testing.assert_allclose(m.singular_values, sv, rtol=0, atol=1e-9 * sv[0])
    theirs = np.array([complex(re, im) for re, im in ref["poles"]])
    ours = m.poles()
    for p in theirs:
        assert np.min(np.abs(ours - p)) < 1e-8
    # Markov parameters D, CB, CAB, ...
    scale = max(abs(v) for mk in ref["markov_parameters"] for row in mk for v in row)
    h = m.d
    x = m.b
    for k, want in enumerate(ref["markov_parameters"]):
        if k > 0:
            h = m.c @ x
            x = m.a @ x
        np.testing.assert_allclose(h, np.array(want), rtol=0, atol=1e-7 * scale)
