//! The model file `hankel-model/1`: a state-space model as JSON.
//!
//! ```json
//! {
//!   "format": "hankel-model/1",
//!   "dt": 0.0001,
//!   "a": [[...], ...], "b": [[...]], "c": [[...]], "d": [[...]],
//!   "k": [[...]],
//!   "inputs": ["u"], "outputs": ["y"],
//!   "provenance": { "command": "...", "version": "...", "data": [{"file": "...", "sha256": "..."}] }
//! }
//! ```
//!
//! Matrices are row-major nested arrays. `dt` is in seconds; absent or `null` means continuous
//! time. `k` (Kalman gain, n×p), `noise_covariance` (`{"q": n×n, "r": p×p, "s": n×p}`), `x0`
//! (initial state), `offsets` (the operating point detrending removed: `{"u0": m, "y0": p,
//! "u_slope": m, "y_slope": p}`, slopes in units per second and only after a linear detrend; see
//! [`crate::offsets`]), `covariance` (the parameters' covariance: `{"parametrisation": "full",
//! "method": "...", "samples": N, "residual_variance": [p numbers], "factor": P×r rows}` with
//! `Cov(vec(A); vec(B); vec(C); vec(D)) = factor·factorᵀ`, matrices row-major, `P = n² + nm + pn +
//! pm`; see [`crate::uncertainty`]), `label`, names and provenance are optional, so a hand-written file with only
//! `a, b, c, d` (and `dt`) loads. `format` may be omitted in a hand-written file but, when present,
//! must be `hankel-model/1`. Every error names the key and what is wrong with it.

use crate::error::{Error, Result};
pub use crate::model_numbers::MAX_ENTRY_MAGNITUDE;
use crate::model_numbers::{check_magnitude, excerpt, number_array};
use crate::offsets::Offsets;
use crate::statespace::{StateSpace, mat_to_rows};
use crate::uncertainty::{PARAMETRISATION, ParameterCovariance, parameter_count};
use faer::{Mat, MatRef};
use serde_json::{Map, Value, json};

/// The format tag written into every model file.
pub const FORMAT: &str = "hankel-model/1";

const KNOWN_KEYS: &[&str] = &[
    "format",
    "dt",
    "a",
    "b",
    "c",
    "d",
    "k",
    "noise_covariance",
    "x0",
    "offsets",
    "covariance",
    "inputs",
    "outputs",
    "label",
    "provenance",
];

/// Noise covariances of the innovation form `x⁺ = Ax + Bu + w`, `y = Cx + Du + v`:
/// `E[w wᵀ] = Q`, `E[v vᵀ] = R`, `E[w vᵀ] = S`.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseCovariance {
    /// Process noise covariance `Q` (n×n).
    pub q: Mat<f64>,
    /// Measurement noise covariance `R` (p×p).
    pub r: Mat<f64>,
    /// Cross covariance `S` (n×p).
    pub s: Mat<f64>,
}

/// A model as stored in a file: the state-space model plus what identification adds.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// The state-space model.
    pub system: StateSpace,
    /// Kalman gain `K` (n×p) of the innovation form, when known.
    pub kalman_gain: Option<Mat<f64>>,
    /// Noise covariances, when known.
    pub noise_covariance: Option<NoiseCovariance>,
    /// Initial state, when estimated.
    pub x0: Option<Vec<f64>>,
    /// The operating point (what detrending removed), when the data were detrended.
    pub offsets: Option<Offsets>,
    /// The covariance of the parameters, when estimated ([`crate::uncertainty`]).
    pub covariance: Option<ParameterCovariance>,
    /// Input names (`u1, u2, ...` when the file has none).
    pub inputs: Vec<String>,
    /// Output names (`y1, y2, ...` when the file has none).
    pub outputs: Vec<String>,
    /// A short human label (used in plot legends and CSV column names).
    pub label: Option<String>,
    /// Free-form provenance: command, version, data files and their SHA-256, settings.
    pub provenance: Value,
}

