//! Poles, their natural frequency and damping, DC gain and stability.
//!
//! The poles are the eigenvalues of `A`. A continuous pole `s = σ + jω` has natural frequency
//! `ω_n = |s|` and damping ratio `ζ = −σ/|s|`. A discrete pole `z` is mapped back to the `s`-plane
//! through `s = ln(z)/dt` (principal logarithm), which gives the same two numbers for the
//! continuous system whose ZOH discretisation has that pole. A pole at `z = 0` has no such
//! equivalent (infinitely fast); its frequency and damping are `None`.
//!
//! The DC gain is `G(0) = D − C A⁻¹ B` in continuous time and `G(1) = D + C (I − A)⁻¹ B` in discrete
//! time; it does not exist when a pole sits at `s = 0` (`z = 1`).

use crate::error::{Error, Result};
use crate::statespace::StateSpace;
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, c64};
use std::f64::consts::PI;

/// One pole of a model with its continuous-time equivalent characteristics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pole {
    /// The eigenvalue of `A` (in the `s`- or `z`-plane, as the model is).
    pub value: c64,
    /// Natural frequency `|s|/(2π)` in Hz, `None` for a discrete pole at `z = 0`.
    pub natural_frequency_hz: Option<f64>,
    /// Damping ratio `−Re(s)/|s|`, `None` for a discrete pole at `z = 0` or a pole at `s = 0`.
    pub damping_ratio: Option<f64>,
}

impl Pole {
    /// The pole `value` of a model with sample time `dt` (`None`: continuous), with its natural
    /// frequency and damping ratio (see the module documentation).
    pub fn new(value: c64, dt: Option<f64>) -> Pole {
        let s = match dt {
            None => Some(value),
            Some(dt) => (value.norm() > 0.0).then(|| value.ln() / dt),
        };
        let (f, zeta) = match s {
            None => (None, None),
            Some(s) => {
                let w = s.norm();
                (Some(w / (2.0 * PI)), (w > 0.0).then(|| -s.re / w))
            }
        };
        Pole { value, natural_frequency_hz: f, damping_ratio: zeta }
    }
}

/// The eigenvalues of `A`, unsorted.
pub fn eigenvalues(a: MatRef<'_, f64>) -> Result<Vec<c64>> {
    if a.nrows() == 0 {
        return Ok(Vec::new());
    }
    a.eigenvalues().map_err(|e| Error::Numerical(format!("eigenvalues of A did not converge: {e:?}")))
}

impl StateSpace {
    /// The eigenvalues of `A` (unsorted), computed on the first call and kept: the poles, the
    /// stability test and the spectral abscissa share one eigenvalue computation.
    pub fn eigenvalues(&self) -> Result<Vec<c64>> {
        if let Some(eig) = self.eigenvalue_cache().get() {
            return Ok(eig.clone());
        }
        let eig = if self.order() >= crate::schur::BLOCKED_HESSENBERG_MIN {
            // At large orders the Hessenberg reduction is most of the work, and a frequency
            // response needs the same form: reduce once, keep it, and iterate on a copy.
            let hm = crate::freq::hessenberg_model(self);
            let n = hm.n;
            crate::schur::hessenberg_eigenvalues(Mat::from_fn(n, n, |i, j| hm.h[i * n + j]))?
        } else {
            eigenvalues(self.a().as_ref())?
        };
        Ok(self.eigenvalue_cache().get_or_init(|| eig).clone())
    }

    /// The poles with their natural frequency (Hz) and damping ratio, sorted by natural frequency
    /// (then by imaginary part, so a conjugate pair is adjacent with the negative part first).
    pub fn poles(&self) -> Result<Vec<Pole>> {
        let mut poles: Vec<Pole> = self.eigenvalues()?.into_iter().map(|z| Pole::new(z, self.dt())).collect();
        poles.sort_by(|p, q| {
            let fp = p.natural_frequency_hz.unwrap_or(f64::INFINITY);
            let fq = q.natural_frequency_hz.unwrap_or(f64::INFINITY);
            fp.total_cmp(&fq).then(p.value.im.total_cmp(&q.value.im))
        });
        Ok(poles)
    }

    /// Whether every pole is strictly stable: `Re s < 0` in continuous time, `|z| < 1` in discrete.
    pub fn is_stable(&self) -> Result<bool> {
        let eig = self.eigenvalues()?;
        Ok(match self.dt() {
            None => eig.iter().all(|s| s.re < 0.0),
            Some(_) => eig.iter().all(|z| z.norm() < 1.0),
        })
    }

    /// The largest pole magnitude (discrete) or real part (continuous): the stability margin's sign.
    pub fn spectral_abscissa(&self) -> Result<f64> {
        let eig = self.eigenvalues()?;
        Ok(match self.dt() {
            None => eig.iter().map(|s| s.re).fold(f64::NEG_INFINITY, f64::max),
            Some(_) => eig.iter().map(|z| z.norm()).fold(0.0, f64::max),
        })
    }

    /// The steady-state gain `G(0)` (continuous) or `G(1)` (discrete), a `p × m` matrix.
    pub fn dc_gain(&self) -> Result<Mat<f64>> {
        let n = self.order();
        if n == 0 {
            return Ok(self.d().clone());
        }
        // M = −A (continuous) or I − A (discrete); G = D + C M⁻¹ B.
        let m = match self.dt() {
            None => -self.a(),
            Some(_) => Mat::<f64>::identity(n, n) - self.a(),
        };
        let lu = m.partial_piv_lu();
        let x = lu.solve(self.b());
        let rcond = reciprocal_condition_estimate(&m, &x, self.b());
        if !rcond.is_finite() || rcond < 1e-14 {
            return Err(Error::Numerical(
                "the DC gain does not exist: the model has a pole at s = 0 (z = 1), an integrator".into(),
            ));
        }
        Ok(self.d() + self.c() * &x)
    }
}

