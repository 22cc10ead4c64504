//! The `hankel` Python module: a thin layer over the library crates (`subspace`, `lti`,
//! `flapper`, `fwmav`). It checks arguments, releases the GIL while the libraries compute, and
//! converts results to numpy; every numerical decision is the libraries'. See docs/python.md.

mod arrays;
mod errors;
mod model;

use arrays::{Signal, signal};
use errors::{HankelError, OrHankel, hankel_error};
use faer::Mat;
use lti::Model;
use lti::reduce::covariance::{AUTO_CARRY_SECONDS, Reducer, ReductionDone, carry_cost, reduced_covariance};
use lti::reduce::frequency_limited::frequency_limited_truncation;
use lti::reduce::{TruncationMethod, balanced_truncation, singular_perturbation, stable_part};
use model::{PyModel, json_to_py, provenance};
use numpy::PyArray1;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::json;
use std::path::PathBuf;
use subspace::data::{Detrend, Experiment};
use subspace::identify::{BdMethod, Identification, IdentifyError, Method, Order};
use subspace::refine::{RefineOptions, refine_output_error};

/// Memory a job may ask for: `MemAvailable` of /proc/meminfo (no limit where it cannot be read).
fn check_memory(what: &str, bytes: f64) -> PyResult<()> {
    let available = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    match available {
        Some(avail) if bytes > avail => Err(hankel_error(format!(
            "{what} needs about {:.3} GB of memory, more than the {:.3} GB available",
            bytes / 1e9,
            avail / 1e9
        ))),
        _ => Ok(()),
    }
}

/// The experiments an identify/validate call was given: `(u, y)` or a list of `(u, y)` pairs.
struct Experiments {
    list: Vec<Experiment>,
    several: bool,
    /// Whether `y` was given 1-D (results per output are then flat too).
    y_flat: bool,
}

fn experiments<'py>(
    py: Python<'py>,
    u: &Bound<'py, PyAny>,
    y: Option<&Bound<'py, PyAny>>,
) -> PyResult<Experiments> {
    let pairs: Vec<(Bound<'py, PyAny>, Bound<'py, PyAny>, String, String)> = match y {
        Some(y) => vec![(u.clone(), y.clone(), "u".into(), "y".into())],
        None => {
            if !(u.is_instance_of::<PyList>() || u.is_instance_of::<PyTuple>()) {
                return Err(PyTypeError::new_err(
                    "expected u and y arrays, or a list of (u, y) pairs (one per experiment)",
                ));
            }
            let mut v = Vec::new();
            for (i, item) in u.try_iter()?.enumerate() {
                let item = item?;
                let pair: Vec<Bound<'py, PyAny>> =
                    if item.is_instance_of::<PyList>() || item.is_instance_of::<PyTuple>() {
                        item.try_iter()?.collect::<PyResult<_>>()?
                    } else {
                        Vec::new()
                    };
                if pair.len() != 2 {
                    return Err(PyTypeError::new_err(format!(
                        "experiments[{i}]: expected a pair (u, y) of arrays, got {}",
                        item.get_type().name()?
                    )));
                }
                v.push((
                    pair[0].clone(),
                    pair[1].clone(),
                    format!("experiments[{i}] u"),
                    format!("experiments[{i}] y"),
                ));
            }
            if v.is_empty() {
                return Err(hankel_error("no experiments: the list of (u, y) pairs is empty"));
            }
            v
        }
    };
    let several = y.is_none();
    let mut list = Vec::with_capacity(pairs.len());
    let mut y_flat = true;
    for (i, (u, y, un, yn)) in pairs.iter().enumerate() {
        let Signal { mat: um, .. } = signal(py, u, un)?;
        let Signal { mat: ym, one_d } = signal(py, y, yn)?;
        y_flat &= one_d;
        if um.nrows() != ym.nrows() {
            return Err(hankel_error(format!(
                "{un} has {} samples but {yn} has {}: one row per sample in both",
                um.nrows(),
                ym.nrows()
            )));
        }
        if let Some(first) = list.first() {
            let first: &Experiment = first;
            if first.n_inputs() != um.ncols() || first.n_outputs() != ym.ncols() {
                return Err(hankel_error(format!(
                    "experiment {}: {} input(s) and {} output(s), but experiment 1 has {} and {}",
                    i + 1,
                    um.ncols(),
                    ym.ncols(),
                    first.n_inputs(),
                    first.n_outputs()
                )));
            }
        }
        list.push(Experiment { u: um, y: ym, source: format!("experiment {}", i + 1) });
    }
    Ok(Experiments { list, several, y_flat })
}