impl Model {
    /// Wraps a state-space model with default names and no extras.
    pub fn new(system: StateSpace) -> Self {
        let inputs = default_names("u", system.n_inputs());
        let outputs = default_names("y", system.n_outputs());
        Self {
            system,
            kalman_gain: None,
            noise_covariance: None,
            x0: None,
            offsets: None,
            covariance: None,
            inputs,
            outputs,
            label: None,
            provenance: Value::Null,
        }
    }

    /// Simulates the (discrete) model on a logged input record `u` (N×m) from `x0` (zero when
    /// `None`): the operating point's input trend is removed first and the output trend added
    /// to the result ([`crate::offsets`]), so the output is in the units of the logged outputs.
    /// Without offsets this is [`StateSpace::simulate`].
    pub fn simulate_logged(&self, u: MatRef<'_, f64>, x0: Option<&[f64]>) -> Result<Mat<f64>> {
        let Some(off) = &self.offsets else {
            return self.system.simulate(u, x0);
        };
        let dt = self.system.dt().unwrap_or(1.0);
        let mut deviation = u.to_owned();
        let mut none = Mat::zeros(0, 0);
        off.remove(&mut deviation, &mut none, dt);
        let mut y = self.system.simulate(deviation.as_ref(), x0)?;
        off.add_to_outputs(&mut y, dt);
        Ok(y)
    }

    /// Parses a model file's text. Errors name the key (or JSON line and column) and the problem.
    pub fn from_json_str(text: &str) -> Result<Self> {
        // Strict: a key given twice is an error naming it (serde_json would keep the last).
        let value: Value = crate::input::parse_strict(text).map_err(|e| Error::ModelFile(e.to_string()))?;
        let Value::Object(obj) = value else {
            return Err(Error::ModelFile("expected a JSON object at the top level".into()));
        };
        Self::from_object(&obj)
    }

