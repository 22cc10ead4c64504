//! Conversions between continuous and discrete time: [`StateSpace::c2d`] and [`StateSpace::d2c`].
//!
//! # Zero-order hold (ZOH)
//!
//! If the input is held constant over each sample interval, `u(t) = u[k]` for `kT ≤ t < (k+1)T`, the
//! continuous model `ẋ = A x + B u` is sampled *exactly* by
//!
//! ```text
//! A_d = e^{AT},   B_d = ∫₀ᵀ e^{Aτ} dτ · B,   C_d = C,   D_d = D.
//! ```
//!
//! Both blocks come from one matrix exponential of an augmented matrix (Van Loan's trick):
//!
//! ```text
//! exp( [A  B] T )  =  [A_d  B_d]
//!      [0  0]         [0    I  ]
//! ```
//!
//! because the augmented system is `ẋ = Ax + Bu, u̇ = 0`. The inverse, ZOH `d2c`, is the principal
//! matrix logarithm of the right-hand side divided by `T`. It exists (as a real model) only when no
//! discrete pole lies at `z = 0` or on the negative real axis: such a pole is not `e^{sT}` for any
//! real-model `s` with `|Im s| < π/T` — it oscillates at exactly the Nyquist frequency or is infinitely
//! fast. For those models use the Tustin transform instead.
//!
//! # Tustin (bilinear) transform, optionally prewarped
//!
//! Tustin replaces `s` by `α (z − 1)/(z + 1)` with `α = 2/T`, the trapezoidal rule for integration.
//! It maps the imaginary axis onto the unit circle, so stability is preserved, but compresses
//! frequency: the discrete response at `ω` equals the continuous one at `α tan(ωT/2)`. Prewarping at
//! `ω_p = 2π f_p` chooses `α = ω_p / tan(ω_p T/2)` so that the two agree exactly at `f_p`. In state
//! space (a balanced form whose inverse is the same formula read backwards):
//!
//! ```text
//! c2d:  A_d = (αI − A)⁻¹(αI + A)     B_d = √(2α) (αI − A)⁻¹ B
//!       C_d = √(2α) C (αI − A)⁻¹     D_d = D + C (αI − A)⁻¹ B
//! d2c:  A = α (A_d + I)⁻¹(A_d − I)   B = √(2α) (A_d + I)⁻¹ B_d
//!       C = √(2α) C_d (A_d + I)⁻¹    D = D_d − C_d (A_d + I)⁻¹ B_d
//! ```
//!
//! `c2d` fails when `α` is an eigenvalue of `A`, `d2c` when `z = −1` is a pole.

use crate::error::{Error, Result};
use crate::matfun::{expm, logm};
use crate::poles::eigenvalues;
use crate::statespace::StateSpace;
use faer::Mat;
use faer::linalg::solvers::Solve;
use std::f64::consts::PI;

/// How to convert between continuous and discrete time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Discretization {
    /// Zero-order hold: exact for piecewise-constant inputs.
    Zoh,
    /// The bilinear (trapezoidal) transform, prewarped to be exact at `prewarp_hz` when given.
    Tustin {
        /// The frequency (Hz, below Nyquist) at which discrete and continuous responses agree.
        prewarp_hz: Option<f64>,
    },
}

/// The Tustin scale `α`: `2/T`, or `ω_p / tan(ω_p T/2)` when prewarped at `ω_p = 2π f_p`.
fn tustin_alpha(dt: f64, prewarp_hz: Option<f64>) -> Result<f64> {
    match prewarp_hz {
        None => Ok(2.0 / dt),
        Some(f) => {
            let nyquist = 0.5 / dt;
            if !(f.is_finite() && f > 0.0 && f < nyquist) {
                return Err(Error::InvalidArgument(format!(
                    "the Tustin prewarp frequency must lie in (0, {nyquist}) Hz (below Nyquist), got {f}"
                )));
            }
            let w = 2.0 * PI * f;
            Ok(w / (w * dt / 2.0).tan())
        }
    }
}

fn check_solution(x: &Mat<f64>, what: &str) -> Result<()> {
    if (0..x.ncols()).all(|j| (0..x.nrows()).all(|i| x[(i, j)].is_finite())) {
        Ok(())
    } else {
        Err(Error::Numerical(what.to_string()))
    }
}

