//! Time simulation (`lsim`) of a state-space model driven by a sampled input.
//!
//! A discrete model is simulated by its recursion, one row of `u` per sample:
//!
//! ```text
//! y[k] = C x[k] + D u[k],     x[k+1] = A x[k] + B u[k],     x[0] = x0 (or 0),
//! ```
//!
//! so `y[k]` responds to `u[k]` immediately only through `D`. With `u` the unit impulse
//! (`u[0] = 1`, then 0), `y[0] = D` and `y[k] = C A^{k−1} B` for `k ≥ 1`: the Markov parameters.
//!
//! A continuous model is simulated through its exact zero-order-hold discretisation
//! ([`crate::convert::Discretization::Zoh`]): if the input is held constant between samples, the
//! discrete model reproduces the continuous state and output *exactly* at the sample instants
//! `t = k·dt`, with no integration error — e.g. the step response of `1/(τs + 1)` is
//! `1 − e^{−k·dt/τ}` to rounding.
//!
//! The loop copies `A`, `B`, `C`, `D` and the input into row-major buffers once and reuses two state
//! vectors, so a sample costs `O(n² + n(m + p) + pm)` multiply-adds and no allocation.

use crate::convert::Discretization;
use crate::error::{Error, Result};
use crate::statespace::StateSpace;
use faer::{Mat, MatRef};

fn row_major(x: MatRef<'_, f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(x.nrows() * x.ncols());
    for i in 0..x.nrows() {
        for j in 0..x.ncols() {
            v.push(x[(i, j)]);
        }
    }
    v
}

/// `out = M x` for row-major `M` (`out.len()` rows).
#[inline]
fn mat_vec_add(out: &mut [f64], m: &[f64], x: &[f64]) {
    let cols = x.len();
    if cols == 0 {
        return;
    }
    for (o, row) in out.iter_mut().zip(m.chunks_exact(cols)) {
        *o += row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
    }
}

impl StateSpace {
    /// Simulates a discrete model: `u` is `N × m` (one row per sample), the result `y` is `N × p`.
    /// `x0` is the initial state (zero when `None`).
    pub fn simulate(&self, u: MatRef<'_, f64>, x0: Option<&[f64]>) -> Result<Mat<f64>> {
        self.simulate_states(u, x0).map(|(y, _)| y)
    }

