//! The operating point a model was identified about: what detrending removed from the data.
//!
//! A model identified from detrended data relates deviations, not the logged signals:
//!
//! ```text
//! u(t) = u₀ + s_u t + ũ(t),     y(t) = y₀ + s_y t + ỹ(t),     ỹ = G ũ,
//! ```
//!
//! with `t` the time since a record's first sample. Mean removal gives `u₀, y₀` (the channel means)
//! and no slopes; removing a least-squares line gives the line's value at the first sample and its
//! slope in units per second. A consumer that feeds the model a logged record removes the trend
//! from the inputs ([`Offsets::remove`]), runs the model on `ũ`, compares with `ỹ`, and adds the
//! output trend back for display ([`Offsets::add_to_outputs`]). The frequency response is that of
//! `G` alone: offsets do not enter it.

use crate::error::{Error, Result};
use crate::model_numbers::number_array;
use faer::Mat;
use serde_json::{Map, Value, json};

/// The trend detrending removed from every channel (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Offsets {
    /// Each input's value at a record's first sample (its mean when no slope is stored).
    pub u0: Vec<f64>,
    /// Each output's value at a record's first sample (its mean when no slope is stored).
    pub y0: Vec<f64>,
    /// Each input's slope in units per second, when a line was removed.
    pub u_slope: Option<Vec<f64>>,
    /// Each output's slope in units per second, when a line was removed.
    pub y_slope: Option<Vec<f64>>,
}

impl Offsets {
    /// Offsets of constant operating point `u0`, `y0` (mean removal).
    pub fn constant(u0: Vec<f64>, y0: Vec<f64>) -> Self {
        Self { u0, y0, u_slope: None, y_slope: None }
    }

    /// Whether a linear trend (not only a constant) is stored.
    pub fn has_slopes(&self) -> bool {
        self.u_slope.is_some() || self.y_slope.is_some()
    }

    /// The input trend `u₀ + s_u t` of input `j` at time `t` seconds into a record.
    pub fn input_at(&self, j: usize, t: f64) -> f64 {
        self.u0[j] + self.u_slope.as_ref().map_or(0.0, |s| s[j] * t)
    }

    /// The output trend `y₀ + s_y t` of output `i` at time `t` seconds into a record.
    pub fn output_at(&self, i: usize, t: f64) -> f64 {
        self.y0[i] + self.y_slope.as_ref().map_or(0.0, |s| s[i] * t)
    }

    /// Subtracts the trends from a logged record (`u`: N×m, `y`: N×p, sample time `dt`), giving the
    /// deviations the model relates. Columns beyond the stored channels are left alone.
    pub fn remove(&self, u: &mut Mat<f64>, y: &mut Mat<f64>, dt: f64) {
        for j in 0..u.ncols().min(self.u0.len()) {
            for (k, v) in u.col_as_slice_mut(j).iter_mut().enumerate() {
                *v -= self.input_at(j, k as f64 * dt);
            }
        }
        for i in 0..y.ncols().min(self.y0.len()) {
            for (k, v) in y.col_as_slice_mut(i).iter_mut().enumerate() {
                *v -= self.output_at(i, k as f64 * dt);
            }
        }
    }

    /// Adds the input trends to deviations `u` (N×m): the logged input of a record.
    pub fn add_to_inputs(&self, u: &mut Mat<f64>, dt: f64) {
        for j in 0..u.ncols().min(self.u0.len()) {
            for (k, v) in u.col_as_slice_mut(j).iter_mut().enumerate() {
                *v += self.input_at(j, k as f64 * dt);
            }
        }
    }

    /// Adds the output trends to deviations `y` (N×p): the model's output in the logged units.
    pub fn add_to_outputs(&self, y: &mut Mat<f64>, dt: f64) {
        for i in 0..y.ncols().min(self.y0.len()) {
            for (k, v) in y.col_as_slice_mut(i).iter_mut().enumerate() {
                *v += self.output_at(i, k as f64 * dt);
            }
        }
    }
}

impl Offsets {
    /// As a model file stores it (its `offsets` key): `{"u0": [...], "y0": [...]}`, with `u_slope`
    /// and `y_slope` only when a line was removed.
    pub fn to_json(&self) -> Value {
        let mut o = Map::new();
        o.insert("u0".into(), json!(self.u0));
        o.insert("y0".into(), json!(self.y0));
        if let Some(s) = &self.u_slope {
            o.insert("u_slope".into(), json!(s));
        }
        if let Some(s) = &self.y_slope {
            o.insert("y_slope".into(), json!(s));
        }
        Value::Object(o)
    }

    /// Reads the object [`Self::to_json`] writes, for a model of `m` inputs and `p` outputs: `u0`
    /// (m entries) and `y0` (p entries), with `u_slope` and `y_slope` both or neither. Errors name
    /// the key (`offsets.u0`, …) and what was expected.
    pub fn from_json(o: &Map<String, Value>, m: usize, p: usize) -> Result<Self> {
        const KEYS: &[&str] = &["u0", "y0", "u_slope", "y_slope"];
        if let Some(k) = o.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(Error::ModelFile(format!(
                "key `offsets.{}`: unknown (known: {})",
                crate::input::quote(k),
                KEYS.join(", ")
            )));
        }
        let vector = |key: &str, len: usize, per: &str| -> Result<Option<Vec<f64>>> {
            let full = format!("offsets.{key}");
            match o.get(key) {
                None | Some(Value::Null) => Ok(None),
                Some(v) => {
                    let x = number_array(v, &full)?;
                    if x.len() != len {
                        return Err(Error::ModelFile(format!(
                            "key `{full}`: expected {len} entries (one per {per}), got {}",
                            x.len()
                        )));
                    }
                    Ok(Some(x))
                }
            }
        };
        let missing = |key: &str| Error::ModelFile(format!("key `offsets`: missing `{key}`"));
        let u0 = vector("u0", m, "input")?.ok_or_else(|| missing("u0"))?;
        let y0 = vector("y0", p, "output")?.ok_or_else(|| missing("y0"))?;
        let u_slope = vector("u_slope", m, "input")?;
        let y_slope = vector("y_slope", p, "output")?;
        if u_slope.is_some() != y_slope.is_some() {
            return Err(Error::ModelFile(
                "key `offsets`: give both `u_slope` and `y_slope` (a linear trend) or neither".into(),
            ));
        }
        Ok(Offsets { u0, y0, u_slope, y_slope })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remove_then_add_is_the_identity_and_follows_the_line() {
        let off = Offsets {
            u0: vec![1.0],
            y0: vec![-2.0, 0.5],
            u_slope: Some(vec![3.0]),
            y_slope: Some(vec![0.0, -1.0]),
        };
        let dt = 0.25;
        let u0 = Mat::from_fn(5, 1, |k, _| k as f64);
        let y0 = Mat::from_fn(5, 2, |k, i| (k * (i + 1)) as f64);
        let (mut u, mut y) = (u0.clone(), y0.clone());
        off.remove(&mut u, &mut y, dt);
        // Sample 4 is t = 1 s: u trend 1 + 3 = 4, y₂ trend 0.5 − 1 = −0.5.
        assert_eq!(u[(4, 0)], 4.0 - 4.0);
        assert_eq!(y[(4, 1)], 8.0 + 0.5);
        off.add_to_inputs(&mut u, dt);
        off.add_to_outputs(&mut y, dt);
        assert_eq!(u, u0);
        assert_eq!(y, y0);
        assert!(off.has_slopes());
        assert!(!Offsets::constant(vec![1.0], vec![2.0]).has_slopes());
    }
}