/// Solves `M X = R` and rejects a (numerically) singular `M` with the message `what`.
fn solve_checked(m: &Mat<f64>, r: &Mat<f64>, what: &str) -> Result<Mat<f64>> {
    let x = m.partial_piv_lu().solve(r);
    check_solution(&x, what)?;
    // ‖M X − R‖ must be small relative to ‖M‖‖X‖; a singular M leaves a large residual or huge X.
    let scale = m.norm_max() * x.norm_max() + r.norm_max();
    let residual = (m * &x - r).norm_max();
    if residual > 1e-8 * scale || x.norm_max() > 1e14 * (r.norm_max() / m.norm_max().max(1e-300)).max(1.0) {
        return Err(Error::Numerical(what.to_string()));
    }
    Ok(x)
}

impl StateSpace {
    /// The discrete-time equivalent with sample time `dt` seconds (see the module docs).
    pub fn c2d(&self, dt: f64, method: Discretization) -> Result<StateSpace> {
        if self.is_discrete() {
            return Err(Error::WrongTimeDomain(
                "c2d needs a continuous-time model; this model is already discrete".into(),
            ));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::InvalidSampleTime(dt));
        }
        let (n, m) = (self.order(), self.n_inputs());
        match method {
            Discretization::Zoh => {
                let mut aug = Mat::<f64>::zeros(n + m, n + m);
                for j in 0..n {
                    for i in 0..n {
                        aug[(i, j)] = self.a()[(i, j)] * dt;
                    }
                }
                for j in 0..m {
                    for i in 0..n {
                        aug[(i, n + j)] = self.b()[(i, j)] * dt;
                    }
                }
                let e = expm(aug.as_ref())?;
                let ad = Mat::from_fn(n, n, |i, j| e[(i, j)]);
                let bd = Mat::from_fn(n, m, |i, j| e[(i, n + j)]);
                StateSpace::discrete(ad, bd, self.c().clone(), self.d().clone(), dt)
            }
            Discretization::Tustin { prewarp_hz } => {
                let alpha = tustin_alpha(dt, prewarp_hz)?;
                let eye = Mat::<f64>::identity(n, n);
                let minus = &eye * alpha - self.a();
                let plus = &eye * alpha + self.a();
                let msg = "Tustin c2d: αI − A is singular (a pole at s = α = 2/dt); choose another dt";
                let ad = solve_checked(&minus, &plus, msg)?;
                let minus_inv_b = solve_checked(&minus, self.b(), msg)?;
                // C (αI − A)⁻¹ = ((αI − A)ᵀ⁻¹ Cᵀ)ᵀ
                let ct = self.c().transpose().to_owned();
                let c_minus_inv =
                    solve_checked(&minus.transpose().to_owned(), &ct, msg)?.transpose().to_owned();
                let root = (2.0 * alpha).sqrt();
                let bd = &minus_inv_b * root;
                let cd = &c_minus_inv * root;
                let dd = self.d() + self.c() * &minus_inv_b;
                StateSpace::discrete(ad, bd, cd, dd, dt)
            }
        }
    }

    /// The continuous-time equivalent of a discrete model (see the module docs).
    pub fn d2c(&self, method: Discretization) -> Result<StateSpace> {
        let Some(dt) = self.dt() else {
            return Err(Error::WrongTimeDomain(
                "d2c needs a discrete-time model; this model is already continuous".into(),
            ));
        };
        let (n, m) = (self.order(), self.n_inputs());
        match method {
            Discretization::Zoh => {
                let scale = self.a().norm_max().max(1.0);
                for z in eigenvalues(self.a().as_ref())? {
                    if z.norm() <= 1e-13 * scale || (z.re < 0.0 && z.im.abs() <= 1e-13 * z.norm()) {
                        return Err(Error::Numerical(format!(
                            "the discrete pole z = {:.6e}{:+.6e}j (at zero or on the negative real axis) \
                             has no real ZOH equivalent; use --method tustin",
                            z.re, z.im
                        )));
                    }
                }
                let mut aug = Mat::<f64>::zeros(n + m, n + m);
                for j in 0..n {
                    for i in 0..n {
                        aug[(i, j)] = self.a()[(i, j)];
                    }
                }
                for j in 0..m {
                    for i in 0..n {
                        aug[(i, n + j)] = self.b()[(i, j)];
                    }
                    aug[(n + j, n + j)] = 1.0;
                }
                let l = logm(aug.as_ref()).map_err(|e| {
                    Error::Numerical(format!(
                        "ZOH d2c failed ({e}); the model has no real ZOH equivalent; use --method tustin"
                    ))
                })?;
                let a = Mat::from_fn(n, n, |i, j| l[(i, j)] / dt);
                let b = Mat::from_fn(n, m, |i, j| l[(i, n + j)] / dt);
                StateSpace::continuous(a, b, self.c().clone(), self.d().clone())
            }
            Discretization::Tustin { prewarp_hz } => {
                let alpha = tustin_alpha(dt, prewarp_hz)?;
                let eye = Mat::<f64>::identity(n, n);
                let plus = self.a() + &eye;
                let minus = self.a() - &eye;
                let msg = "Tustin d2c: A + I is singular (a discrete pole at z = −1, the Nyquist frequency)";
                let a = solve_checked(&plus, &minus, msg)? * alpha;
                let plus_inv_b = solve_checked(&plus, self.b(), msg)?;
                let ct = self.c().transpose().to_owned();
                let c_plus_inv =
                    solve_checked(&plus.transpose().to_owned(), &ct, msg)?.transpose().to_owned();
                let root = (2.0 * alpha).sqrt();
                let b = &plus_inv_b * root;
                let c = &c_plus_inv * root;
                let d = self.d() - self.c() * &plus_inv_b;
                StateSpace::continuous(a, b, c, d)
            }
        }
    }
}