fn parse_order(order: &Bound<'_, PyAny>, max: Option<usize>) -> PyResult<(Order, String)> {
    if order.is_instance_of::<PyString>() {
        let text: String = order.extract()?;
        let t = text.trim().to_ascii_lowercase();
        return match t.as_str() {
            "auto" => Ok((Order::Auto { max }, t)),
            "gap" => Ok((Order::LargestGap { max }, t)),
            _ => Err(hankel_error(format!(
                "order: expected a positive whole number, \"auto\" or \"gap\", got \"{text}\""
            ))),
        };
    }
    if order.is_instance_of::<PyBool>() || !order.is_instance_of::<PyInt>() {
        return Err(PyTypeError::new_err(format!(
            "order: expected a positive whole number, \"auto\" or \"gap\", got {}",
            order.get_type().name()?
        )));
    }
    if max.is_some() {
        return Err(hankel_error("order_max applies only to order=\"auto\" or \"gap\""));
    }
    match order.extract::<i64>() {
        Ok(n) if n > 0 => Ok((Order::Fixed(n as usize), n.to_string())),
        Ok(n) => Err(hankel_error(format!(
            "order: expected a positive whole number, \"auto\" or \"gap\", got {n}"
        ))),
        Err(_) => Err(hankel_error("order: too large")),
    }
}

fn parse_method(text: &str) -> PyResult<(Method, bool)> {
    match text.trim().to_ascii_lowercase().as_str() {
        "auto" => Ok((Method::Moesp, true)),
        "moesp" => Ok((Method::Moesp, false)),
        "pi-moesp" | "pi_moesp" | "pimoesp" => Ok((Method::PiMoesp, false)),
        "n4sid" => Ok((Method::N4sid, false)),
        "cva" => Ok((Method::Cva, false)),
        _ => Err(hankel_error(format!(
            "method: expected \"auto\", \"moesp\", \"pi-moesp\", \"n4sid\" or \"cva\", got \"{text}\""
        ))),
    }
}

fn parse_bd(text: &str) -> PyResult<BdMethod> {
    match text.trim().to_ascii_lowercase().as_str() {
        "states" => Ok(BdMethod::States),
        "simulation-error" | "simulation_error" => Ok(BdMethod::SimulationError),
        "n4sid" => Ok(BdMethod::N4sid),
        _ => Err(hankel_error(format!(
            "bd: expected \"states\", \"simulation-error\" or \"n4sid\", got \"{text}\""
        ))),
    }
}

fn names(given: Option<Vec<String>>, count: usize, what: &str) -> PyResult<Option<Vec<String>>> {
    match given {
        Some(g) if g.len() != count => {
            Err(hankel_error(format!("{what}: expected {count} names (one per column), got {}", g.len())))
        }
        other => Ok(other),
    }
}

/// identify(u, y=None, dt=None, *, order="auto", order_max=None, horizon=None, method="auto",
/// detrend="none", feedthrough=True, stable=True, bd="states", refine=False, inputs=None,
/// outputs=None, label=None) -> Model
///
/// Subspace identification of a discrete-time model from input u ((N,) or (N, m)) and output y
/// ((N,) or (N, l)) sampled every dt seconds; or, with a list of (u, y) pairs as the first
/// argument, from several experiments of one system (never joined end to start). The defaults
/// are those of `hankel identify`: the weighting chosen by held-out simulation fit, the order by
/// held-out validation, an unstable estimate's unstable poles reflected (stable=False keeps it).
///
/// order: a positive int, "auto" or "gap" (SLICOT's largest-gap rule); order_max bounds them.
/// horizon: past and future block rows s. method: "auto", "moesp", "pi-moesp", "n4sid", "cva".
/// detrend: "none", "mean" or "linear", per experiment and channel. feedthrough=False fixes D = 0.
/// bd: how B, D are estimated ("states", "simulation-error", "n4sid"). refine=True minimises the
/// simulation error from the subspace estimate (Levenberg-Marquardt); K is then dropped.
/// covariance: "auto" (the default: when it is estimated to take at most 5 s and 512 MB; always
/// after refine), "always" or "never": the asymptotic output-error covariance of the parameters
/// (Model.covariance, Model.pole_std(), Model.freqresp_std()); a skipped one is said in warnings.
/// Raises HankelError with the library's message when the data or settings cannot support it.
#[pyfunction]
#[pyo3(signature = (u, y=None, dt=None, *, order=None, order_max=None, horizon=None, method="auto",
    detrend="none", feedthrough=true, stable=true, bd="states", refine=false, covariance="auto", inputs=None,
    outputs=None, label=None))]
