"""The package and the `hankel` command give the same results for the same data: identification,
model files both ways, reduction, conversion, validation, the flapper and P_T."""

import json

import numpy as np
import pytest

import hankel

DT = 1 / 12.5  # dryer: 0.08 s, given to the CLI as --fs 12.5


def same_model(ours, theirs, tol=1e-12):
    for name in ("a", "b", "c", "d"):
        want = getattr(theirs, name)
        got = getattr(ours, name)
        assert got.shape == want.shape, name
        scale = max(1.0, np.abs(want).max())
        assert np.abs(got - want).max() <= tol * scale, f"{name}: {np.abs(got - want).max()}"
    assert ours.dt == theirs.dt
    if theirs.k is None:
        assert ours.k is None
    else:
        np.testing.assert_allclose(ours.k, theirs.k, rtol=0, atol=tol * max(1.0, np.abs(theirs.k).max()))


@pytest.mark.parametrize(
    "flags, kwargs",
    [
        (["--order", "4"], dict(order=4)),
        (["--order", "3", "--method", "pi-moesp", "--detrend", "mean"], dict(order=3, method="pi-moesp", detrend="mean")),
        ([], {}),  # the defaults: method and order chosen on held-out data
        (["--order", "4", "--refine"], dict(order=4, refine=True)),
        (["--order", "5", "--bd", "simulation-error", "--method", "n4sid"], dict(order=5, bd="simulation-error", method="n4sid")),
    ],
)
def test_dryer_identification_equals_the_clis_model_file(cli, data_dir, dryer, tmp_path, flags, kwargs):
    out = tmp_path / "m.json"
    cli("identify", data_dir / "daisy" / "dryer.dat", "--input", "1", "--output", "2", "--fs", "12.5", *flags, "--out", out)
    theirs = hankel.load(out)
    ours = hankel.identify(*dryer, DT, **kwargs)
    same_model(ours, theirs)
    np.testing.assert_allclose(ours.singular_values, theirs.singular_values, rtol=1e-12)
    assert ours.order == theirs.order
    assert ours.method == theirs.method
    assert ours.order_reason == theirs.order_reason
    np.testing.assert_allclose(ours.excited_band_hz, theirs.excited_band_hz, rtol=1e-12)


def test_several_experiments_equal_the_cli_with_several_files(cli, dryer, tmp_path):
    u, y = dryer
    parts = [(u[:600], y[:600]), (u[600:], y[600:])]
    files = []
    for i, (ui, yi) in enumerate(parts):
        f = tmp_path / f"part{i}.csv"
        np.savetxt(f, np.c_[ui, yi], delimiter=",", header="u,y", comments="", fmt="%.17g")
        files.append(f)
    out = tmp_path / "m.json"
    cli("identify", *files, "--input", "u", "--output", "y", "--fs", "12.5", "--order", "4", "--detrend", "linear", "--out", out)
    theirs = hankel.load(out)
    ours = hankel.identify(parts, dt=DT, order=4, detrend="linear")
    same_model(ours, theirs)
    assert len(ours.provenance["x0_per_experiment"]) == 2
    np.testing.assert_allclose(
        np.array(ours.provenance["x0_per_experiment"]), np.array(theirs.provenance["x0_per_experiment"]), rtol=0, atol=1e-10
    )
    # Several experiments are not one joined record.
    joined = hankel.identify(u, y, DT, order=4, detrend="linear")
    assert np.abs(joined.a - ours.a).max() > 1e-6


def test_a_model_file_the_cli_wrote_loads_and_saves_byte_for_byte(cli, data_dir, tmp_path):
    out = tmp_path / "m.json"
    cli("identify", data_dir / "daisy" / "dryer.dat", "--input", "1", "--output", "2", "--fs", "12.5", "--order", "4", "--out", out)
    m = hankel.load(out)
    again = tmp_path / "again.json"
    m.save(again)
    assert again.read_bytes() == out.read_bytes()
    assert m.provenance["program"] == "hankel"


def test_the_cli_reads_what_python_wrote(cli, dryer, tmp_path):
    m = hankel.identify(*dryer, DT, order=4)
    f = tmp_path / "py.json"
    m.save(f)
    shown = json.loads(cli("show", f, "--json").stdout)
    assert shown["order"] == 4
    ours = sorted((complex(p) for p in m.poles()), key=lambda z: (round(z.real, 9), z.imag))
    theirs = sorted((complex(p["re"], p["im"]) for p in shown["poles"]), key=lambda z: (round(z.real, 9), z.imag))
    np.testing.assert_allclose(ours, theirs, rtol=1e-12)
    # And reduces it as it reduces its own, over the band the data excited.
    cli("reduce", f, "--order", "2", "--out", tmp_path / "r_cli.json")
    same_model(hankel.reduce(m, 2), hankel.load(tmp_path / "r_cli.json"))