    fn from_object(obj: &Map<String, Value>) -> Result<Self> {
        if let Some(k) = obj.keys().find(|k| !KNOWN_KEYS.contains(&k.as_str())) {
            return Err(Error::ModelFile(format!(
                "unknown key `{}` (known keys: {})",
                crate::input::quote(k),
                KNOWN_KEYS.join(", ")
            )));
        }
        match obj.get("format") {
            None => {}
            Some(Value::String(s)) if s == FORMAT => {}
            Some(other) => {
                return Err(Error::ModelFile(format!(
                    "key `format`: expected \"{FORMAT}\", got {}",
                    excerpt(other)
                )));
            }
        }
        let dt = match obj.get("dt") {
            None | Some(Value::Null) => None,
            Some(v) => match v.as_f64() {
                Some(t) if t.is_finite() && t > 0.0 => Some(t),
                _ => {
                    return Err(Error::ModelFile(format!(
                        "key `dt`: expected a positive number of seconds or null, got {}",
                        excerpt(v)
                    )));
                }
            },
        };
        let a = required_matrix(obj, "a")?;
        let n = a.len();
        if let Some((i, r)) = a.iter().enumerate().find(|(_, r)| r.len() != n) {
            return Err(Error::ModelFile(format!(
                "key `a`: must be square ({n}×{n}), but row {} has {} entries",
                i + 1,
                r.len()
            )));
        }
        let b = required_matrix(obj, "b")?;
        let c = required_matrix(obj, "c")?;
        let d = required_matrix(obj, "d")?;
        // Sizes: n from a; m from b (or from d when n = 0); p from c (or from d when n = 0).
        let m = if n > 0 { b.first().map_or(0, Vec::len) } else { d.first().map_or(0, Vec::len) };
        let p = if n > 0 { c.len() } else { d.len() };
        if n == 0 && m == 0 && p == 0 {
            return Err(Error::ModelFile(
                "keys `a`, `b`, `c`, `d` are all empty: a model needs at least one state or a static gain `d`".into(),
            ));
        }
        if p == 0 {
            return Err(Error::ModelFile(format!(
                "key `{}`: the model has no outputs (no rows)",
                if n > 0 { "c" } else { "d" }
            )));
        }
        let a = to_mat("a", &a, n, n, "the state matrix is n×n")?;
        let b = to_mat("b", &b, n, m, "n×m: one row per state of `a`")?;
        let c = to_mat("c", &c, p, n, "p×n: one column per state of `a`")?;
        let d = to_mat("d", &d, p, m, "p×m: one row per row of `c`, one column per column of `b`")?;
        let system = StateSpace::new(a, b, c, d, dt).map_err(|e| Error::ModelFile(e.to_string()))?;

        let kalman_gain = match obj.get("k") {
            None | Some(Value::Null) => None,
            Some(_) => {
                let k = required_matrix(obj, "k")?;
                Some(to_mat("k", &k, n, p, "the Kalman gain is n×p")?)
            }
        };
        let noise_covariance = match obj.get("noise_covariance") {
            None | Some(Value::Null) => None,
            Some(Value::Object(nc)) => {
                let get = |key: &str, r: usize, cdim: usize, why: &str| -> Result<Mat<f64>> {
                    let full = format!("noise_covariance.{key}");
                    let rows = matrix_value(nc.get(key), &full)?;
                    to_mat(&full, &rows, r, cdim, why)
                };
                Some(NoiseCovariance {
                    q: get("q", n, n, "Q is n×n")?,
                    r: get("r", p, p, "R is p×p")?,
                    s: get("s", n, p, "S is n×p")?,
                })
            }
            Some(v) => {
                return Err(Error::ModelFile(format!(
                    "key `noise_covariance`: expected an object with q, r, s, got {}",
                    excerpt(v)
                )));
            }
        };
        let x0 = match obj.get("x0") {
            None | Some(Value::Null) => None,
            Some(v) => {
                let x = number_array(v, "x0")?;
                if x.len() != n {
                    return Err(Error::ModelFile(format!(
                        "key `x0`: expected {n} entries (one per state), got {}",
                        x.len()
                    )));
                }
                Some(x)
            }
        };
        let offsets = match obj.get("offsets") {
            None | Some(Value::Null) => None,
            Some(Value::Object(o)) => Some(Offsets::from_json(o, m, p)?),
            Some(v) => {
                return Err(Error::ModelFile(format!(
                    "key `offsets`: expected an object with u0, y0 (and u_slope, y_slope), got {}",
                    excerpt(v)
                )));
            }
        };
        let covariance = match obj.get("covariance") {
            None | Some(Value::Null) => None,
            Some(Value::Object(o)) => Some(covariance(o, n, m, p)?),
            Some(v) => {
                return Err(Error::ModelFile(format!(
                    "key `covariance`: expected an object with parametrisation, method and factor, got {}",
                    excerpt(v)
                )));
            }
        };
        let inputs = names(obj, "inputs", m, "u")?;
        let outputs = names(obj, "outputs", p, "y")?;
        let label = match obj.get("label") {
            None | Some(Value::Null) => None,
            Some(Value::String(s)) => Some(s.clone()),
            Some(v) => {
                return Err(Error::ModelFile(format!("key `label`: expected a string, got {}", excerpt(v))));
            }
        };
        let provenance = obj.get("provenance").cloned().unwrap_or(Value::Null);
        Ok(Self {
            system,
            kalman_gain,
            noise_covariance,
            x0,
            offsets,
            covariance,
            inputs,
            outputs,
            label,
            provenance,
        })
    }

    /// The band of frequencies (Hz) that the model's identification data excited, as `identify`
    /// records it in the provenance (`excited_band_hz`: `low`, `high`), found through the
    /// `source` of models made from it by `reduce` or `convert`; `None` when no valid band is
    /// recorded.
    pub fn excited_band_hz(&self) -> Option<(f64, f64)> {
        let mut p = &self.provenance;
        for _ in 0..32 {
            if let Some(band) = p.get("excited_band_hz") {
                let low = band.get("low")?.as_f64()?;
                let high = band.get("high")?.as_f64()?;
                return (low.is_finite() && high.is_finite() && 0.0 <= low && low < high)
                    .then_some((low, high));
            }
            p = p.get("source")?.get("provenance")?;
        }
        None
    }