#[allow(clippy::too_many_arguments)]
fn identify<'py>(
    py: Python<'py>,
    u: &Bound<'py, PyAny>,
    y: Option<&Bound<'py, PyAny>>,
    dt: Option<&Bound<'py, PyAny>>,
    order: Option<&Bound<'py, PyAny>>,
    order_max: Option<usize>,
    horizon: Option<usize>,
    method: &str,
    detrend: &str,
    feedthrough: bool,
    stable: bool,
    bd: &str,
    refine: bool,
    covariance: &str,
    inputs: Option<Vec<String>>,
    outputs: Option<Vec<String>>,
    label: Option<String>,
) -> PyResult<PyModel> {
    if !matches!(covariance, "auto" | "always" | "never") {
        return Err(hankel_error(format!(
            "covariance: expected \"auto\", \"always\" or \"never\", got {covariance:?}"
        )));
    }
    // identify([(u1, y1), ...], 0.01): the second positional argument is then the sample time.
    let (y, dt) = match (y, dt) {
        (Some(y), None)
            if y.is_instance_of::<PyFloat>()
                || (y.is_instance_of::<PyInt>() && !y.is_instance_of::<PyBool>()) =>
        {
            (None, Some(y.clone()))
        }
        (y, dt) => (y, dt.cloned()),
    };
    let dt: f64 = match dt {
        None => return Err(hankel_error("dt: the sample time in seconds is needed")),
        Some(d) => d.extract().map_err(|_| PyTypeError::new_err("dt: expected a number of seconds"))?,
    };
    if !(dt.is_finite() && dt > 0.0) {
        return Err(hankel_error(format!("dt: expected a positive number of seconds, got {dt}")));
    }
    let auto = PyString::new(py, "auto").into_any();
    let (order, order_selection) = parse_order(order.unwrap_or(&auto), order_max)?;
    let (method_fixed, auto_method) = parse_method(method)?;
    let how: Detrend = detrend.parse().or_hankel("detrend")?;
    let bd_method = parse_bd(bd)?;
    if horizon.is_some_and(|s| s < 2) {
        return Err(hankel_error(format!(
            "horizon: expected at least 2 block rows, got {}",
            horizon.unwrap_or_default()
        )));
    }
    let mut data = experiments(py, u, y)?;
    let (m, l) = (data.list[0].n_inputs(), data.list[0].n_outputs());
    let inputs = names(inputs, m, "inputs")?;
    let outputs = names(outputs, l, "outputs")?;
    let mut builder = Identification::builder().method(method_fixed);
    if auto_method {
        builder = builder.auto_method();
    }
    let mut builder = builder.order(order).feedthrough(feedthrough).stable(stable).bd_method(bd_method);
    if let Some(s) = horizon {
        builder = builder.horizon(s);
    }
    let settings = builder.build().or_hankel("")?;
    // The horizon the library will use sizes the correlation matrix, p × p with p = 2 s (m + l),
    // its R factor and a copy: about 24 p² bytes.
    let shortest = data.list.iter().map(|e| e.n_samples()).min();
    let (s, _) = settings.horizons_for(m, l, shortest);
    let p = 2.0 * s as f64 * (m + l) as f64;
    check_memory(&format!("horizon {s} with {m} input(s) and {l} output(s)"), 24.0 * p * p)?;

    let trends: Vec<subspace::data::Trend> =
        data.list.iter_mut().map(|e| subspace::data::detrend(e, how)).collect();
    let output_names: Vec<String> = match &outputs {
        Some(n) => n.clone(),
        None => (1..=l).map(|j| format!("output {j}")).collect(),
    };
    subspace::identify::check_experiment_outputs_not_zero(&output_names, &data.list, how).or_hankel("")?;
    let exps = &data.list;
    let started = std::time::Instant::now();
    let (id, refined, band) = py
        .detach(|| -> Result<_, String> {
            let id = settings.run(exps, dt).map_err(|e: IdentifyError| e.to_string())?;
            let refined = if refine {
                let options = RefineOptions { feedthrough, ..RefineOptions::default() };
                Some(
                    refine_output_error(&id.system, exps, &options)
                        .map_err(|e| format!("output-error refinement: {e}"))?,
                )
            } else {
                None
            };
            Ok((id, refined, subspace::spectrum::excited_band(exps, dt)))
        })
        .map_err(hankel_error)?;
    let (parameter_covariance, covariance_note) =
        estimate_covariance(py, covariance, &id, refined.as_ref(), exps, feedthrough)?;
    let compute_seconds = started.elapsed().as_secs_f64();

    let mut model = id.model();
    model.offsets = subspace::data::Trend::pooled_offsets(&trends, dt);
    if let Some(r) = &refined {
        model.system = r.system.clone();
        model.x0 = r.x0.first().cloned();
        model.kalman_gain = None;
        model.noise_covariance = None;
    }
    if let Some(n) = inputs {
        model.inputs = n;
    }
    if let Some(n) = outputs {
        model.outputs = n;
    }
    model.label = label;
    model.covariance = parameter_covariance;
    let mut warnings: Vec<String> = id.warnings.iter().map(ToString::to_string).collect();
    warnings.extend(covariance_note);
    if let Some(r) = &refined
        && r.on_stability_boundary()
    {
        warnings.push(format!(
            "the refined model is barely stable (largest |z| = {:.7}): the output-error optimum lies at or beyond \
             the stability boundary; a lower order or more data may serve better",
            r.spectral_radius
        ));
    }
    let method_selection = if auto_method { "auto" } else { method_fixed.as_str() };
    let mut identified = id.provenance(&subspace::provenance::Request {
        method_selection,
        order_selection: &order_selection,
        detrend: how,
        feedthrough,
        stable,
        read: "memory",
        bd_method,
        dt,
        band,
    });
    identified["command"] = json!("hankel.identify (Python)");
    identified["data"] =
        data.list.iter().map(|e| json!({"source": e.source, "rows": e.n_samples()})).collect();
    identified["x0_per_experiment"] = json!(refined.as_ref().map_or(&id.x0, |r| &r.x0));
    identified["warnings"] = json!(warnings);
    identified["refine"] = json!(refined.as_ref().map(|r| r.provenance()));
    model.provenance = provenance(identified);
    let mut out = PyModel::new(model);
    out.explanation = Some(id.explanation.to_string());
    out.compute_seconds = Some(compute_seconds);
    Ok(out)
}