/// Random stable models for tests elsewhere in the crate: real-block-diagonal poles under an
/// orthogonal change of basis. Deterministic in the seed.
#[cfg(test)]
pub(crate) mod test_models {
    use crate::statespace::StateSpace;
    use faer::Mat;

    /// SplitMix64: a tiny deterministic generator, enough for test matrices.
    pub struct SplitMix(pub u64);
    impl SplitMix {
        pub fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        /// Uniform in `[lo, hi)`.
        pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    /// An orthogonal `n × n` matrix by Gram–Schmidt (twice) on a random matrix.
    pub fn orthogonal(n: usize, rng: &mut SplitMix) -> Mat<f64> {
        let mut q = Mat::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
        for j in 0..n {
            for _ in 0..2 {
                for k in 0..j {
                    let dot: f64 = (0..n).map(|i| q[(i, j)] * q[(i, k)]).sum();
                    for i in 0..n {
                        q[(i, j)] -= dot * q[(i, k)];
                    }
                }
            }
            let norm: f64 = (0..n).map(|i| q[(i, j)] * q[(i, j)]).sum::<f64>().sqrt();
            for i in 0..n {
                q[(i, j)] /= norm;
            }
        }
        q
    }

    /// A continuous model with poles `s` such that `−re_max ≤ Re s·dt ≤ −re_min` and
    /// `|Im s|·dt ≤ im_max` (pairs), `m` inputs and `p` outputs.
    #[allow(clippy::too_many_arguments)]
    pub fn random_stable(
        n: usize,
        m: usize,
        p: usize,
        dt: f64,
        re: (f64, f64),
        im_max: f64,
        seed: u64,
    ) -> StateSpace {
        let mut rng = SplitMix(seed);
        let mut a = Mat::<f64>::zeros(n, n);
        let mut k = 0;
        while k < n {
            let sigma = -rng.uniform(re.0, re.1) / dt;
            if k + 1 < n && rng.uniform(0.0, 1.0) < 0.7 {
                let omega = rng.uniform(0.05, 1.0) * im_max / dt;
                a[(k, k)] = sigma;
                a[(k + 1, k + 1)] = sigma;
                a[(k, k + 1)] = omega;
                a[(k + 1, k)] = -omega;
                k += 2;
            } else {
                a[(k, k)] = sigma;
                k += 1;
            }
        }
        let q = orthogonal(n, &mut rng);
        let a = &q * &a * q.transpose();
        let b = Mat::from_fn(n, m, |_, _| rng.uniform(-1.0, 1.0) / dt.sqrt());
        let c = Mat::from_fn(p, n, |_, _| rng.uniform(-1.0, 1.0));
        let d = Mat::from_fn(p, m, |_, _| rng.uniform(-1.0, 1.0));
        StateSpace::continuous(a, b, c, d).unwrap()
    }
}

#[cfg(test)]
mod tests {
    use super::test_models::random_stable;
    use super::*;
    use crate::statespace::mat;
    use faer::c64;
    use proptest::prelude::*;