    /// The model as pretty-printed JSON in the `hankel-model/1` format (numbers round-trip exactly).
    pub fn to_json_string(&self) -> String {
        let s = &self.system;
        let mut obj = Map::new();
        obj.insert("format".into(), json!(FORMAT));
        obj.insert("dt".into(), json!(s.dt()));
        if let Some(label) = &self.label {
            obj.insert("label".into(), json!(label));
        }
        obj.insert("a".into(), json!(mat_to_rows(s.a().as_ref())));
        obj.insert("b".into(), json!(mat_to_rows(s.b().as_ref())));
        obj.insert("c".into(), json!(mat_to_rows(s.c().as_ref())));
        obj.insert("d".into(), json!(mat_to_rows(s.d().as_ref())));
        if let Some(k) = &self.kalman_gain {
            obj.insert("k".into(), json!(mat_to_rows(k.as_ref())));
        }
        if let Some(nc) = &self.noise_covariance {
            obj.insert(
                "noise_covariance".into(),
                json!({"q": mat_to_rows(nc.q.as_ref()), "r": mat_to_rows(nc.r.as_ref()), "s": mat_to_rows(nc.s.as_ref())}),
            );
        }
        if let Some(x0) = &self.x0 {
            obj.insert("x0".into(), json!(x0));
        }
        if let Some(off) = &self.offsets {
            obj.insert("offsets".into(), off.to_json());
        }
        if let Some(cov) = &self.covariance {
            obj.insert(
                "covariance".into(),
                json!({
                    "parametrisation": PARAMETRISATION,
                    "method": cov.method,
                    "samples": cov.samples,
                    "residual_variance": cov.residual_variance,
                    "factor": mat_to_rows(cov.factor.as_ref()),
                }),
            );
        }
        obj.insert("inputs".into(), json!(self.inputs));
        obj.insert("outputs".into(), json!(self.outputs));
        if !self.provenance.is_null() {
            obj.insert("provenance".into(), self.provenance.clone());
        }
        let mut text = serde_json::to_string_pretty(&Value::Object(obj)).expect("a JSON value serialises");
        text.push('\n');
        text
    }
}

/// The `covariance` object of an `n`-state model with `m` inputs and `p` outputs.
fn covariance(o: &Map<String, Value>, n: usize, m: usize, p: usize) -> Result<ParameterCovariance> {
    const KEYS: &[&str] = &["parametrisation", "method", "samples", "residual_variance", "factor"];
    if let Some(k) = o.keys().find(|k| !KEYS.contains(&k.as_str())) {
        return Err(Error::ModelFile(format!(
            "key `covariance.{}`: unknown (known keys: {})",
            crate::input::quote(k),
            KEYS.join(", ")
        )));
    }
    match o.get("parametrisation") {
        Some(Value::String(s)) if s == PARAMETRISATION => {}
        other => {
            return Err(Error::ModelFile(format!(
                "key `covariance.parametrisation`: expected \"{PARAMETRISATION}\" (vec(A), vec(B), vec(C), vec(D), \
                 row-major), got {}",
                other.map_or("nothing".into(), excerpt)
            )));
        }
    }
    let method = match o.get("method") {
        None | Some(Value::Null) => String::new(),
        Some(Value::String(s)) => s.clone(),
        Some(v) => {
            return Err(Error::ModelFile(format!(
                "key `covariance.method`: expected a string, got {}",
                excerpt(v)
            )));
        }
    };
    let samples = match o.get("samples") {
        None | Some(Value::Null) => 0,
        Some(v) => v.as_u64().and_then(|s| usize::try_from(s).ok()).ok_or_else(|| {
            Error::ModelFile(format!("key `covariance.samples`: expected a whole number, got {}", excerpt(v)))
        })?,
    };
    let residual_variance = match o.get("residual_variance") {
        None | Some(Value::Null) => Vec::new(),
        Some(v) => {
            let r = number_array(v, "covariance.residual_variance")?;
            if !r.is_empty() && r.len() != p {
                return Err(Error::ModelFile(format!(
                    "key `covariance.residual_variance`: expected {p} entries (one per output), got {}",
                    r.len()
                )));
            }
            r
        }
    };
    let rows = matrix_value(o.get("factor"), "covariance.factor")?;
    let params = parameter_count(n, m, p);
    let rank = rows.first().map_or(0, Vec::len);
    if rank > params {
        return Err(Error::ModelFile(format!(
            "key `covariance.factor`: {rank} columns, more than the {params} parameters (rows)"
        )));
    }
    let factor =
        to_mat("covariance.factor", &rows, params, rank, "one row per parameter, n² + nm + pn + pm")?;
    Ok(ParameterCovariance { factor, method, samples, residual_variance })
}