/// The covariance identify stores (as `hankel identify --covariance`): the model's parameters'
/// and, when it is skipped or fails, the note saying why.
fn estimate_covariance(
    py: Python<'_>,
    when: &str,
    id: &subspace::identify::Identified,
    refined: Option<&subspace::refine::Refined>,
    exps: &[Experiment],
    feedthrough: bool,
) -> PyResult<(Option<lti::ParameterCovariance>, Option<String>)> {
    use subspace::uncertainty::{CovarianceOptions, CovariancePlan, output_error_covariance};
    let sys = refined.map_or(&id.system, |r| &r.system);
    if when == "never" || sys.order() == 0 {
        return Ok((None, None));
    }
    let samples: usize = exps.iter().map(Experiment::n_samples).sum();
    let plan = CovariancePlan::for_model(sys, samples, exps.len());
    if when == "auto" {
        if let Some(why) = plan.auto_skip_reason(sys.order(), refined.is_some()) {
            return Ok((
                None,
                Some(format!("no covariance: {why}; covariance=\"always\" computes it anyway")),
            ));
        }
    } else {
        check_memory("covariance=\"always\"", plan.memory)?;
    }
    let options = CovarianceOptions {
        coordinates: Some(plan.coordinates),
        ..CovarianceOptions::for_estimate(refined.is_some(), feedthrough)
    };
    let x0 = refined.map(|r| r.x0.as_slice());
    Ok(match py.detach(|| output_error_covariance(sys, exps, x0, &options)) {
        Ok(c) => (Some(c), None),
        Err(e) => (None, Some(format!("no covariance: {e}"))),
    })
}