    fn rel_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
        let scale = a.norm_max().max(b.norm_max());
        if scale == 0.0 { 0.0 } else { (a - b).norm_max() / scale }
    }

    #[test]
    fn zoh_of_a_mass_spring_damper_matches_the_closed_form() {
        // m ẍ + b ẋ + k x = u, state (x, ẋ), underdamped.
        let (mass, damp, stiff, t) = (2.0e-3, 0.15, 800.0, 1e-3);
        let sys = StateSpace::continuous(
            mat(&[&[0.0, 1.0], &[-stiff / mass, -damp / mass]]),
            mat(&[&[0.0], &[1.0 / mass]]),
            mat(&[&[1.0, 0.0]]),
            mat(&[&[0.0]]),
        )
        .unwrap();
        let sd = sys.c2d(t, Discretization::Zoh).unwrap();
        let sigma = damp / (2.0 * mass);
        let wn2 = stiff / mass;
        let wd = (wn2 - sigma * sigma).sqrt();
        let (e, cs, sn) = ((-sigma * t).exp(), (wd * t).cos(), (wd * t).sin());
        let ead = mat(&[
            &[e * (cs + sigma / wd * sn), e * sn / wd],
            &[-e * wn2 / wd * sn, e * (cs - sigma / wd * sn)],
        ]);
        assert!(rel_diff(sd.a(), &ead) < 1e-14, "A_d {:?} vs {:?}", sd.a(), ead);
        // B_d = A⁻¹ (e^{AT} − I) B with A⁻¹ = [[−b/k, −m/k], [1, 0]].
        let a_inv = mat(&[&[-damp / stiff, -mass / stiff], &[1.0, 0.0]]);
        let bd = &a_inv * (&ead - Mat::<f64>::identity(2, 2)) * sys.b();
        assert!(rel_diff(sd.b(), &bd) < 1e-12, "B_d {:?} vs {:?}", sd.b(), bd);
        assert_eq!(sd.dt(), Some(t));
        assert_eq!(sd.c(), sys.c());
        // and back
        let back = sd.d2c(Discretization::Zoh).unwrap();
        assert!(rel_diff(back.a(), sys.a()) < 1e-11 && rel_diff(back.b(), sys.b()) < 1e-11);
    }

    fn siso_value(sys: &StateSpace, z: c64) -> c64 {
        // first order only: D + C B / (z − A)
        sys.d()[(0, 0)] + c64::new(sys.c()[(0, 0)] * sys.b()[(0, 0)], 0.0) / (z - sys.a()[(0, 0)])
    }

