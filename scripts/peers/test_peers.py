"""Checks of the benchmark's own pieces against numbers nobody on the project wrote (SLICOT's
example results) and against analytic cases. Run: scripts/bench-peers --self-test
(prints 'N passed, N failed'; exit 1 on a failure)."""

from __future__ import annotations

import math
import sys
import tempfile
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import gen_data  # noqa: E402

SLICOT = Path(__file__).resolve().parents[2] / "data" / "slicot"  # copies of SLICOT-Reference examples


def read_ib01_dat(path):
    """IB01AD/BD/CD example data: two header lines, then NSMP inputs, then NSMP outputs."""
    lines = Path(path).read_text().splitlines()
    nsmp = int(lines[1].split()[4])
    def num(v):
        try:
            return float(v)
        except ValueError:
            return None

    # option letters may follow on a line of their own (IB01BD, IB01CD)
    vals = [x for ln in lines[2:] for x in map(num, ln.split()) if x is not None]
    u = np.array(vals[:nsmp]).reshape(-1, 1)
    y = np.array(vals[nsmp : 2 * nsmp]).reshape(-1, 1)
    return u, y


def test_ib01ad_singular_values_and_order():
    import ctrlsys

    u, y = read_ib01_dat(SLICOT / "IB01AD.dat")
    n, _r, sv, _iw, info = ctrlsys.ib01ad("M", "C", "N", "O", "N", "N", 15, 1, 1,
                                           np.asfortranarray(u), np.asfortranarray(y), 0.0, -1.0)
    expected = [69.8841, 14.9963, 3.6675, 1.9677, 0.3000, 0.2078, 0.1651, 0.1373, 0.1133, 0.1059,
                0.0856, 0.0784, 0.0733, 0.0678, 0.0571]
    assert info == 0 and n == 4, (info, n)
    assert np.max(np.abs(np.asarray(sv)[:15] - expected)) < 6e-5, sv


def test_ib01bd_combined_matches_example():
    """IB01BD.res (METH=C): eig of the printed A (4 decimals), D = -0.0041."""
    u, y = read_ib01_dat(SLICOT / "IB01BD.dat")
    a, b, c, d, _ = common.slicot_identify(u, y, 4, 15, "combined")
    a_res = np.array([[0.8924, 0.3887, 0.1285, 0.1716], [-0.0837, 0.6186, -0.6273, -0.4582],
                      [0.0052, 0.1307, 0.6685, -0.6755], [0.0055, 0.0734, -0.2148, 0.4788]])
    assert common.max_pole_error(np.linalg.eigvals(a), np.linalg.eigvals(a_res)) < 5e-4
    assert abs(d[0, 0] - (-0.0041)) < 5e-5, d


def test_ib01cd_x0_b_d_match_example():
    u, y = read_ib01_dat(SLICOT / "IB01CD.dat")
    a, b, c, d, _ = common.slicot_identify(u, y, 4, 15, "moesp_cd")
    # B, D and x0 depend on the state basis, which here is SLICOT's own (IB01BD's), as in the .res
    import ctrlsys

    x0, b2, d2, *_ = ctrlsys.ib01cd("X", "C", "D", 4, 1, 1, np.array(a, order="F"), np.zeros((4, 1), order="F"),
                                    np.array(c, order="F"), np.zeros((1, 1), order="F"),
                                    np.array(u, order="F"), np.array(y, order="F"), 0.0)
    assert np.max(np.abs(np.asarray(x0) - [-11.4329, -0.6767, 0.0472, 0.3600])) < 1e-3, x0
    assert np.max(np.abs(np.asarray(b2).ravel() - [-0.2150, -0.1962, 0.0511, 0.0373])) < 1e-3, b2
    assert abs(np.asarray(d2)[0, 0] - (-0.0018)) < 1e-4, d2


def test_x0_least_squares_equals_ib01cd():
    u, y = read_ib01_dat(SLICOT / "IB01AD.dat")
    a, b, c, d, _ = common.slicot_identify(u, y, 4, 15, "combined")
    x0_ours, _, _ = common.x0_least_squares(a, b, c, d, u, y)
    x0_slicot, info = common.x0_ib01cd(a, b, c, d, u, y)
    assert info == 0
    assert np.max(np.abs(x0_ours - x0_slicot)) < 1e-6 * max(1.0, np.max(np.abs(x0_slicot))), (x0_ours, x0_slicot)