/// validate(model, u, y=None) -> dict
///
/// The checks of `hankel validate`: the model simulated on the measured input from a
/// least-squares initial state, fit % = 100 (1 - |y - ŷ| / |y - mean y|) per output; the one-step
/// prediction fit where the model has a Kalman gain; residual whiteness and input-residual
/// cross-correlation against the 99 % band. u, y as for identify (or a list of (u, y) pairs).
///
/// Returns {"fit_percent": (l,) array (or (experiments, l) for a list), "prediction_fit_percent"
/// (same, or None), "residual_tests_pass": bool, "experiments": [per experiment: "x0",
/// "simulated", "predicted", "outputs": [per output: fits and the correlation tests]], ...}.
#[pyfunction]
#[pyo3(signature = (model, u, y=None))]
fn validate<'py>(
    py: Python<'py>,
    model: &PyModel,
    u: &Bound<'py, PyAny>,
    y: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let data = experiments(py, u, y)?;
    let m = &model.model;
    let exps = &data.list;
    let report = py.detach(|| subspace::validate::validate(m, exps)).or_hankel("")?;
    let summary = json_to_py(py, &report.summary_json())?.cast_into::<PyDict>()?;
    let per_exp = summary.get_item("experiments")?.ok_or_else(|| hankel_error("no experiments"))?;
    let mut fits = Vec::new();
    let mut pred = Vec::new();
    for (i, e) in report.experiments.iter().enumerate() {
        let d = per_exp.get_item(i)?;
        d.set_item("simulated", arrays::signal_to_py(py, &e.simulated, data.y_flat)?)?;
        match &e.predicted {
            Some(p) => d.set_item("predicted", arrays::signal_to_py(py, p, data.y_flat)?)?,
            None => d.set_item("predicted", py.None())?,
        }
        fits.push(e.outputs.iter().map(|o| o.simulation_fit_percent).collect::<Vec<_>>());
        pred.push(e.outputs.iter().map(|o| o.prediction_fit_percent).collect::<Option<Vec<f64>>>());
    }
    let table = |rows: &[Vec<f64>]| -> PyResult<Bound<'py, PyAny>> {
        if data.several {
            let mat = Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j]);
            Ok(arrays::mat_to_py(py, &mat)?.into_any())
        } else {
            Ok(PyArray1::from_slice(py, &rows[0]).into_any())
        }
    };
    summary.set_item("fit_percent", table(&fits)?)?;
    let pred: Option<Vec<Vec<f64>>> = pred.into_iter().collect();
    match pred {
        Some(p) => summary.set_item("prediction_fit_percent", table(&p)?)?,
        None => summary.set_item("prediction_fit_percent", py.None())?,
    }
    Ok(summary)
}

/// The band a reduction balances over: None for every frequency.
fn chosen_band(band: &Bound<'_, PyAny>, model: &Model, top: f64) -> PyResult<Option<(f64, f64, String)>> {
    let explicit = |low: f64, high: f64| -> PyResult<Option<(f64, f64, String)>> {
        if low.is_finite() && high.is_finite() && 0.0 <= low && low < high && high <= top * (1.0 + 1e-12) {
            Ok(Some((low, high.min(top), "band".to_string())))
        } else {
            Err(hankel_error(format!(
                "band: expected \"auto\", \"all\" or (low, high) in Hz with 0 <= low < high <= {top} (the model's Nyquist frequency), got ({low}, {high})"
            )))
        }
    };
    if band.is_instance_of::<PyString>() {
        let text: String = band.extract()?;
        return match text.trim() {
            "all" => Ok(None),
            "auto" => Ok(model.excited_band_hz().and_then(|(low, high)| {
                let whole = low <= 0.01 * top && high >= 0.99 * top;
                (!whole).then(|| {
                    (low, high.min(top), "the band the identification data excited; band=\"all\" balances over every frequency".to_string())
                })
            })),
            t => match t.split_once(':').and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?))) {
                Some((low, high)) => explicit(low, high),
                None => Err(hankel_error(format!("band: expected \"auto\", \"all\" or (low, high) in Hz, got \"{t}\""))),
            },
        };
    }
    match band.extract::<(f64, f64)>() {
        Ok((low, high)) => explicit(low, high),
        Err(_) => Err(PyTypeError::new_err("band: expected \"auto\", \"all\" or a pair (low, high) in Hz")),
    }
}