/// A cheap sanity measure for a solve `M X = B`: ‖B‖ / (‖M‖‖X‖). Tiny when `M` is (near) singular.
fn reciprocal_condition_estimate(m: &Mat<f64>, x: &Mat<f64>, b: &Mat<f64>) -> f64 {
    let nb = b.norm_max();
    let nm = m.norm_max();
    let nx = x.norm_max();
    if nb == 0.0 {
        return if nx.is_finite() { 1.0 } else { 0.0 };
    }
    nb / (nm * nx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::statespace::mat;

    fn second_order(wn: f64, zeta: f64) -> StateSpace {
        StateSpace::continuous(
            mat(&[&[0.0, 1.0], &[-wn * wn, -2.0 * zeta * wn]]),
            mat(&[&[0.0], &[1.0]]),
            mat(&[&[1.0, 0.0]]),
            mat(&[&[0.0]]),
        )
        .unwrap()
    }

    #[test]
    fn continuous_pole_characteristics() {
        let wn = 2.0 * PI * 133.0;
        let sys = second_order(wn, 0.2);
        let poles = sys.poles().unwrap();
        assert_eq!(poles.len(), 2);
        for p in &poles {
            assert!((p.natural_frequency_hz.unwrap() - 133.0).abs() < 1e-9);
            assert!((p.damping_ratio.unwrap() - 0.2).abs() < 1e-12);
        }
        assert!(poles[0].value.im < 0.0);
        assert!(sys.is_stable().unwrap());
        // 1/(s² + 2ζω s + ω²) at s = 0 is 1/ω².
        assert!((sys.dc_gain().unwrap()[(0, 0)] - 1.0 / (wn * wn)).abs() < 1e-18);
    }

    #[test]
    fn discrete_pole_maps_back_through_the_logarithm() {
        // z = exp(s dt) for s = −ζω ± jω√(1−ζ²)
        let (wn, zeta, dt) = (2.0 * PI * 50.0, 0.1, 1e-3);
        let s = c64::new(-zeta * wn, wn * (1.0 - zeta * zeta).sqrt());
        let z = s.scale(dt).exp();
        let a = mat(&[&[2.0 * z.re, -z.norm_sqr()], &[1.0, 0.0]]);
        let sys =
            StateSpace::discrete(a, mat(&[&[1.0], &[0.0]]), mat(&[&[0.0, 1.0]]), mat(&[&[0.0]]), dt).unwrap();
        for p in sys.poles().unwrap() {
            assert!((p.natural_frequency_hz.unwrap() - 50.0).abs() < 1e-9);
            assert!((p.damping_ratio.unwrap() - zeta).abs() < 1e-12);
        }
        // DC gain of z⁻²/(1 − 2Re z z⁻¹ + |z|² z⁻²) at z = 1.
        let g = sys.dc_gain().unwrap()[(0, 0)];
        assert!((g - 1.0 / (1.0 - 2.0 * z.re + z.norm_sqr())).abs() < 1e-12);
    }

    #[test]
    fn a_pole_at_the_origin_has_no_frequency_and_an_integrator_has_no_dc_gain() {
        let sys = StateSpace::discrete(mat(&[&[0.0]]), mat(&[&[1.0]]), mat(&[&[1.0]]), mat(&[&[0.0]]), 0.1)
            .unwrap();
        assert_eq!(sys.poles().unwrap()[0].natural_frequency_hz, None);
        let integ = StateSpace::discrete(mat(&[&[1.0]]), mat(&[&[1.0]]), mat(&[&[1.0]]), mat(&[&[0.0]]), 0.1)
            .unwrap();
        assert!(integ.dc_gain().unwrap_err().to_string().contains("integrator"));
        assert!(!integ.is_stable().unwrap());
    }

    #[test]
    fn large_models_take_their_eigenvalues_from_the_kept_hessenberg_form() {
        use crate::schur::tests::{eigen_mismatch, random_matrix};
        use rand::SeedableRng;
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for n in [crate::schur::BLOCKED_HESSENBERG_MIN - 1, crate::schur::BLOCKED_HESSENBERG_MIN, 300] {
            let a = random_matrix(&mut rng, n, n);
            let sys = StateSpace::discrete(
                faer::Scale(0.5 / (n as f64).sqrt()) * &a,
                random_matrix(&mut rng, n, 2),
                random_matrix(&mut rng, 3, n),
                Mat::zeros(3, 2),
                0.01,
            )
            .unwrap();
            let ours = sys.eigenvalues().unwrap();
            let faer_eig = eigenvalues(sys.a().as_ref()).unwrap();
            assert_eq!(ours.len(), n);
            let mismatch = eigen_mismatch(&ours, &faer_eig);
            assert!(mismatch < 1e-12, "n = {n}: eigenvalues differ from faer's by {mismatch:e}");
            // The frequency response then reuses the form instead of reducing A again.
            assert_eq!(sys.hessenberg_cache().get().is_some(), n >= crate::schur::BLOCKED_HESSENBERG_MIN);
        }
    }
}