def test_fit_percent_bounds():
    y = np.sin(np.arange(100.0))[:, None]
    assert abs(common.fit_percent(y, y)[0] - 100.0) < 1e-12
    assert abs(common.fit_percent(y, np.full_like(y, y.mean()))[0]) < 1e-12


def test_validation_fit_recovers_x0_noise_free():
    rng = np.random.default_rng(3)
    a = np.array([[0.9, 0.2], [-0.2, 0.9]])
    b = np.array([[1.0], [0.5]])
    c = np.array([[1.0, -1.0]])
    d = np.array([[0.1]])
    x0 = np.array([3.0, -2.0])
    u = rng.standard_normal((500, 1))
    y = common.simulate(a, b, c, d, u, x0)
    fit, x0_est = common.validation_fit(a, b, c, d, u, y)
    assert fit[0] > 100 - 1e-9 and np.max(np.abs(x0_est - x0)) < 1e-9, (fit, x0_est)


def test_pole_matching_is_order_free():
    p = np.array([0.5 + 0.1j, 0.5 - 0.1j, -0.3, 0.9])
    q = p[::-1] + 1e-3
    assert abs(common.max_pole_error(q, p) - 1e-3) < 1e-12


def test_generator_deterministic_and_poles_true():
    with tempfile.TemporaryDirectory() as t1, tempfile.TemporaryDirectory() as t2:
        c1, _, tr1 = gen_data.generate("x", 7, 6, 2, 2, 2000, 0.1, t1, n_val=500)
        c2, _, _ = gen_data.generate("x", 7, 6, 2, 2, 2000, 0.1, t2, n_val=500)
        assert Path(c1).read_bytes() == Path(c2).read_bytes()
        import json

        truth = json.loads(Path(tr1).read_text())
        poles = [complex(*p) for p in truth["poles"]]
        assert common.max_pole_error(np.linalg.eigvals(np.array(truth["a"])), poles) < 1e-10
        assert max(abs(p) for p in poles) < 1
        u, y = gen_data.load_csv(c1)
        assert u.shape == (2000, 2) and y.shape == (2000, 2)
        assert Path(c1).read_text().splitlines()[0] == "u1,u2,y1,y2"


def test_fourbar_zero_and_slope():
    import flapper

    p = flapper.load_params()
    g = flapper.fourbar(p)
    assert abs(g(0.0)) < 1e-15
    slope = (g(1e-7) - g(-1e-7)) / 2e-7
    assert abs(slope * p["fourbar_l3"] - 1.0) < 0.05, slope  # the lever of eq. 6, T = 1/L3


def test_flapper_linear_limit():
    """Tiny drive below resonance, started on the linear steady state x = X sin(wt): the nonlinear
    solution stays within 1 % of X = F / (k_eq - m_eq w^2) with m_eq, k_eq of eq. 14, 16 at
    T = g'(0) (quadratic drag is negligible at this amplitude)."""
    import flapper

    p = flapper.load_params()
    g = flapper.fourbar(p)
    t_ = (g(1e-8) - g(-1e-8)) / 2e-8
    f_hz, amp_v = 60.0, 1.0
    w = 2 * math.pi * f_hz
    m_eq = p["actuator_mass"] + t_**2 * p["wing_inertia"]
    k_eq = p["actuator_stiffness"] + t_**2 * p["flexure_stiffness"]
    x_lin = p["blocked_force"] * amp_v / p["blocked_force_voltage"] / (k_eq - m_eq * w * w)
    t, x, _phi, _ = flapper.simulate(p, freq_hz=f_hz, amplitude_v=amp_v, duration_s=0.1, fs=20_000.0,
                                     rtol=1e-10, initial=(0.0, x_lin * w))
    err = np.max(np.abs(x - x_lin * np.sin(w * t)))
    assert err < 0.01 * abs(x_lin), (err, x_lin)


def main():
    tests = [(k, v) for k, v in globals().items() if k.startswith("test_") and callable(v)]
    passed = failed = 0
    for name, fn in tests:
        try:
            fn()
            passed += 1
            print(f"ok   {name}")
        except Exception:
            failed += 1
            print(f"FAIL {name}")
            traceback.print_exc()
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