    /// Like [`StateSpace::simulate`], also returning the state after the last sample, `x[N]`.
    pub fn simulate_states(&self, u: MatRef<'_, f64>, x0: Option<&[f64]>) -> Result<(Mat<f64>, Vec<f64>)> {
        if !self.is_discrete() {
            return Err(Error::WrongTimeDomain(
                "simulate needs a discrete-time model; for a continuous one use simulate_zoh with a sample time"
                    .into(),
            ));
        }
        let (n, m, p) = (self.order(), self.n_inputs(), self.n_outputs());
        if u.ncols() != m {
            return Err(Error::Dimension(format!(
                "the input has {} columns but the model has {m} inputs",
                u.ncols()
            )));
        }
        let mut x = match x0 {
            None => vec![0.0; n],
            Some(x0) if x0.len() == n => x0.to_vec(),
            Some(x0) => {
                return Err(Error::Dimension(format!(
                    "the initial state has {} entries but the model has {n} states",
                    x0.len()
                )));
            }
        };
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotFinite("x0", i, 0));
        }
        let samples = u.nrows();
        let u_rows = row_major(u);
        if let Some(idx) = u_rows.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotFinite("u", idx / m.max(1), idx % m.max(1)));
        }
        let (a, b, c, d) = (
            row_major(self.a().as_ref()),
            row_major(self.b().as_ref()),
            row_major(self.c().as_ref()),
            row_major(self.d().as_ref()),
        );
        let mut x_next = vec![0.0; n];
        let mut y_rows = vec![0.0; samples * p];
        for k in 0..samples {
            let u_k = &u_rows[k * m..(k + 1) * m];
            let y_k = &mut y_rows[k * p..(k + 1) * p];
            mat_vec_add(y_k, &c, &x);
            mat_vec_add(y_k, &d, u_k);
            x_next.iter_mut().for_each(|v| *v = 0.0);
            mat_vec_add(&mut x_next, &a, &x);
            mat_vec_add(&mut x_next, &b, u_k);
            std::mem::swap(&mut x, &mut x_next);
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::Numerical(format!(
                "the simulation overflowed (state {i} is not finite): the model is unstable for this input"
            )));
        }
        let y = Mat::from_fn(samples, p, |i, j| y_rows[i * p + j]);
        Ok((y, x))
    }

    /// Simulates a continuous model with the input held constant over each interval of `dt` seconds
    /// (exact ZOH discretisation); `u` is `N × m`, `y` is `N × p` at `t = 0, dt, …, (N−1)·dt`.
    pub fn simulate_zoh(&self, u: MatRef<'_, f64>, dt: f64, x0: Option<&[f64]>) -> Result<Mat<f64>> {
        if self.is_discrete() {
            return Err(Error::WrongTimeDomain(
                "simulate_zoh needs a continuous-time model; for a discrete one use simulate".into(),
            ));
        }
        self.c2d(dt, Discretization::Zoh)?.simulate(u, x0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::test_models::random_stable;
    use crate::statespace::mat;

    #[test]
    fn the_impulse_response_is_the_markov_parameters() {
        let dt = 1e-3;
        let sys = random_stable(7, 2, 3, dt, (0.01, 0.5), 1.2, 11).c2d(dt, Discretization::Zoh).unwrap();
        let samples = 40;
        for inp in 0..2 {
            let u = Mat::from_fn(samples, 2, |k, j| if k == 0 && j == inp { 1.0 } else { 0.0 });
            let y = sys.simulate(u.as_ref(), None).unwrap();
            assert_eq!((y.nrows(), y.ncols()), (samples, 3));
            let mut a_power_b = sys.b().clone(); // A^{k−1} B
            for k in 0..samples {
                for out in 0..3 {
                    let expect =
                        if k == 0 { sys.d()[(out, inp)] } else { (sys.c() * &a_power_b)[(out, inp)] };
                    assert!((y[(k, out)] - expect).abs() < 1e-12 * (1.0 + expect.abs()), "k={k}");
                }
                if k > 0 {
                    a_power_b = sys.a() * &a_power_b;
                }
            }
        }
    }

    #[test]
    fn zoh_step_of_a_first_order_lag_is_exact_at_the_samples() {
        let tau = 0.0137;
        let dt = 1e-3;
        let sys = StateSpace::continuous(
            mat(&[&[-1.0 / tau]]),
            mat(&[&[1.0 / tau]]),
            mat(&[&[1.0]]),
            mat(&[&[0.0]]),
        )
        .unwrap();
        let samples = 200;
        let y = sys.simulate_zoh(Mat::from_fn(samples, 1, |_, _| 1.0).as_ref(), dt, None).unwrap();
        for k in 0..samples {
            let expect = 1.0 - (-(k as f64) * dt / tau).exp();
            assert!((y[(k, 0)] - expect).abs() < 1e-14, "k={k}: {} vs {expect}", y[(k, 0)]);
        }
    }

    #[test]
    fn initial_state_and_final_state() {
        // x[k+1] = 0.5 x[k]: free response 0.5^k x0, final state 0.5^N x0.
        let sys = StateSpace::discrete(mat(&[&[0.5]]), mat(&[&[1.0]]), mat(&[&[2.0]]), mat(&[&[0.0]]), 0.1)
            .unwrap();
        let (y, xf) = sys.simulate_states(Mat::zeros(5, 1).as_ref(), Some(&[4.0])).unwrap();
        for k in 0..5 {
            assert_eq!(y[(k, 0)], 8.0 * 0.5f64.powi(k as i32));
        }
        assert_eq!(xf, vec![0.125]);
    }

    #[test]
    fn bad_arguments_are_reported() {
        let sys = StateSpace::discrete(mat(&[&[0.5]]), mat(&[&[1.0]]), mat(&[&[2.0]]), mat(&[&[0.0]]), 0.1)
            .unwrap();
        let err = sys.simulate(Mat::zeros(3, 2).as_ref(), None).unwrap_err().to_string();
        assert!(err.contains("2 columns") && err.contains("1 inputs"), "{err}");
        assert!(sys.simulate(Mat::zeros(3, 1).as_ref(), Some(&[1.0, 2.0])).is_err());
        let mut u = Mat::zeros(3, 1);
        u[(2, 0)] = f64::NAN;
        assert_eq!(sys.simulate(u.as_ref(), None).unwrap_err(), Error::NotFinite("u", 2, 0));
        assert!(matches!(
            sys.simulate_zoh(Mat::zeros(3, 1).as_ref(), 0.1, None),
            Err(Error::WrongTimeDomain(_))
        ));
        let cont = sys.d2c(Discretization::Zoh).unwrap();
        assert!(matches!(cont.simulate(Mat::zeros(3, 1).as_ref(), None), Err(Error::WrongTimeDomain(_))));
    }
}