fn default_names(prefix: &str, count: usize) -> Vec<String> {
    if count == 1 {
        return vec![prefix.to_string()];
    }
    (1..=count).map(|i| format!("{prefix}{i}")).collect()
}

fn required_matrix(obj: &Map<String, Value>, key: &str) -> Result<Vec<Vec<f64>>> {
    matrix_value(obj.get(key), key)
}

fn matrix_value(v: Option<&Value>, key: &str) -> Result<Vec<Vec<f64>>> {
    let v = v.ok_or_else(|| {
        Error::ModelFile(format!("missing key `{key}` (a matrix, as nested arrays of rows)"))
    })?;
    let Value::Array(rows) = v else {
        return Err(Error::ModelFile(format!("key `{key}`: expected an array of rows, got {}", excerpt(v))));
    };
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            let Value::Array(entries) = row else {
                return Err(Error::ModelFile(format!(
                    "key `{key}`: row {} is not an array: {}",
                    i + 1,
                    excerpt(row)
                )));
            };
            entries
                .iter()
                .enumerate()
                .map(|(j, e)| {
                    let at = || format!("key `{key}`: entry at row {}, column {}", i + 1, j + 1);
                    let x = e.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                        Error::ModelFile(format!("{} is not a finite number: {}", at(), excerpt(e)))
                    })?;
                    check_magnitude(x, at)
                })
                .collect()
        })
        .collect()
}

fn to_mat(key: &str, rows: &[Vec<f64>], nrows: usize, ncols: usize, why: &str) -> Result<Mat<f64>> {
    // An empty dimension may be written `[]` or as rows of empty arrays.
    if nrows == 0 || ncols == 0 {
        let ok = rows.is_empty() || (rows.len() == nrows && rows.iter().all(Vec::is_empty));
        if !ok {
            return Err(Error::ModelFile(format!(
                "key `{key}`: expected a {nrows}×{ncols} matrix ({why}), got {} rows",
                rows.len()
            )));
        }
        return Ok(Mat::zeros(nrows, ncols));
    }
    if rows.len() != nrows {
        return Err(Error::ModelFile(format!(
            "key `{key}`: expected {nrows} rows ({why}), got {}",
            rows.len()
        )));
    }
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        return Err(Error::ModelFile(format!(
            "key `{key}`: expected {ncols} columns ({why}), but row {} has {}",
            i + 1,
            r.len()
        )));
    }
    Ok(Mat::from_fn(nrows, ncols, |i, j| rows[i][j]))
}

