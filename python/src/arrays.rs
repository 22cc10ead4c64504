//! numpy arrays in and out: every argument checked (type, dtype, shape, finiteness) with a
//! message that names it, and the library's `faer::Mat` (column-major, owned) built from the
//! array's own buffer in one pass.

use crate::errors::hankel_error;
use faer::Mat;
use numpy::ndarray::{ArrayView2, Axis, Ix1, Ix2};
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use numpy::{PyArrayDescrMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyComplex;

/// A signal of `N` samples as the library's `N × k` matrix, and whether it was given 1-D.
pub struct Signal {
    pub mat: Mat<f64>,
    pub one_d: bool,
}

/// The float64 array `obj` stands for: itself when it is one (no copy), else a converted copy
/// of an array of integers or other real floats, or of a list. Complex, boolean, object and text
/// data are refused naming `name`.
fn float_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(a.clone());
    }
    let np = py.import("numpy")?;
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        let dtype = a.dtype();
        let kind = dtype.kind();
        if matches!(kind, b'f' | b'i' | b'u') {
            let converted = np.call_method1("asarray", (obj, "float64"))?;
            return Ok(converted.cast_into::<PyArrayDyn<f64>>()?);
        }
        let what = dtype.str()?.to_string();
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an array of real numbers (float64, or integers), got dtype {what}"
        )));
    }
    if obj.is_instance_of::<PyComplex>() || obj.is_instance_of::<pyo3::types::PyString>() || obj.is_none() {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an array of real numbers, got {}",
            obj.get_type().name()?
        )));
    }
    match np.call_method1("asarray", (obj,)) {
        Ok(a) => {
            let a = a.cast_into::<PyUntypedArray>()?;
            let kind = a.dtype().kind();
            if matches!(kind, b'f' | b'i' | b'u') {
                Ok(np.call_method1("asarray", (a, "float64"))?.cast_into::<PyArrayDyn<f64>>()?)
            } else {
                Err(PyTypeError::new_err(format!(
                    "{name}: expected real numbers, got {} of dtype {}",
                    obj.get_type().name()?,
                    a.dtype().str()?
                )))
            }
        }
        Err(_) => Err(PyTypeError::new_err(format!(
            "{name}: expected an array of real numbers, got {}",
            obj.get_type().name()?
        ))),
    }
}

/// Copies a 2-D view into a column-major matrix, stopping at the first non-finite entry.
fn to_mat(view: ArrayView2<'_, f64>, name: &str, one_d: bool) -> PyResult<Mat<f64>> {
    let (n, k) = view.dim();
    let mut mat = Mat::<f64>::zeros(n, k);
    for j in 0..k {
        let col = mat.col_as_slice_mut(j);
        for (i, (dst, &v)) in col.iter_mut().zip(view.column(j).iter()).enumerate() {
            if !v.is_finite() {
                let at = if one_d { format!("{name}[{i}]") } else { format!("{name}[{i}, {j}]") };
                return Err(hankel_error(format!("{at} is {v}: every sample must be a finite number")));
            }
            *dst = v;
        }
    }
    Ok(mat)
}

/// A signal argument: `(N,)` (one channel) or `(N, k)`, with `N ≥ 1` samples and `k ≥ 1` channels.
/// A C-contiguous float64 array is read in place; the one copy made is the library's own
/// column-major matrix.
pub fn signal<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Signal> {
    let arr = float_array(py, obj, name)?;
    let ro: PyReadonlyArrayDyn<'py, f64> = arr
        .try_readonly()
        .map_err(|e| hankel_error(format!("{name}: the array cannot be read ({e}); pass a copy")))?;
    let view = ro.as_array();
    let shape = view.shape().to_vec();
    // The common case, a C-contiguous (N,) array: one copy of the buffer, one vectorisable scan.
    if let (1, Ok(slice)) = (shape.len(), ro.as_slice())
        && !slice.is_empty()
    {
        if let Some(i) = slice.iter().position(|v| !v.is_finite()) {
            return Err(hankel_error(format!(
                "{name}[{i}] is {}: every sample must be a finite number",
                slice[i]
            )));
        }
        let mut mat = Mat::<f64>::zeros(slice.len(), 1);
        mat.col_as_slice_mut(0).copy_from_slice(slice);
        return Ok(Signal { mat, one_d: true });
    }
    let (view2, one_d) = match shape.len() {
        1 => {
            let v1 = view.into_dimensionality::<Ix1>().map_err(|e| hankel_error(format!("{name}: {e}")))?;
            (v1.insert_axis(Axis(1)), true)
        }
        2 => (view.into_dimensionality::<Ix2>().map_err(|e| hankel_error(format!("{name}: {e}")))?, false),
        _ => {
            return Err(hankel_error(format!(
                "{name}: expected a 1-D array (N,) or a 2-D array (N, channels), got shape {}",
                shape_text(&shape)
            )));
        }
    };
    let (n, k) = view2.dim();
    if n == 0 {
        return Err(hankel_error(format!("{name}: no samples (shape {})", shape_text(&shape))));
    }
    if k == 0 {
        return Err(hankel_error(format!("{name}: no channels (shape {})", shape_text(&shape))));
    }
    Ok(Signal { mat: to_mat(view2, name, one_d)?, one_d })
}

/// A 1-D vector argument of finite numbers (an initial state, a list of frequencies).
pub fn vector<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let arr = float_array(py, obj, name)?;
    let ro =
        arr.try_readonly().map_err(|e| hankel_error(format!("{name}: the array cannot be read ({e})")))?;
    let view = ro.as_array();
    let shape = view.shape().to_vec();
    let flat: Vec<f64> = match shape.len() {
        0 => vec![*view.iter().next().expect("a 0-D array has one element")],
        1 => view.iter().copied().collect(),
        _ => {
            return Err(hankel_error(format!(
                "{name}: expected a 1-D array, got shape {}",
                shape_text(&shape)
            )));
        }
    };
    if let Some((i, v)) = flat.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(hankel_error(format!("{name}[{i}] is {v}: expected finite numbers")));
    }
    Ok(flat)
}

/// `(3, 4)` as numpy prints a shape.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// A matrix as a new C-contiguous `(rows, cols)` numpy array.
pub fn mat_to_py<'py>(py: Python<'py>, m: &Mat<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (r, c) = (m.nrows(), m.ncols());
    let mut v = Vec::with_capacity(r * c);
    for i in 0..r {
        for j in 0..c {
            v.push(m[(i, j)]);
        }
    }
    PyArray1::from_vec(py, v).reshape([r, c])
}

/// An `N × k` output signal as numpy: `(N,)` when `flat`, else `(N, k)`.
pub fn signal_to_py<'py>(py: Python<'py>, m: &Mat<f64>, flat: bool) -> PyResult<Bound<'py, PyAny>> {
    if flat && m.ncols() == 1 {
        Ok(PyArray1::from_slice(py, m.col_as_slice(0)).into_any())
    } else {
        Ok(mat_to_py(py, m)?.into_any())
    }
}