@pytest.mark.parametrize("flags, kwargs", [([], {}), (["--band", "all"], dict(band="all")),
                                           (["--method", "singular-perturbation", "--band", "all"], dict(method="singular-perturbation", band="all"))])
def test_reduce_equals_the_cli(cli, data_dir, tmp_path, flags, kwargs):
    full = tmp_path / "m.json"
    cli("identify", data_dir / "daisy" / "dryer.dat", "--input", "1", "--output", "2", "--fs", "12.5", "--order", "6", "--out", full)
    out = tmp_path / "r.json"
    cli("reduce", full, "--order", "3", *flags, "--out", out)
    theirs = hankel.load(out)
    ours = hankel.reduce(hankel.load(full), 3, **kwargs)
    same_model(ours, theirs)
    np.testing.assert_allclose(ours.hankel_singular_values, theirs.hankel_singular_values, rtol=1e-12)


def test_convert_equals_the_cli(cli, data_dir, tmp_path):
    full = tmp_path / "m.json"
    cli("identify", data_dir / "daisy" / "dryer.dat", "--input", "1", "--output", "2", "--fs", "12.5", "--order", "3", "--out", full)
    cli("convert", full, "--to", "continuous", "--out", tmp_path / "c.json")
    cli("convert", tmp_path / "c.json", "--to", "discrete", "--dt", "0.02", "--method", "tustin", "--out", tmp_path / "d.json")
    m = hankel.load(full)
    c = m.to_continuous()
    same_model(c, hankel.load(tmp_path / "c.json"))
    same_model(c.to_discrete(0.02, method="tustin"), hankel.load(tmp_path / "d.json"))
    assert c.excited_band_hz == m.excited_band_hz


def test_validate_equals_the_cli(cli, data_dir, dryer, tmp_path):
    full = tmp_path / "m.json"
    cli("identify", data_dir / "daisy" / "dryer.dat", "--input", "1", "--output", "2", "--fs", "12.5", "--order", "4", "--out", full)
    theirs = json.loads(cli("validate", full, data_dir / "daisy" / "dryer.dat", "--input", "1", "--output", "2", "--fs", "12.5", "--json").stdout)
    ours = hankel.validate(hankel.load(full), *dryer)
    o, t = ours["experiments"][0]["outputs"][0], theirs["experiments"][0]["outputs"][0]
    assert o["simulation_fit_percent"] == pytest.approx(t["simulation_fit_percent"], rel=1e-12)
    assert o["prediction_fit_percent"] == pytest.approx(t["prediction_fit_percent"], rel=1e-12)
    assert ours["fit_percent"].shape == (1,)
    assert ours["fit_percent"][0] == o["simulation_fit_percent"]
    np.testing.assert_allclose(o["residual_autocorrelation"]["values"], t["residual_autocorrelation"]["values"], rtol=1e-9, atol=1e-12)
    assert ours["residual_tests_pass"] == theirs["residual_tests_pass"]
    assert ours["experiments"][0]["simulated"].shape == (1000,)


@pytest.mark.parametrize("kwargs", [dict(excitation="noise", seed=3), dict(excitation="chirp", seed=1, amplitude=0.5),
                                    dict(preset="linear", excitation="prbs", seed=9)])
def test_flapper_is_bit_for_bit_the_clis_log(cli, tmp_path, kwargs):
    flags = []
    for k, v in kwargs.items():
        flags += [f"--{k}", str(v)]
    out = tmp_path / "log.csv"
    cli("simulate", *flags, "--duration", "0.2", "--fs", "10000", "--out", out)
    header = out.read_text().splitlines()[0].split(",")
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    ours = hankel.simulate_flapper(**kwargs, duration=0.2, fs=10000)
    assert sorted(header) == sorted(k for k in ours if k != "metadata")
    for i, name in enumerate(header):
        assert ours[name].dtype == np.float64
        np.testing.assert_array_equal(ours[name], table[:, i], err_msg=name)
    sidecar = json.loads((tmp_path / "log.csv.json").read_text())
    assert ours["metadata"]["seed"] == sidecar["seed"]
    assert ours["metadata"]["parameters"] == sidecar["parameters"]


def test_theory_equals_the_cli(cli, tmp_path):
    theirs = json.loads(cli("theory", "--json", "--out", tmp_path / "pt.json").stdout)
    pt, info = hankel.theory()
    for key in ("m_eq_kg", "b_eq_n_s_per_m", "k_eq_n_per_m", "zeta", "f_n_hz", "f_peak_hz"):
        assert info[key] == theirs[key], key
    assert info["errata"] == theirs["errata"]
    assert info["table_i"] == theirs["table_i"]
    same_model(pt, hankel.load(tmp_path / "pt.json"), tol=0)