/// reduce(model, order, *, method="truncation", band="auto", keep_unstable=False) -> Model
///
/// Model reduction as `hankel reduce`: balanced truncation (method "truncation", square root;
/// "balancing-free"), or singular perturbation ("singular-perturbation", keeps the DC gain). The
/// stable part of G = G_s + G_u is reduced and the unstable poles dropped (with a warning in the
/// result's `warnings`), unless keep_unstable=True keeps them whole (they count in order). A
/// model that records the band its identification data excited is balanced over that band
/// (frequency-limited truncation) with band="auto"; band="all" uses the ordinary Gramians, and
/// (low, high) in Hz any band. The result's `hankel_singular_values` are those reduced over.
/// A model that carries a parameter covariance passes it on, propagated to first order through
/// the same reduction (covariance="auto": when that takes at most 5 s; "always"; "never"); why it
/// was not carried is said in the result's warnings.
#[pyfunction]
#[pyo3(signature = (model, order, *, method="truncation", band=None, keep_unstable=false, covariance="auto"))]
fn reduce<'py>(
    py: Python<'py>,
    model: &PyModel,
    order: usize,
    method: &str,
    band: Option<&Bound<'py, PyAny>>,
    keep_unstable: bool,
    covariance: &str,
) -> PyResult<PyModel> {
    if !matches!(covariance, "auto" | "always" | "never") {
        return Err(hankel_error(format!(
            "covariance: expected \"auto\", \"always\" or \"never\", got {covariance:?}"
        )));
    }
    let full = &model.model;
    let sys0 = &full.system;
    let method_name = method.trim().to_ascii_lowercase();
    let truncation = match method_name.as_str() {
        "truncation" => Some(TruncationMethod::SquareRoot),
        "balancing-free" | "balancing_free" => Some(TruncationMethod::BalancingFreeSquareRoot),
        "singular-perturbation" | "singular_perturbation" => None,
        _ => {
            return Err(hankel_error(format!(
                "method: expected \"truncation\", \"balancing-free\" or \"singular-perturbation\", got \"{method}\""
            )));
        }
    };
    if sys0.order() == 0 {
        return Err(hankel_error("the model has no states (a static gain): there is nothing to reduce"));
    }
    let (stable, dropped) = if keep_unstable {
        (sys0.clone(), 0)
    } else {
        py.detach(|| stable_part(sys0)).or_hankel("reduce")?
    };
    if stable.order() == 0 {
        return Err(hankel_error(format!(
            "dropping the unstable part leaves nothing to reduce: all {dropped} poles are unstable; keep_unstable=True keeps the model whole"
        )));
    }
    if order == 0 || order >= stable.order() {
        return Err(hankel_error(format!(
            "order: expected 1 <= order < {} (the order of the model{}), got {order}",
            stable.order(),
            if dropped > 0 {
                format!("'s stable part, {dropped} unstable pole(s) dropped")
            } else {
                String::new()
            }
        )));
    }
    let top = stable.dt().map_or(f64::INFINITY, |dt| 0.5 / dt);
    let auto = PyString::new(py, "auto").into_any();
    let band_arg = band.unwrap_or(&auto);
    let is_auto = band_arg.is_instance_of::<PyString>() && band_arg.extract::<String>()?.trim() == "auto";
    let band = if keep_unstable && is_auto { None } else { chosen_band(band_arg, full, top)? };
    if band.is_some() && truncation != Some(TruncationMethod::SquareRoot) {
        return Err(hankel_error(format!(
            "band: a band applies to method=\"truncation\" only; give band=\"all\" with method=\"{method_name}\""
        )));
    }
    let mut warnings = Vec::new();
    if dropped > 0 {
        warnings.push(format!(
            "{dropped} unstable pole(s) dropped, the stable part reduced (keep_unstable=True keeps them)"
        ));
    }
    let sys = &stable;
    let started = std::time::Instant::now();
    let (system, mut extra, singular_values, unstable_states_kept, reducer) = match band {
        Some((low, high, why)) => {
            let r = py.detach(|| frequency_limited_truncation(sys, order, low, high)).or_hankel("reduce")?;
            let extra = json!({
                "command": "hankel.reduce (Python)",
                "operation": "reduce",
                "method": "frequency-limited truncation",
                "band_hz": {"low": low, "high": high, "why": why},
                "order": order,
                "original_order": sys0.order(),
                "band_hankel_singular_values": r.singular_values,
                "unstable_states_dropped": dropped,
            });
            (r.system, extra, r.singular_values, 0, Reducer::FrequencyLimited { low_hz: low, high_hz: high })
        }
        None => {
            let r = py
                .detach(|| match truncation {
                    Some(t) => balanced_truncation(sys, order, t),
                    None => singular_perturbation(sys, order),
                })
                .or_hankel("reduce")?;
            let extra = json!({
                "command": "hankel.reduce (Python)",
                "operation": "reduce",
                "method": method_name,
                "order": order,
                "original_order": sys0.order(),
                "hankel_singular_values": r.hankel_singular_values,
                "error_bound": r.error_bound,
                "unstable_states_kept": r.unstable_states_kept,
                "unstable_states_dropped": dropped,
            });
            let reducer = match truncation {
                Some(TruncationMethod::SquareRoot) => Reducer::Truncation,
                Some(_) => Reducer::BalancingFree,
                None => Reducer::SingularPerturbation,
            };
            (r.system, extra, r.hankel_singular_values, r.unstable_states_kept, reducer)
        }
    };
    let reduce_s = started.elapsed().as_secs_f64();
    let carried = match &full.covariance {
        None => None,
        Some(_) if covariance == "never" => None,
        Some(cov) => {
            let estimate_s = carry_cost(cov) as f64 * reduce_s;
            if covariance == "auto" && estimate_s > AUTO_CARRY_SECONDS {
                warnings.push(format!(
                    "no covariance: carrying it would take about {estimate_s:.0} s ({} reductions), more than the \
                     {AUTO_CARRY_SECONDS:.0} s spent automatically; covariance=\"always\" carries it anyway",
                    carry_cost(cov)
                ));
                None
            } else {
                let done = ReductionDone {
                    reducer,
                    order,
                    drop_unstable: !keep_unstable,
                    reduced: &system,
                    singular_values: &singular_values,
                    unstable_states_kept,
                };
                match py.detach(|| reduced_covariance(cov, sys0, &done)) {
                    Ok(c) => Some(c),
                    Err(e) => {
                        warnings.push(format!("no covariance: {e}"));
                        None
                    }
                }
            }
        }
    };
    if let Some(obj) = extra.as_object_mut() {
        obj.insert("warnings".into(), json!(warnings));
    }
    let mut out = model.derived(system, extra);
    out.model.covariance = carried;
    Ok(out)
}