fn names(obj: &Map<String, Value>, key: &str, count: usize, prefix: &str) -> Result<Vec<String>> {
    match obj.get(key) {
        None | Some(Value::Null) => Ok(default_names(prefix, count)),
        Some(Value::Array(items)) => {
            let names: Vec<String> = items
                .iter()
                .map(|v| v.as_str().map(str::to_string))
                .collect::<Option<_>>()
                .ok_or_else(|| Error::ModelFile(format!("key `{key}`: expected an array of strings")))?;
            if names.len() != count {
                return Err(Error::ModelFile(format!(
                    "key `{key}`: expected {count} names (one per {}), got {}",
                    if prefix == "u" { "input, the columns of `b`" } else { "output, the rows of `c`" },
                    names.len()
                )));
            }
            Ok(names)
        }
        Some(v) => {
            Err(Error::ModelFile(format!("key `{key}`: expected an array of strings, got {}", excerpt(v))))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::statespace::mat;

    #[test]
    fn a_hand_written_file_loads() {
        let m = Model::from_json_str(r#"{"a": [[0.5]], "b": [[1]], "c": [[2]], "d": [[0]], "dt": 0.01}"#)
            .unwrap();
        assert_eq!(m.system.order(), 1);
        assert_eq!(m.system.dt(), Some(0.01));
        assert_eq!(m.inputs, vec!["u"]);
        let cont = Model::from_json_str(r#"{"a": [[-1]], "b": [[1]], "c": [[1]], "d": [[0]]}"#).unwrap();
        assert_eq!(cont.system.dt(), None);
    }

    #[test]
    fn round_trip_is_exact() {
        let sys = StateSpace::discrete(
            mat(&[&[0.1 + 0.2, 1.0 / 3.0], &[-1e-300, 0.9]]),
            mat(&[&[1.0, 0.0], &[0.5, 2.0]]),
            mat(&[&[std::f64::consts::PI, 1.0]]),
            mat(&[&[0.0, -0.0041]]),
            1e-4,
        )
        .unwrap();
        let mut m = Model::new(sys);
        m.kalman_gain = Some(mat(&[&[0.25], &[0.125]]));
        m.x0 = Some(vec![1.0, -2.0]);
        m.label = Some("P_I".into());
        m.provenance = json!({"command": "test"});
        let back = Model::from_json_str(&m.to_json_string()).unwrap();
        assert_eq!(back, m);
        m.offsets = Some(Offsets {
            u0: vec![0.1, -3.0],
            y0: vec![2.5],
            u_slope: Some(vec![0.0, 1e-3]),
            y_slope: Some(vec![-7.0]),
        });
        let back = Model::from_json_str(&m.to_json_string()).unwrap();
        assert_eq!(back, m);
        // every bit of many ordinary numbers: serde_json's default parser (without its
        // `float_roundtrip` feature) reads e.g. -1.0640430077746281 one ulp off
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let n = 300;
        let a = Mat::from_fn(n, n, |i, j| if i == j { 0.5 } else { 0.0 });
        let mut c = Mat::from_fn(1, n, |_, _| rng.random_range(-3.0..3.0));
        c[(0, 0)] = -1.0640430077746281;
        let sys =
            StateSpace::discrete(a, Mat::from_fn(n, 1, |i, _| 1e-3 * i as f64), c, Mat::zeros(1, 1), 0.1)
                .unwrap();
        let m = Model::new(sys);
        let back = Model::from_json_str(&m.to_json_string()).unwrap();
        for j in 0..n {
            assert_eq!(back.system.c()[(0, j)].to_bits(), m.system.c()[(0, j)].to_bits(), "C[0][{j}]");
        }
    }

    #[test]
    fn errors_name_the_key() {
        let cases = [
            (r#"{"a": [[1, 2]], "b": [[1]], "c": [[1]], "d": [[0]]}"#, "key `a`"),
            (r#"{"a": [[1]], "b": [[1], [2]], "c": [[1]], "d": [[0]]}"#, "key `b`: expected 1 rows"),
            (r#"{"a": [[1]], "b": [[1]], "c": [[1, 3]], "d": [[0]]}"#, "key `c`: expected 1 columns"),
            (r#"{"a": [[1]], "b": [[1]], "c": [[1]]}"#, "missing key `d`"),
            (r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [["x"]]}"#, "row 1, column 1"),
            (r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [[0]], "format": "other/2"}"#, "key `format`"),
            (r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [[0]], "dt": -1}"#, "key `dt`"),
            (r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [[0]], "A": 1}"#, "unknown key `A`"),
            (r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [[0]], "x0": [1, 2]}"#, "key `x0`"),
            ("{\n\"a\": [[1]],, }", "line 2, column"),
        ];
        for (text, needle) in cases {
            let err = Model::from_json_str(text).unwrap_err().to_string();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }

    #[test]
    fn nonsense_that_parses_is_refused_with_the_key_named() {
        let cases = [
            (r#"{"a": [], "b": [], "c": [], "d": []}"#, "keys `a`, `b`, `c`, `d` are all empty"),
            (r#"{"a": [[]], "b": [[]], "c": [[]], "d": [[]]}"#, "key `a`: must be square"),
            (r#"{"a": [[0.5]], "b": [[1]], "c": [], "d": []}"#, "key `c`: the model has no outputs"),
            (
                r#"{"a": [[1e308]], "b": [[1]], "c": [[1]], "d": [[0]]}"#,
                "key `a`: entry at row 1, column 1 is 1e308",
            ),
            (r#"{"a": [[0.5]], "b": [[1]], "c": [[1]], "d": [[0]], "x0": [-1e101]}"#, "key `x0`: entry 1"),
            (r#"{"a": [[0.5]], "a": [[1, 2]], "b": [[1]], "c": [[1]], "d": [[0]]}"#, "key `a` appears twice"),
            (
                r#"{"a": [[0.5]], "b": [[1]], "c": [[1]], "d": [[0]], "noise_covariance": {"q": [[1]], "q": [[2]]}}"#,
                "key `noise_covariance.q` appears twice",
            ),
        ];
        for (text, needle) in cases {
            let err = Model::from_json_str(text).unwrap_err().to_string();
            assert!(err.contains(needle), "{text}: {err}");
        }
        let long = format!(
            r#"{{"a": [[0.5]], "b": [[1]], "c": [[1]], "d": [[0]], "label": [{}]}}"#,
            "1,".repeat(100_000) + "1"
        );
        let err = Model::from_json_str(&long).unwrap_err().to_string();
        assert!(err.len() < 300, "{}", err.len());
    }

    #[test]
    fn a_static_gain_loads() {
        let m = Model::from_json_str(r#"{"a": [], "b": [], "c": [], "d": [[2, 3]], "dt": 1}"#).unwrap();
        assert_eq!((m.system.order(), m.system.n_inputs(), m.system.n_outputs()), (0, 2, 1));
    }

    #[test]
    fn offsets_are_checked_against_the_channels() {
        let base = r#""a": [[0.5]], "b": [[1, 0]], "c": [[2]], "d": [[0, 0]], "dt": 0.01"#;
        let load = |extra: &str| Model::from_json_str(&format!("{{{base}, {extra}}}"));
        let ok = load(r#""offsets": {"u0": [1, 2], "y0": [3]}"#).unwrap();
        assert_eq!(ok.offsets, Some(Offsets::constant(vec![1.0, 2.0], vec![3.0])));
        let err = |extra: &str| load(extra).unwrap_err().to_string();
        assert!(err(r#""offsets": {"u0": [1], "y0": [3]}"#).contains("offsets.u0`: expected 2 entries"));
        assert!(err(r#""offsets": {"u0": [1, 2]}"#).contains("missing `y0`"));
        assert!(err(r#""offsets": {"u0": [1, 2], "y0": [3], "u_slope": [0, 0]}"#).contains("both"));
        assert!(err(r#""offsets": {"u0": [1, 2], "y0": [3], "bias": 1}"#).contains("offsets.bias"));
        assert!(err(r#""offsets": {"u0": [1, 2], "y0": ["x"]}"#).contains("not a finite number"));
        assert!(err(r#""offsets": [1]"#).contains("expected an object"));
    }

    #[test]
    fn a_logged_input_is_simulated_about_the_operating_point() {
        // y = 2 u (static gain) about u0 = 1, y0 = 10: u = 1 gives y = 10, u = 2 gives y = 12.
        let sys = StateSpace::discrete(mat(&[&[0.0]]), mat(&[&[0.0]]), mat(&[&[0.0]]), mat(&[&[2.0]]), 0.5)
            .unwrap();
        let mut m = Model::new(sys);
        m.offsets = Some(Offsets::constant(vec![1.0], vec![10.0]));
        let u = Mat::from_fn(2, 1, |k, _| [1.0, 2.0][k]);
        let y = m.simulate_logged(u.as_ref(), None).unwrap();
        assert_eq!((y[(0, 0)], y[(1, 0)]), (10.0, 12.0));
        m.offsets = None;
        assert_eq!(m.simulate_logged(u.as_ref(), None).unwrap()[(1, 0)], 4.0);
    }
}
