"""The Python surface: shapes, dtypes and NaN refused with messages naming the argument,
HankelError, save/load, several experiments, python-control, and the GIL released."""

import json
import threading
import time

import numpy as np
import pytest

import hankel

DT = 0.08


@pytest.fixture(scope="module")
def model(dryer):
    return hankel.identify(*dryer, DT, order=4)


def test_hankel_error_is_a_value_error():
    assert issubclass(hankel.HankelError, ValueError)


def test_the_model_object(model, dryer):
    u, y = dryer
    n = model.order
    assert n == 4
    assert model.a.shape == (4, 4) and model.b.shape == (4, 1)
    assert model.c.shape == (1, 4) and model.d.shape == (1, 1)
    assert model.k.shape == (4, 1)
    assert model.dt == DT
    assert model.a.flags["C_CONTIGUOUS"] and model.a.dtype == np.float64
    assert model.singular_values.shape == (10,)
    assert np.all(np.diff(model.singular_values) <= 0)
    p = model.poles()
    assert p.dtype == np.complex128 and p.shape == (4,)
    np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(np.linalg.eigvals(model.a)), rtol=1e-10)
    assert model.is_stable()
    g = model.freqresp(np.linspace(0, 6, 7))
    assert g.shape == (1, 1, 7) and g.dtype == np.complex128
    np.testing.assert_allclose(g[0, 0, 0], model.dc_gain()[0, 0], rtol=1e-12)
    # simulate from x0 is numpy's own recursion
    x0 = np.arange(4.0) / 10
    ys = model.simulate(u[:50], x0=x0)
    x = x0.copy()
    want = []
    for uk in u[:50]:
        want.append((model.c @ x + model.d[:, 0] * uk)[0])
        x = model.a @ x + model.b[:, 0] * uk
    np.testing.assert_allclose(ys, want, rtol=1e-12, atol=1e-12)
    assert ys.shape == (50,)
    assert model.simulate(u[:50, None]).shape == (50, 1)
    assert "4 state(s)" in repr(model)
    assert model.explanation.startswith("Subspace identification")