/// load(path) -> Model
///
/// Reads a hankel-model/1 file (as written by `hankel identify`, `reduce`, `convert`, `theory`
/// or Model.save); a hand-written file with only a, b, c, d (and dt) loads. A bad file raises
/// HankelError naming the file and the key.
#[pyfunction]
fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyModel> {
    let model = py
        .detach(|| {
            let text = lti::input::read_text_file(&path, lti::input::MAX_JSON_BYTES)
                .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            Model::from_json_str(&text).map_err(|e| format!("{}: {e}", path.display()))
        })
        .map_err(hankel_error)?;
    Ok(PyModel::new(model))
}

fn positive(name: &str, v: Option<f64>) -> PyResult<Option<f64>> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => {
            Err(hankel_error(format!("{name}: expected a positive number, got {x}")))
        }
        other => Ok(other),
    }
}

/// simulate_flapper(preset="hmf-2011", *, params=None, excitation=None, amplitude=None,
/// duration=None, fs=None, seed=None, substeps=None) -> dict
///
/// One run of the virtual flapper, as `hankel simulate`: the same settings give the same numbers,
/// bit for bit, as the CLI's CSV. preset: "hmf-2011", "linear" or "actuator-bench"; params: a
/// preset file (JSON) instead. excitation: "chirp", "multisine", "prbs", "noise" or "sine"
/// (default the preset's); amplitude in V at the D/A (RMS for noise), duration in s, fs in Hz,
/// seed, substeps (RK4 steps per sample): default the preset's.
///
/// Returns a dict of float64 arrays keyed by the log's columns (t, u, y, y_clean, x_true,
/// tip_true, z_mount, phi_true, phidot_true, alpha_true, drag, lift, ...) and "metadata", the
/// sidecar's dict (preset, every parameter, seed, units).
#[pyfunction]
#[pyo3(signature = (preset=None, *, params=None, excitation=None, amplitude=None, duration=None, fs=None,
    seed=None, substeps=None))]
#[allow(clippy::too_many_arguments)]
fn simulate_flapper<'py>(
    py: Python<'py>,
    preset: Option<&str>,
    params: Option<PathBuf>,
    excitation: Option<&str>,
    amplitude: Option<f64>,
    duration: Option<f64>,
    fs: Option<f64>,
    seed: Option<u64>,
    substeps: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let preset = match (preset, &params) {
        (Some(_), Some(_)) => return Err(hankel_error("give either preset or params, not both")),
        (_, Some(p)) => {
            let text = lti::input::read_text_file(p, lti::input::MAX_JSON_BYTES)
                .map_err(|e| hankel_error(format!("cannot read {}: {e}", p.display())))?;
            flapper::Preset::from_json_str_named(&text, &p.display().to_string(), None).or_hankel("")?
        }
        (name, None) => flapper::Preset::builtin(name.unwrap_or("hmf-2011")).or_hankel("")?,
    };
    let mut config = match excitation {
        Some(kind) => {
            let kind: flapper::ExcitationKind = kind.parse().or_hankel("excitation")?;
            flapper::SimulationConfig::for_kind(&preset, kind)
        }
        None => flapper::SimulationConfig::from_preset(&preset),
    };
    if let Some(a) = positive("amplitude", amplitude)? {
        config.amplitude_v = a;
    }
    if let Some(d) = positive("duration", duration)? {
        config.duration_s = d;
    }
    if let Some(f) = positive("fs", fs)? {
        config.fs_hz = f;
    }
    if let Some(s) = seed {
        config.seed = s;
    }
    if let Some(k) = substeps {
        if !(1..=flapper::simulate::MAX_SUBSTEPS).contains(&k) {
            return Err(hankel_error(format!(
                "substeps: expected 1 to {} RK4 steps a sample, got {k}",
                flapper::simulate::MAX_SUBSTEPS
            )));
        }
        config.substeps = k;
    }
    let samples = config.samples();
    check_memory(
        &format!("{samples} samples of {} columns", flapper::COLUMNS.len()),
        8.0 * (flapper::COLUMNS.len() + 1) as f64 * samples as f64,
    )?;
    let (p, c) = (&preset, &config);
    let log = py.detach(|| match flapper::simulate(p, c, &mut |_| {}) {
        Ok(log) => Ok(log),
        Err(e @ flapper::Error::OutOfRange { .. }) => {
            let kind = c.excitation.kind();
            let largest = match flapper::excitation::largest_amplitude_in_range(p, c) {
                Ok(Some(limit)) if limit.largest_v > 0.0 => format!(
                    " (the amplitude was {} V; the largest that stays inside for this {}, duration, fs and seed is {} V)",
                    c.amplitude_v,
                    kind.name(),
                    limit.largest_v
                ),
                _ => String::new(),
            };
            Err(format!("{e}{largest}"))
        }
        Err(e) => Err(e.to_string()),
    });
    let log = log.map_err(hankel_error)?;
    let out = PyDict::new(py);
    for name in log.names() {
        let col = log.column(name).expect("a column the log names");
        out.set_item(name, PyArray1::from_slice(py, col))?;
    }
    let mut meta = log.metadata.clone();
    if let Some(obj) = meta.as_object_mut() {
        obj.insert("provenance".into(), provenance(json!({"operation": "simulate_flapper"})));
    }
    out.set_item("metadata", json_to_py(py, &meta)?)?;
    Ok(out)
}

