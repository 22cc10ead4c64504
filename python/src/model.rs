//! `hankel.Model`: a state-space model and its `hankel-model/1` record.

use crate::arrays::{mat_to_py, shape_text, signal, signal_to_py, vector};
use crate::errors::{OrHankel, hankel_error};
use faer::Mat;
use lti::convert::Discretization;
use lti::{Model, StateSpace};
use numpy::{Complex64, PyArray1, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyImportError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::{Value, json};
use std::path::PathBuf;

/// The standard deviations of magnitude (dB) and phase (degrees), each `(l, m, frequencies)`.
type StdPair<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>);

/// `x[k+1] = A x[k] + B u[k]`, `y[k] = C x[k] + D u[k]` (discrete, `dt` seconds), or
/// `x' = A x + B u`, `y = C x + D u` (continuous, `dt` is None), with what is known of its origin.
#[pyclass(name = "Model", module = "hankel", frozen)]
pub struct PyModel {
    pub model: Model,
    /// The step-by-step trace of the identification that made it (not stored in the file).
    pub explanation: Option<String>,
    /// Seconds the library computed for the call that made it, with the GIL released (not stored).
    pub compute_seconds: Option<f64>,
}

impl PyModel {
    pub fn new(model: Model) -> Self {
        PyModel { model, explanation: None, compute_seconds: None }
    }

    fn sys(&self) -> &StateSpace {
        &self.model.system
    }

    fn provenance_get(&self, key: &str) -> Option<&Value> {
        self.model.provenance.get(key).filter(|v| !v.is_null())
    }

    fn provenance_floats<'py>(&self, py: Python<'py>, keys: &[&str]) -> Option<Bound<'py, PyArray1<f64>>> {
        let v = keys.iter().find_map(|k| self.provenance_get(k))?.as_array()?;
        let xs: Option<Vec<f64>> = v.iter().map(Value::as_f64).collect();
        xs.map(|xs| PyArray1::from_vec(py, xs))
    }

    /// A model made from this one by `operation`, keeping names and label, its provenance linked.
    /// The model's covariance carried through a conversion `map` named `method` (as `hankel
    /// convert` carries it); `None` when the model has none.
    fn carried_covariance<M>(
        &self,
        py: Python<'_>,
        method: &str,
        call: &str,
        map: M,
    ) -> PyResult<Option<lti::ParameterCovariance>>
    where
        M: Fn(&StateSpace) -> lti::Result<StateSpace> + Send + Sync,
    {
        let Some(cov) = &self.model.covariance else { return Ok(None) };
        let name = method.trim().to_ascii_lowercase();
        let name = if name == "bilinear" { "tustin".to_string() } else { name };
        let sys = self.sys();
        py.detach(|| cov.carried_through(sys, &name, map)).or_hankel(call).map(Some)
    }

    pub fn derived(&self, system: StateSpace, extra: Value) -> PyModel {
        let mut out = Model::new(system);
        out.inputs = self.model.inputs.clone();
        out.outputs = self.model.outputs.clone();
        out.label = self.model.label.clone();
        let mut prov = provenance(extra);
        if let Some(obj) = prov.as_object_mut() {
            obj.insert("source".into(), json!({"provenance": self.model.provenance}));
        }
        out.provenance = prov;
        PyModel::new(out)
    }
}

/// The provenance of a model made from Python: the program, version and the operation's details.
pub fn provenance(extra: Value) -> Value {
    let mut obj = serde_json::Map::new();
    obj.insert("program".into(), "hankel (Python)".into());
    obj.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    if let Value::Object(more) = extra {
        obj.extend(more);
    }
    Value::Object(obj)
}