def test_save_load_round_trip(model, tmp_path):
    f = tmp_path / "m.json"
    model.save(f)
    back = hankel.load(f)
    for name in ("a", "b", "c", "d", "k", "x0", "singular_values"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    assert back.dt == model.dt
    assert back.excited_band_hz == model.excited_band_hz
    assert back.to_json() == model.to_json()
    assert f.read_text().startswith('{\n  "format": "hankel-model/1"') or '"hankel-model/1"' in f.read_text()


def test_a_hand_written_file_loads(tmp_path):
    f = tmp_path / "hand.json"
    f.write_text('{"a": [[0.5]], "b": [[1]], "c": [[2]], "d": [[0]], "dt": 0.1}')
    m = hankel.load(f)
    assert m.order == 1 and m.dt == 0.1 and m.k is None and m.singular_values is None
    assert m.freqresp([0.0])[0, 0, 0] == pytest.approx(2 / 0.5)


def test_bad_model_files_name_the_file_and_key(tmp_path):
    f = tmp_path / "bad.json"
    f.write_text('{"a": [[0.5]], "b": [[1]], "c": [[2, 3]], "d": [[0]]}')
    with pytest.raises(hankel.HankelError, match="bad.json"):
        hankel.load(f)
    f.write_text('{"a": [[0.5]], "a": [[1]], "b": [[1]], "c": [[2]], "d": [[0]]}')
    with pytest.raises(hankel.HankelError, match="`a`"):
        hankel.load(f)
    with pytest.raises(hankel.HankelError, match="cannot read"):
        hankel.load(tmp_path / "missing.json")


def test_multi_input_multi_output_shapes():
    rng = np.random.default_rng(3)
    a = np.diag([0.9, 0.5, -0.3])
    b = rng.standard_normal((3, 2))
    c = rng.standard_normal((2, 3))
    true = hankel.Model(a, b, c, np.zeros((2, 2)), 1.0)
    u = rng.standard_normal((800, 2))
    y = true.simulate(u)
    assert y.shape == (800, 2)
    m = hankel.identify(u, y, 1.0, order=3, method="moesp")
    np.testing.assert_allclose(np.sort(m.poles().real), [-0.3, 0.5, 0.9], atol=1e-8)
    assert m.freqresp([0.1, 0.2]).shape == (2, 2, 2)
    r = hankel.validate(m, u, y)
    assert r["fit_percent"].shape == (2,) and np.all(r["fit_percent"] > 99.9)
    r2 = hankel.validate(m, [(u[:400], y[:400]), (u[400:], y[400:])])
    assert r2["fit_percent"].shape == (2, 2)


def test_integer_and_list_inputs_are_read_as_float(dryer):
    u, y = dryer
    a = hankel.identify(u, y, DT, order=2)
    b = hankel.identify(list(u), list(y), DT, order=2)
    np.testing.assert_array_equal(a.a, b.a)
    m = hankel.Model([[1]], [[1]], [[1]], [[0]], 1.0)  # integer matrices: an accumulator
    assert m.a.dtype == np.float64
    np.testing.assert_array_equal(m.simulate(np.array([1, 2, 3])), [0.0, 1.0, 3.0])
    # A non-contiguous view is read through its strides.
    two = np.c_[u, u]
    c = hankel.identify(two[:, 1], y, DT, order=2)
    np.testing.assert_array_equal(a.a, c.a)


@pytest.mark.parametrize(
    "u, y, match",
    [
        (np.zeros((10, 2, 2)), np.zeros(10), "u: expected a 1-D array"),
        (np.zeros(0), np.zeros(0), "u: no samples"),
        (np.zeros((10, 0)), np.zeros(10), "u: no channels"),
        (np.ones(10), np.ones(9), "u has 10 samples but y has 9"),
    ],
)
def test_bad_shapes(u, y, match):
    with pytest.raises(hankel.HankelError, match=match):
        hankel.identify(u, y, DT)


def test_nan_and_inf_name_the_sample(dryer):
    u, y = dryer
    bad = y.copy()
    bad[17] = np.nan
    with pytest.raises(hankel.HankelError, match=r"y\[17\] is NaN"):
        hankel.identify(u, bad, DT)
    bad2 = np.c_[u, u]
    bad2[3, 1] = np.inf
    with pytest.raises(hankel.HankelError, match=r"u\[3, 1\] is inf"):
        hankel.identify(bad2, y, DT)


@pytest.mark.parametrize("bad", [np.ones(10, dtype=complex), np.array(["a"] * 10), np.array([object()] * 10), "abc", None, 1 + 2j])
def test_wrong_dtypes_are_type_errors(bad):
    with pytest.raises(TypeError, match="u: expected"):
        hankel.identify(bad, np.ones(10), DT)


def test_bad_settings(dryer):
    u, y = dryer
    for kwargs, match in [
        (dict(order=0), "order: expected a positive whole number"),
        (dict(order="five"), "order: expected"),
        (dict(order=3, order_max=5), "order_max applies only"),
        (dict(method="ls"), "method: expected"),
        (dict(detrend="quadratic"), "detrend"),
        (dict(bd="x"), "bd: expected"),
        (dict(horizon=1), "horizon: expected at least 2"),
        (dict(order=600), "samples, but at least"),
        (dict(horizon=10**7), "memory"),
        (dict(order=10**5), "memory"),  # the default horizon n + 2 sizes the correlation matrix
    ]:
        with pytest.raises(hankel.HankelError, match=match):
            hankel.identify(u, y, DT, **kwargs)
    with pytest.raises(TypeError, match="order"):
        hankel.identify(u, y, DT, order=2.5)
    for dt in (0.0, -1.0, float("nan")):
        with pytest.raises(hankel.HankelError, match="dt: expected a positive"):
            hankel.identify(u, y, dt)
    with pytest.raises(hankel.HankelError, match="dt: the sample time"):
        hankel.identify(u, y)
    with pytest.raises(hankel.HankelError, match="zero in every sample"):
        hankel.identify(u, np.zeros_like(y), DT)
    with pytest.raises(TypeError, match=r"experiments\[1\]: expected a pair"):
        hankel.identify([(u, y), u], dt=DT)


def test_bad_arguments_of_model_methods(model, dryer):
    u, _ = dryer
    with pytest.raises(hankel.HankelError, match="u: the model has 1 input"):
        model.simulate(np.c_[u, u])
    with pytest.raises(hankel.HankelError, match="x0: expected 4 entries"):
        model.simulate(u, x0=np.zeros(3))
    with pytest.raises(hankel.HankelError, match=r"f_hz\[1\] is NaN"):
        model.freqresp([1.0, np.nan])
    with pytest.raises(hankel.HankelError, match="non-negative"):
        model.freqresp([-1.0])
    with pytest.raises(hankel.HankelError, match="already discrete"):
        model.to_discrete(0.1)
    with pytest.raises(hankel.HankelError, match="order: expected 1 <= order < 4"):
        hankel.reduce(model, 4)
    with pytest.raises(hankel.HankelError, match="band"):
        hankel.reduce(model, 2, band=(10.0, 1.0))
    with pytest.raises(hankel.HankelError, match="method: expected"):
        hankel.reduce(model, 2, method="magic")
    with pytest.raises(hankel.HankelError, match="continuous-time"):
        model.to_continuous().simulate(u)
    with pytest.raises(hankel.HankelError, match="dimension"):
        hankel.Model(np.eye(2), np.ones((3, 1)), np.ones((1, 2)), np.zeros((1, 1)))
    with pytest.raises(hankel.HankelError, match="continuous-time"):
        hankel.validate(model.to_continuous(), u, u)


def test_flapper_errors():
    with pytest.raises(hankel.HankelError, match="unknown preset"):
        hankel.simulate_flapper("no-such-fly")
    with pytest.raises(hankel.HankelError, match="excitation"):
        hankel.simulate_flapper(excitation="square")
    with pytest.raises(hankel.HankelError, match="duration: expected a positive"):
        hankel.simulate_flapper(duration=-1)
    with pytest.raises(hankel.HankelError, match="outside the fourbar's range.*largest"):
        hankel.simulate_flapper(excitation="sine", amplitude=20.0, duration=0.05)


def test_to_control(model):
    control = pytest.importorskip("control")
    sys = model.to_control()
    assert isinstance(sys, control.StateSpace)
    assert sys.dt == DT
    np.testing.assert_allclose(np.sort_complex(control.poles(sys)), np.sort_complex(model.poles()), rtol=1e-12)
    f = np.array([0.1, 1.0, 3.0])
    theirs = sys(np.exp(2j * np.pi * f * DT))
    np.testing.assert_allclose(np.squeeze(theirs), model.freqresp(f)[0, 0], rtol=1e-10)
    cont = model.to_continuous().to_control()
    assert cont.dt == 0
    np.testing.assert_allclose(np.squeeze(cont(2j * np.pi * f)), model.to_continuous().freqresp(f)[0, 0], rtol=1e-10)


def test_the_gil_is_released_while_the_library_computes():
    done = threading.Event()
    span = {}

    def work():
        span["start"] = time.perf_counter()
        hankel.simulate_flapper(duration=40, fs=10000)
        span["end"] = time.perf_counter()
        done.set()

    worker = threading.Thread(target=work)
    stamps = []
    worker.start()
    while not done.is_set():
        stamps.append(time.perf_counter())  # pure Python: runs only while this thread holds the GIL
        for _ in range(200):
            pass
    worker.join()
    inside = [t for t in stamps if span["start"] <= t <= span["end"]]
    edges = [span["start"], *inside, span["end"]]
    longest_gap = max(b - a for a, b in zip(edges, edges[1:]))
    elapsed = span["end"] - span["start"]
    # Held through the run, the GIL would stop this loop for all of it (one gap = elapsed);
    # released, the loop goes on beside it, stopped only by the scheduler's short pauses.
    assert elapsed > 0.05
    assert len(inside) > 10
    assert longest_gap < 0.5 * elapsed, (longest_gap, elapsed)


def test_the_covariance_is_the_clis_and_its_deviations_shrink_with_the_data(tmp_path, cli):
    rng = np.random.default_rng(1)
    truth = hankel.Model(a=[[0.9, 0.3], [-0.3, 0.9]], b=[[1], [0]], c=[[1, 0]], d=[[0]], dt=1e-3)

    def identified(samples):
        u = rng.standard_normal(samples)
        y = truth.simulate(u)
        y = y + 0.05 * np.std(y) * rng.standard_normal(y.shape)
        return hankel.identify(u, y, 1e-3, order=2, refine=True)

    m = identified(3000)
    assert m.covariance is not None and m.covariance.shape[0] == 4 + 2 + 2 + 1
    assert "output-error" in m.covariance_method
    poles = m.pole_std()
    assert len(poles) == 2 and all(p["f_n_hz_std"] > 0 for p in poles)
    mag, phase = m.freqresp_std([1.0, 10.0, 100.0])
    assert mag.shape == (1, 1, 3) and phase.shape == (1, 1, 3) and np.all(mag > 0)
    # the file keeps it, and the CLI reads the same deviations from it
    m.save(tmp_path / "m.json")
    shown = json.loads(cli("show", tmp_path / "m.json", "--json").stdout)
    for a, b in zip(poles, shown["poles"]):
        assert a["f_n_hz_std"] == pytest.approx(b["f_n_hz_std"], rel=1e-12)
    # sixteen times the data: a quarter of the deviation, within the estimates' own scatter
    more = identified(48000)
    ratio = more.pole_std()[0]["f_n_hz_std"] / poles[0]["f_n_hz_std"]
    assert 0.2 < ratio < 0.32, ratio
    never = hankel.identify(rng.standard_normal(500), rng.standard_normal(500), 1e-3, order=2, covariance="never")
    assert never.covariance is None
    with pytest.raises(hankel.HankelError, match="no covariance"):
        never.pole_std()
    with pytest.raises(hankel.HankelError, match="covariance"):
        hankel.identify(rng.standard_normal(500), rng.standard_normal(500), 1e-3, order=2, covariance="sometimes")


def test_reduce_carries_the_covariance_as_the_command_line_does(tmp_path, cli):
    rng = np.random.default_rng(3)
    # two well separated modes: reduced to one, the slow mode's uncertainty must survive
    truth = hankel.Model(
        a=[[0.95, 0.2, 0, 0], [-0.2, 0.95, 0, 0], [0, 0, 0.3, 0.4], [0, 0, -0.4, 0.3]],
        b=[[1], [0], [1], [0]], c=[[1, 0, 0.5, 0]], d=[[0]], dt=1e-3)
    u = rng.standard_normal(4000)
    y = truth.simulate(u)
    m = hankel.identify(u, y + 0.05 * np.std(y) * rng.standard_normal(y.shape), 1e-3, order=4, refine=True)
    assert m.covariance is not None
    r = hankel.reduce(m, 2, band="all")
    assert r.covariance is not None and "carried through the reduction to order 2" in r.covariance_method
    assert all(p["f_n_hz_std"] > 0 for p in r.pole_std())
    # the same standard deviations as `hankel reduce` gives
    m.save(tmp_path / "m.json")
    cli("reduce", tmp_path / "m.json", "--order", "2", "--band", "all", "--out", tmp_path / "r.json")
    shown = json.loads(cli("show", tmp_path / "r.json", "--json").stdout)
    by_f = lambda poles: sorted(poles, key=lambda p: p["f_n_hz"])  # noqa: E731
    for a, b in zip(by_f(r.pole_std()), by_f(shown["poles"])):
        assert a["f_n_hz_std"] == pytest.approx(b["f_n_hz_std"], rel=1e-9)
    # never: none, and a balancing-free reduction says why it carries none
    assert hankel.reduce(m, 2, band="all", covariance="never").covariance is None
    free = hankel.reduce(m, 2, band="all", method="balancing-free")
    assert free.covariance is None
    assert any("no unique coordinates" in w for w in free.warnings)
    with pytest.raises(hankel.HankelError, match="covariance"):
        hankel.reduce(m, 2, covariance="sometimes")


def test_to_continuous_and_to_discrete_carry_the_covariance_as_convert_does(tmp_path, cli):
    rng = np.random.default_rng(2)
    truth = hankel.Model(a=[[0.9, 0.3], [-0.3, 0.9]], b=[[1], [0]], c=[[1, 0]], d=[[0]], dt=1e-3)
    u = rng.standard_normal(3000)
    y = truth.simulate(u)
    m = hankel.identify(u, y + 0.05 * np.std(y) * rng.standard_normal(y.shape), 1e-3, order=2, refine=True)
    c = m.to_continuous()
    assert c.covariance is not None and "carried through zoh" in c.covariance_method
    # d2c keeps f_n and zeta (s = ln z / dt), so their deviations are the discrete model's
    by_f = lambda poles: sorted(poles, key=lambda p: p["f_n_hz"])  # noqa: E731
    for a, b in zip(by_f(m.pole_std()), by_f(c.pole_std())):
        assert b["f_n_hz_std"] == pytest.approx(a["f_n_hz_std"], rel=1e-4)
        assert b["zeta_std"] == pytest.approx(a["zeta_std"], rel=1e-4)
    # the same factor as the command line's convert
    m.save(tmp_path / "m.json")
    cli("convert", tmp_path / "m.json", "--to", "continuous", "--out", tmp_path / "c.json")
    shown = json.loads(cli("show", tmp_path / "c.json", "--json").stdout)
    for a, b in zip(by_f(c.pole_std()), by_f(shown["poles"])):
        assert a["f_n_hz_std"] == pytest.approx(b["f_n_hz_std"], rel=1e-9)
    back = c.to_discrete(1e-3)
    assert back.covariance is not None
    for a, b in zip(by_f(m.pole_std()), by_f(back.pole_std())):
        assert b["f_n_hz_std"] == pytest.approx(a["f_n_hz_std"], rel=1e-4)