    #[test]
    fn tustin_of_a_first_order_lag_by_hand() {
        // G(s) = 10/(s + 10), T = 0.01, α = 200: H(z) = 10(z + 1)/(210 z − 190).
        let sys = StateSpace::continuous(mat(&[&[-10.0]]), mat(&[&[10.0]]), mat(&[&[1.0]]), mat(&[&[0.0]]))
            .unwrap();
        let sd = sys.c2d(0.01, Discretization::Tustin { prewarp_hz: None }).unwrap();
        assert!((sd.a()[(0, 0)] - 19.0 / 21.0).abs() < 1e-15);
        assert!((sd.d()[(0, 0)] - 1.0 / 21.0).abs() < 1e-15);
        assert!((sd.c()[(0, 0)] * sd.b()[(0, 0)] - 4000.0 / 44100.0).abs() < 1e-15);
        for z in [c64::new(1.0, 0.0), c64::new(0.3, 0.8), c64::new(-0.5, 0.1)] {
            let expect = (z + 1.0) * 10.0 / (z * 210.0 - 190.0);
            assert!((siso_value(&sd, z) - expect).norm() < 1e-14);
        }
        let back = sd.d2c(Discretization::Tustin { prewarp_hz: None }).unwrap();
        assert!(rel_diff(back.a(), sys.a()) < 1e-14 && rel_diff(back.d(), sys.d()) < 1e-14);
        assert!((back.b()[(0, 0)] * back.c()[(0, 0)] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn prewarped_tustin_is_exact_at_the_prewarp_frequency() {
        let (a, t, fp) = (2.0 * PI * 100.0, 1e-3, 180.0);
        let sys =
            StateSpace::continuous(mat(&[&[-a]]), mat(&[&[a]]), mat(&[&[1.0]]), mat(&[&[0.0]])).unwrap();
        let w = 2.0 * PI * fp;
        let gc = c64::new(a, 0.0) / (c64::new(0.0, w) + a);
        let z = c64::new(0.0, w * t).exp();
        let warped = sys.c2d(t, Discretization::Tustin { prewarp_hz: Some(fp) }).unwrap();
        assert!((siso_value(&warped, z) - gc).norm() < 1e-13);
        let plain = sys.c2d(t, Discretization::Tustin { prewarp_hz: None }).unwrap();
        assert!((siso_value(&plain, z) - gc).norm() > 1e-3, "plain Tustin should be off at 180 Hz");
        assert!(sys.c2d(t, Discretization::Tustin { prewarp_hz: Some(600.0) }).is_err());
    }

    #[test]
    fn wrong_domain_and_poles_without_zoh_equivalent() {
        let sys =
            StateSpace::continuous(mat(&[&[-1.0]]), mat(&[&[1.0]]), mat(&[&[1.0]]), mat(&[&[0.0]])).unwrap();
        assert!(matches!(sys.d2c(Discretization::Zoh), Err(Error::WrongTimeDomain(_))));
        let sd = sys.c2d(0.1, Discretization::Zoh).unwrap();
        assert!(matches!(sd.c2d(0.1, Discretization::Zoh), Err(Error::WrongTimeDomain(_))));
        assert_eq!(sys.c2d(0.0, Discretization::Zoh).unwrap_err(), Error::InvalidSampleTime(0.0));
        for pole in [-0.5, 0.0] {
            let neg =
                StateSpace::discrete(mat(&[&[pole]]), mat(&[&[1.0]]), mat(&[&[1.0]]), mat(&[&[0.0]]), 0.1)
                    .unwrap();
            let err = neg.d2c(Discretization::Zoh).unwrap_err().to_string();
            assert!(err.contains("no real ZOH equivalent") && err.contains("--method tustin"), "{err}");
        }
        let neg = StateSpace::discrete(mat(&[&[-0.5]]), mat(&[&[1.0]]), mat(&[&[1.0]]), mat(&[&[0.0]]), 0.1)
            .unwrap();
        assert!(neg.d2c(Discretization::Tustin { prewarp_hz: None }).is_ok());
        let nyq = StateSpace::discrete(mat(&[&[-1.0]]), mat(&[&[1.0]]), mat(&[&[1.0]]), mat(&[&[0.0]]), 0.1)
            .unwrap();
        assert!(nyq.d2c(Discretization::Tustin { prewarp_hz: None }).is_err());
    }

    fn round_trip_error(sys: &StateSpace, dt: f64, method: Discretization) -> f64 {
        let back = sys.c2d(dt, method).unwrap().d2c(method).unwrap();
        [
            rel_diff(back.a(), sys.a()),
            rel_diff(back.b(), sys.b()),
            rel_diff(back.c(), sys.c()),
            rel_diff(back.d(), sys.d()),
        ]
        .into_iter()
        .fold(0.0, f64::max)
    }

    #[test]
    fn round_trip_at_the_order_of_the_identified_model() {
        let dt = 1e-4;
        let sys = random_stable(48, 1, 1, dt, (0.002, 0.5), 1.3, 48);
        for method in [Discretization::Zoh, Discretization::Tustin { prewarp_hz: Some(1000.0) }] {
            let err = round_trip_error(&sys, dt, method);
            assert!(err < 1e-10, "{method:?}: {err:e}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(40))]
        #[test]
        fn d2c_inverts_c2d(n in 1usize..9, m in 1usize..3, p in 1usize..3, seed in any::<u64>(),
                           prewarp in prop::option::of(1.0f64..400.0)) {
            let dt = 1e-3;
            let sys = random_stable(n, m, p, dt, (0.01, 1.5), 1.4, seed);
            let zoh = round_trip_error(&sys, dt, Discretization::Zoh);
            prop_assert!(zoh < 1e-10, "ZOH round trip error {zoh:e}");
            let tustin = round_trip_error(&sys, dt, Discretization::Tustin { prewarp_hz: prewarp });
            prop_assert!(tustin < 1e-10, "Tustin round trip error {tustin:e}");
        }
    }
}