/// theory(params=None, *, alpha_deg=None, phidot=None) -> (Model, dict)
///
/// The paper's theoretical model P_T (eqs. 12-19) from physical parameters, as `hankel theory`:
/// the model from drive voltage to actuator tip displacement (m/V, continuous time), and a dict
/// of the derived values (m_eq_kg, b_eq_n_s_per_m, k_eq_n_per_m, omega_n_rad_per_s, zeta, f_n_hz,
/// f_d_hz, f_peak_hz, ...), Table I's printed values beside the recomputed ones ("table_i") and
/// the errata. params: a parameter or preset file (default Table I, hmf-2011); alpha_deg and
/// phidot (rad/s) move the operating point of the drag linearisation.
#[pyfunction]
#[pyo3(signature = (params=None, *, alpha_deg=None, phidot=None))]
fn theory<'py>(
    py: Python<'py>,
    params: Option<PathBuf>,
    alpha_deg: Option<f64>,
    phidot: Option<f64>,
) -> PyResult<(PyModel, Bound<'py, PyAny>)> {
    let (physical, source) = match &params {
        None => (fwmav::PhysicalParams::hmf_2011(), "hmf-2011 (Table I)".to_string()),
        Some(p) => {
            let text = lti::input::read_text_file(p, lti::input::MAX_JSON_BYTES)
                .map_err(|e| hankel_error(format!("cannot read {}: {e}", p.display())))?;
            let name = p.display().to_string();
            let physical = fwmav::PhysicalParams::from_json_str_named(&text, &name).or_else(|e| {
                flapper::Preset::from_json_str_named(&text, &name, None)
                    .map(|preset| preset.physical)
                    .map_err(|_| hankel_error(e.to_string()))
            })?;
            (physical, name)
        }
    };
    let mut op = fwmav::OperatingPoint::of(&physical);
    if let Some(a) = alpha_deg {
        if !(a.is_finite() && a > 0.0 && a < 90.0) {
            return Err(hankel_error(format!(
                "alpha_deg: expected an angle of attack in (0, 90) degrees, got {a}"
            )));
        }
        op.alpha_rad = a.to_radians();
    }
    if let Some(w) = phidot {
        if !(w.is_finite() && w > 0.0) {
            return Err(hankel_error(format!(
                "phidot: expected a positive flapping velocity in rad/s, got {w}"
            )));
        }
        op.phidot_rad_s = w;
    }
    let pt = fwmav::TheoreticalModel::new(&physical, op).or_hankel(&source)?;
    let mut model = pt.voltage_model(op, &source).or_hankel(&source)?;
    let mut made = std::mem::take(&mut model.provenance);
    made["command"] = json!("hankel.theory (Python)");
    model.provenance = provenance(made);
    let info = pt.summary_json(&physical, op, &source);
    Ok((PyModel::new(model), json_to_py(py, &info)?))
}

/// hankel: system identification from numpy (subspace methods, reduction, conversion, frequency
/// responses, validation), the virtual flapper and the paper's P_T; the hankel crates compiled
/// for Python. See docs/python.md.
#[pymodule]
#[pyo3(name = "hankel")]
fn hankel_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("HankelError", m.py().get_type::<HankelError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyModel>()?;
    m.add_function(wrap_pyfunction!(identify, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(reduce, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_flapper, m)?)?;
    m.add_function(wrap_pyfunction!(theory, m)?)?;
    Ok(())
}