/// A square or rectangular matrix argument (`name`), `rows × cols` when given.
fn matrix_arg(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Mat<f64>> {
    let s = signal(py, obj, name)?;
    Ok(s.mat)
}

/// The `Discretization` a method name and prewarp frequency stand for.
fn discretization(method: &str, prewarp_hz: Option<f64>) -> PyResult<Discretization> {
    match method.trim().to_ascii_lowercase().as_str() {
        "zoh" => {
            if prewarp_hz.is_some() {
                return Err(hankel_error("prewarp_hz applies only to method=\"tustin\""));
            }
            Ok(Discretization::Zoh)
        }
        "tustin" | "bilinear" => {
            if let Some(f) = prewarp_hz
                && !(f.is_finite() && f > 0.0)
            {
                return Err(hankel_error(format!(
                    "prewarp_hz: expected a positive frequency in Hz, got {f}"
                )));
            }
            Ok(Discretization::Tustin { prewarp_hz })
        }
        other => Err(hankel_error(format!("method: expected \"zoh\" or \"tustin\", got \"{other}\""))),
    }
}

#[pymethods]
impl PyModel {
    /// Model(a, b, c, d, dt=None, *, inputs=None, outputs=None, label=None)
    ///
    /// A state-space model from its matrices (any real array-likes): `a` n×n, `b` n×m, `c` l×n,
    /// `d` l×m; `dt` the sample time in seconds, None for continuous time. Names default to
    /// u1…, y1….
    #[new]
    #[pyo3(signature = (a, b, c, d, dt=None, *, inputs=None, outputs=None, label=None))]
    #[allow(clippy::too_many_arguments)]
    fn py_new(
        py: Python<'_>,
        a: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
        c: &Bound<'_, PyAny>,
        d: &Bound<'_, PyAny>,
        dt: Option<f64>,
        inputs: Option<Vec<String>>,
        outputs: Option<Vec<String>>,
        label: Option<String>,
    ) -> PyResult<Self> {
        let (a, b, c, d) = (
            matrix_arg(py, a, "a")?,
            matrix_arg(py, b, "b")?,
            matrix_arg(py, c, "c")?,
            matrix_arg(py, d, "d")?,
        );
        let sys = StateSpace::new(a, b, c, d, dt).or_hankel("")?;
        let mut model = Model::new(sys);
        for (given, names, what) in
            [(inputs, &mut model.inputs, "inputs"), (outputs, &mut model.outputs, "outputs")]
        {
            if let Some(g) = given {
                if g.len() != names.len() {
                    return Err(hankel_error(format!(
                        "{what}: expected {} names, got {}",
                        names.len(),
                        g.len()
                    )));
                }
                *names = g;
            }
        }
        model.label = label;
        model.provenance = provenance(json!({"operation": "Model"}));
        Ok(PyModel::new(model))
    }

    /// The state matrix A (n × n).
    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(mat_to_py(py, self.sys().a())?.into_any())
    }
    /// The input matrix B (n × m).
    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(mat_to_py(py, self.sys().b())?.into_any())
    }
    /// The output matrix C (l × n).
    #[getter]
    fn c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(mat_to_py(py, self.sys().c())?.into_any())
    }
    /// The feedthrough matrix D (l × m).
    #[getter]
    fn d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(mat_to_py(py, self.sys().d())?.into_any())
    }
    /// The sample time in seconds; None for a continuous-time model.
    #[getter]
    fn dt(&self) -> Option<f64> {
        self.sys().dt()
    }
    /// The Kalman gain K (n × l) of the innovation form, when the identification gave one; else None.
    #[getter]
    fn k<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.model.kalman_gain.as_ref().map(|k| Ok(mat_to_py(py, k)?.into_any())).transpose()
    }
    /// The initial state of the (first) identification experiment, when known; else None.
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.model.x0.as_ref().map(|x| PyArray1::from_slice(py, x))
    }
    /// The number of states n.
    #[getter]
    fn order(&self) -> usize {
        self.sys().order()
    }
    /// The number of inputs m.
    #[getter]
    fn n_inputs(&self) -> usize {
        self.sys().n_inputs()
    }
    /// The number of outputs l.
    #[getter]
    fn n_outputs(&self) -> usize {
        self.sys().n_outputs()
    }
    /// The input names (u1, u2, … by default).
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.model.inputs.clone()
    }
    /// The output names (y1, y2, … by default).
    #[getter]
    fn outputs(&self) -> Vec<String> {
        self.model.outputs.clone()
    }
    /// The model's label (for legends), or None.
    #[getter]
    fn label(&self) -> Option<String> {
        self.model.label.clone()
    }
    /// The singular values of the weighted projection of the identification that made the model
    /// (from its record: also for a model file written by `hankel identify`); None otherwise.
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.provenance_floats(py, &["singular_values"])
    }
    /// The Hankel singular values of the model this one was reduced from (over the band, for a
    /// frequency-limited truncation), when it was made by `reduce`; else None.
    #[getter]
    fn hankel_singular_values<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.provenance_floats(py, &["hankel_singular_values", "band_hankel_singular_values"])
    }
    /// Why the identification chose its order, when the model was identified; else None.
    #[getter]
    fn order_reason(&self) -> Option<String> {
        self.provenance_get("order_reason").and_then(Value::as_str).map(str::to_string)
    }
    /// The weighting that ran ("moesp", "pi-moesp", "n4sid", "cva"), when identified; else None.
    #[getter]
    fn method(&self) -> Option<String> {
        self.provenance_get("method").and_then(Value::as_str).map(str::to_string)
    }
    /// The warnings of the operation that made the model (poles reflected, …).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.provenance_get("warnings")
            .and_then(Value::as_array)
            .map(|w| w.iter().filter_map(|s| s.as_str().map(str::to_string)).collect())
            .unwrap_or_default()
    }
    /// The band (low, high) in Hz that the identification data excited, as recorded (also through
    /// reduce and convert); `reduce(band="auto")` balances over it. None when not recorded.
    #[getter]
    fn excited_band_hz(&self) -> Option<(f64, f64)> {
        self.model.excited_band_hz()
    }
    /// The step-by-step trace of the identification (Hankel sizes, R factor, weights,
    /// conditioning), for a model just identified; None otherwise.
    #[getter]
    fn explanation(&self) -> Option<String> {
        self.explanation.clone()
    }
    /// The seconds the library spent computing the identification that made this model (the GIL
    /// released; without checking and copying the arrays); None for other models. The call's
    /// wall time minus this is what the Python layer cost.
    #[getter]
    fn compute_seconds(&self) -> Option<f64> {
        self.compute_seconds
    }
    /// The model file's provenance record as a dict (command, version, settings, data).
    #[getter]
    fn provenance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.model.provenance)
    }

    /// covariance -> ndarray (P, r) or None: the factor F of the parameters' covariance,
    /// Cov = F Fᵀ, its rows in the order of vec(A), vec(B), vec(C), vec(D), each by rows (the model
    /// file's `covariance.factor`).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match &self.model.covariance {
            Some(c) => Ok(Some(mat_to_py(py, &c.factor)?.into_any())),
            None => Ok(None),
        }
    }

    /// covariance_method -> str or None: how the covariance was obtained, in a sentence.
    #[getter]
    fn covariance_method(&self) -> Option<String> {
        self.model.covariance.as_ref().map(|c| c.method.clone())
    }

    /// pole_std() -> list of dict: each pole (in order of natural frequency) as `hankel show
    /// --json` gives it, {"re", "im", "f_n_hz", "zeta", "re_std", "im_std", "f_n_hz_std",
    /// "zeta_std"}, the standard deviations by first-order propagation of the covariance (None
    /// where not defined). Raises HankelError when the model carries no covariance.
    fn pole_std<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let cov = self
            .model
            .covariance
            .as_ref()
            .ok_or_else(|| hankel_error("pole_std: the model carries no covariance"))?;
        let sys = self.sys();
        let (poles, uncertainty) = py
            .detach(|| Ok::<_, lti::Error>((sys.poles()?, lti::uncertainty::pole_uncertainty(sys, cov)?)))
            .or_hankel("pole_std")?;
        json_to_py(py, &Value::Array(lti::uncertainty::poles_json(&poles, Some(&uncertainty))))
    }

    /// freqresp_std(f_hz) -> (mag_db_std, phase_deg_std), each ndarray (l, m, len(f_hz)): the
    /// standard deviation of 20 log10 |G| (dB) and of the phase (degrees) at each frequency, by
    /// first-order propagation of the covariance. Raises HankelError without a covariance.
    fn freqresp_std<'py>(&self, py: Python<'py>, f_hz: &Bound<'py, PyAny>) -> PyResult<StdPair<'py>> {
        let cov = self
            .model
            .covariance
            .as_ref()
            .ok_or_else(|| hankel_error("freqresp_std: the model carries no covariance"))?;
        let freqs = vector(py, f_hz, "f_hz")?;
        let sys = self.sys();
        let u = py
            .detach(|| lti::uncertainty::frequency_response_uncertainty(sys, cov, &freqs))
            .or_hankel("freqresp_std")?;
        let (p, m, n) = (sys.n_outputs(), sys.n_inputs(), freqs.len());
        let cube = |rows: &Vec<Vec<f64>>| -> PyResult<Bound<'py, PyArray3<f64>>> {
            let flat: Vec<f64> = (0..p)
                .flat_map(|o| (0..m).flat_map(move |i| (0..n).map(move |k| rows[k][o * m + i])))
                .collect();
            numpy::PyArray1::from_vec(py, flat).reshape([p, m, n])
        };
        Ok((cube(&u.mag_db_std)?, cube(&u.phase_deg_std)?))
    }

    /// poles() -> complex ndarray (n,): the eigenvalues of A (z for discrete, s for continuous).
    fn poles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
        let sys = self.sys();
        let eig = py.detach(|| sys.eigenvalues()).or_hankel("poles")?;
        let v: Vec<Complex64> = eig.iter().map(|z| Complex64::new(z.re, z.im)).collect();
        Ok(PyArray1::from_vec(py, v))
    }

    /// is_stable() -> bool: all poles inside the unit circle (discrete) or the left half-plane.
    fn is_stable(&self, py: Python<'_>) -> PyResult<bool> {
        let sys = self.sys();
        py.detach(|| sys.is_stable()).or_hankel("is_stable")
    }

    /// dc_gain() -> ndarray (l, m): the steady-state gain G(1) (discrete) or G(0) (continuous).
    fn dc_gain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sys = self.sys();
        let g = py.detach(|| sys.dc_gain()).or_hankel("dc_gain")?;
        Ok(mat_to_py(py, &g)?.into_any())
    }

    /// freqresp(f_hz) -> complex ndarray (l, m, len(f_hz)): G(e^{j2πf·dt}) for a discrete model,
    /// G(j2πf) for a continuous one, at the frequencies f_hz (Hz, finite and non-negative; a
    /// discrete model's response repeats beyond its Nyquist frequency 1/(2 dt)).
    fn freqresp<'py>(
        &self,
        py: Python<'py>,
        f_hz: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray3<Complex64>>> {
        let freqs = vector(py, f_hz, "f_hz")?;
        let sys = self.sys();
        let fr = py.detach(|| sys.freq_response(&freqs)).or_hankel("freqresp")?;
        let (p, m, n) = (fr.n_outputs(), fr.n_inputs(), fr.len());
        let mut v = Vec::with_capacity(p * m * n);
        for o in 0..p {
            for i in 0..m {
                for k in 0..n {
                    let g = fr.value(k, o, i);
                    v.push(Complex64::new(g.re, g.im));
                }
            }
        }
        PyArray1::from_vec(py, v).reshape([p, m, n])
    }

    /// simulate(u, x0=None, dt=None) -> ndarray: the output for input u ((N,) or (N, m)) from
    /// the initial state x0 (zeros by default). A discrete model steps once a sample; a continuous
    /// one needs dt and holds each input sample for dt seconds (exact zero-order hold). The result
    /// is (N,) when u is 1-D and the model has one output, else (N, l).
    #[pyo3(signature = (u, x0=None, dt=None))]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        u: &Bound<'py, PyAny>,
        x0: Option<&Bound<'py, PyAny>>,
        dt: Option<f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let sys = self.sys();
        let u = signal(py, u, "u")?;
        if u.mat.ncols() != sys.n_inputs() {
            return Err(hankel_error(format!(
                "u: the model has {} input(s), but u has {} column(s) (shape {})",
                sys.n_inputs(),
                u.mat.ncols(),
                shape_text(&if u.one_d { vec![u.mat.nrows()] } else { vec![u.mat.nrows(), u.mat.ncols()] })
            )));
        }
        let x0 = x0.map(|x| vector(py, x, "x0")).transpose()?;
        if let Some(x) = &x0
            && x.len() != sys.order()
        {
            return Err(hankel_error(format!(
                "x0: expected {} entries (one per state), got {}",
                sys.order(),
                x.len()
            )));
        }
        let y = match (sys.dt(), dt) {
            (Some(_), Some(_)) => {
                return Err(hankel_error("dt: the model is discrete-time and steps once a sample; dt applies to a continuous-time model"));
            }
            (Some(_), None) => py.detach(|| sys.simulate(u.mat.as_ref(), x0.as_deref())),
            (None, Some(dt)) => {
                if !(dt.is_finite() && dt > 0.0) {
                    return Err(hankel_error(format!("dt: expected a positive number of seconds, got {dt}")));
                }
                py.detach(|| sys.simulate_zoh(u.mat.as_ref(), dt, x0.as_deref()))
            }
            (None, None) => {
                return Err(hankel_error(
                    "dt: the model is continuous-time; give the input's sample time dt (seconds)",
                ));
            }
        }
        .or_hankel("simulate")?;
        signal_to_py(py, &y, u.one_d)
    }

    /// to_continuous(method="zoh", prewarp_hz=None) -> Model: the continuous-time equivalent of a
    /// discrete model (inverse zero-order hold, or Tustin, optionally prewarped), as `hankel convert
    /// --to continuous`.
    #[pyo3(signature = (method="zoh", prewarp_hz=None))]
    fn to_continuous(&self, py: Python<'_>, method: &str, prewarp_hz: Option<f64>) -> PyResult<PyModel> {
        let how = discretization(method, prewarp_hz)?;
        let sys = self.sys();
        if !sys.is_discrete() {
            return Err(hankel_error("the model is already continuous-time"));
        }
        let c = py.detach(|| sys.d2c(how)).or_hankel("to_continuous")?;
        let covariance = self.carried_covariance(py, method, "to_continuous", |s| s.d2c(how))?;
        let mut out = self.derived(
            c,
            json!({"operation": "d2c", "method": method.trim().to_ascii_lowercase(), "prewarp_hz": prewarp_hz}),
        );
        out.model.covariance = covariance;
        Ok(out)
    }

    /// to_discrete(dt, method="zoh", prewarp_hz=None) -> Model: the discrete-time equivalent of a
    /// continuous model at sample time dt (s), by zero-order hold or Tustin, as `hankel convert
    /// --to discrete`.
    #[pyo3(signature = (dt, method="zoh", prewarp_hz=None))]
    fn to_discrete(
        &self,
        py: Python<'_>,
        dt: f64,
        method: &str,
        prewarp_hz: Option<f64>,
    ) -> PyResult<PyModel> {
        let how = discretization(method, prewarp_hz)?;
        let sys = self.sys();
        if sys.is_discrete() {
            return Err(hankel_error(format!(
                "the model is already discrete-time (dt = {} s); convert it to continuous first",
                sys.dt().unwrap_or(f64::NAN)
            )));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(hankel_error(format!("dt: expected a positive number of seconds, got {dt}")));
        }
        let d = py.detach(|| sys.c2d(dt, how)).or_hankel("to_discrete")?;
        let covariance = self.carried_covariance(py, method, "to_discrete", |s| s.c2d(dt, how))?;
        let mut out = self.derived(
            d,
            json!({"operation": "c2d", "method": method.trim().to_ascii_lowercase(), "prewarp_hz": prewarp_hz}),
        );
        out.model.covariance = covariance;
        Ok(out)
    }

    /// save(path): writes the model as a hankel-model/1 file (JSON), the format every `hankel`
    /// command reads; the file is written whole or not at all (temporary file, then rename).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let text = self.model.to_json_string();
        py.detach(|| write_atomic(&path, text.as_bytes()))
            .map_err(|e| hankel_error(format!("cannot write {}: {e}", path.display())))
    }

    /// to_json() -> str: the hankel-model/1 text that save() writes.
    fn to_json(&self) -> String {
        self.model.to_json_string()
    }

    /// to_control() -> control.StateSpace: the same model as a python-control object (dt = 0 for
    /// continuous time), with the input and output names. Needs python-control (`pip install
    /// control`).
    fn to_control<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let control = py.import("control").map_err(|_| {
            PyImportError::new_err(
                "to_control() needs python-control, which is not installed: pip install control",
            )
        })?;
        let sys = self.sys();
        let kwargs = PyDict::new(py);
        kwargs.set_item("inputs", self.model.inputs.clone())?;
        kwargs.set_item("outputs", self.model.outputs.clone())?;
        if let Some(label) = &self.model.label {
            kwargs.set_item("name", label)?;
        }
        let args = (
            mat_to_py(py, sys.a())?,
            mat_to_py(py, sys.b())?,
            mat_to_py(py, sys.c())?,
            mat_to_py(py, sys.d())?,
            sys.dt().unwrap_or(0.0),
        );
        control.getattr("ss")?.call(args, Some(&kwargs))
    }

    fn __repr__(&self) -> String {
        let sys = self.sys();
        let time = match sys.dt() {
            Some(dt) => format!("discrete, dt={dt}"),
            None => "continuous".to_string(),
        };
        let label = self.model.label.as_ref().map_or(String::new(), |l| format!(" '{l}'"));
        format!(
            "<hankel.Model{label}: {} state(s), {} input(s), {} output(s), {time}>",
            sys.order(),
            sys.n_inputs(),
            sys.n_outputs()
        )
    }
}

/// A JSON value as the Python object `json.loads` would give.
pub fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| hankel_error(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| std::io::Error::other("the path names no file"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
