//! Transmission linearity (paper §III-B, Fig. 11): the fourbar's curve `φ(x)` against the lever
//! `φ = T x`, and a numerical optimisation of the geometry for linearity.
//!
//! ## The cost
//!
//! The paper minimises "the square of the difference between the derivative dφ/dx and the ideal
//! linear transmission ratio T". Over the actuator stroke `x ∈ [−X, X]` (`X = 250 µm`) that is
//!
//! ```text
//! J(L1, L2, L3, L4) = ∫_{−X}^{X} (dφ/dx(x) − T*)² dx        (units rad²/m)
//! ```
//!
//! evaluated here with composite Simpson's rule on the analytic `dφ/dx`. The target `T*` must be
//! **fixed**: were it the candidate's own `1/L3`, scaling every link up by `s` would scale the
//! cost by `1/s` and the optimiser would run to the largest links (and the smallest stroke). We fix
//! `T*` at the nominal geometry's lever ratio, `1/(300 µm) = 3333 rad/m`, so that the optimised
//! fourbar keeps the stroke of the original one. A size-free measure of linearity is the RMS
//! relative slope error `√(J/2X)/T*`.
//!
//! ## What the optimum looks like
//!
//! Eq. 2–5 involve `L2` and `L4` only through `L2 − L4` (and `L_y = L1 + L2 − L4`), so the cost is
//! flat along `L2 = L4 + const`: the optimum is a line, and only `L1`, `L3`, `L2 − L4` are
//! determined. From the nominal geometry with `T* = 3333 rad/m` Nelder–Mead finds
//! `L1 = 312.4 µm`, `L2 − L4 = −98.2 µm`, `L3 = 304.7 µm` (cost 11.2 rad²/m against the nominal's
//! 22.2, RMS slope error 4.5 % against 6.3 %): the paper's `L1 = 312 µm` and `L2 − L4 = −98 µm`
//! exactly, with `L3` set by the target. The paper's optimum (`L3 = 291 µm`, `1/L3 = 3436 rad/m`)
//! costs 24.5 under `T* = 3333` — worse than the nominal, because its slope sits above that
//! target — but 15.4 under its own ratio `T* = 3436` (the nominal: 22.2 under its own), and from
//! it the optimiser with `T* = 3436` moves only to `L1 = 312.7`, `L3 = 296.1`, `L2 − L4 = −98.2 µm`
//! (cost 13.4). The paper's target was therefore most likely close to its own `1/L3`; the
//! remaining few µm of `L3` are within what a different quadrature, stopping rule or target
//! would change.
//!
//! ## Constraints and the optimiser
//!
//! argmin's Nelder–Mead is unconstrained, so bounds are imposed by a transform: each link is
//! `L = L_min + (L_max − L_min)·σ(u)`, `σ(u) = 1/(1 + e^{−u})`, with `u` free. The default box is
//! 100 µm … 1000 µm per link (fabricable carbon-fibre links of the HMF's laminate process). The
//! fourbar must assemble over the whole stroke with margin: every quadrature point must satisfy
//! `|cos θ| ≤ 1 − 10⁻⁶`; a geometry that does not (or whose slope is NaN) gets the penalty cost
//! `1e6·(1 + violation)`, which Nelder–Mead treats as a very bad vertex.

use crate::error::{Error, Result};
use crate::fourbar::Fourbar;
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;

/// Samples of the fourbar's curve `(x, φ(x), x/L3)` from `x_from` to `x_to` (m) every `step` (m).
pub fn transmission_curve(
    fourbar: &Fourbar,
    x_from: f64,
    x_to: f64,
    step: f64,
) -> Result<Vec<(f64, f64, f64)>> {
    if !(x_from.is_finite() && x_to.is_finite() && x_to >= x_from) {
        return Err(Error::InvalidArgument(format!("need x_from ≤ x_to, got {x_from} .. {x_to}")));
    }
    if !(step.is_finite() && step > 0.0) {
        return Err(Error::InvalidArgument(format!("step must be positive, got {step}")));
    }
    let n = ((x_to - x_from) / step + 1e-9).floor() as usize;
    if n > 10_000_000 {
        return Err(Error::InvalidArgument(format!("{n} samples are too many; use a larger step")));
    }
    let t = fourbar.linear_ratio();
    (0..=n)
        .map(|i| {
            let x = x_from + i as f64 * step;
            Ok((x, fourbar.try_phi(x)?, t * x))
        })
        .collect()
}

/// Settings of the linearity optimisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransmissionProblem {
    /// Half-stroke `X` of the actuator (m); the cost integrates over `[−X, X]`.
    pub half_stroke: f64,
    /// Target ratio `T*` (rad/m).
    pub target_ratio: f64,
    /// Smallest admissible link length (m).
    pub min_link: f64,
    /// Largest admissible link length (m).
    pub max_link: f64,
    /// Number of Simpson intervals (even).
    pub intervals: usize,
    /// Nelder–Mead iteration limit.
    pub max_iters: u64,
}

impl Default for TransmissionProblem {
    /// ±250 µm, `T* = 1/(300 µm)`, links 100–1000 µm, 200 intervals, 4000 iterations.
    fn default() -> Self {
        Self {
            half_stroke: 250e-6,
            target_ratio: Fourbar::nominal().linear_ratio(),
            min_link: 100e-6,
            max_link: 1000e-6,
            intervals: 200,
            max_iters: 4000,
        }
    }
}

/// `J = ∫_{−X}^{X} (dφ/dx − T*)² dx` (rad²/m) by composite Simpson; `None` if the fourbar does not
/// assemble (with margin) somewhere on the stroke.
pub fn linearity_cost(
    fourbar: &Fourbar,
    half_stroke: f64,
    target_ratio: f64,
    intervals: usize,
) -> Option<f64> {
    let n = intervals.max(2).next_multiple_of(2);
    let h = 2.0 * half_stroke / n as f64;
    let mut sum = 0.0;
    for i in 0..=n {
        let x = -half_stroke + i as f64 * h;
        if assembly_violation(fourbar, x) > 0.0 {
            return None;
        }
        let e = fourbar.dphi_dx(x) - target_ratio;
        if !e.is_finite() {
            return None;
        }
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += w * e * e;
    }
    Some(sum * h / 3.0)
}

/// RMS relative slope error `√(J/2X)/T*` (dimensionless).
pub fn rms_relative_slope_error(cost: f64, half_stroke: f64, target_ratio: f64) -> f64 {
    (cost / (2.0 * half_stroke)).sqrt() / target_ratio
}

/// How far the closing triangle is from existing at `x`: `max(0, |cos θ| − (1 − 1e-6))`, or 1 for NaN.
fn assembly_violation(fb: &Fourbar, x: f64) -> f64 {
    let y = fb.l_y() - x;
    let c = (y * y + fb.c1()) / (fb.c2() * fb.l3.hypot(y));
    if c.is_finite() { (c.abs() - (1.0 - 1e-6)).max(0.0) } else { 1.0 }
}

struct LinearityCost {
    problem: TransmissionProblem,
}

impl LinearityCost {
    fn fourbar(&self, u: &[f64]) -> Fourbar {
        let (lo, hi) = (self.problem.min_link, self.problem.max_link);
        let l = |v: f64| lo + (hi - lo) / (1.0 + (-v).exp());
        Fourbar { l1: l(u[0]), l2: l(u[1]), l3: l(u[2]), l4: l(u[3]) }
    }

    fn unconstrained(&self, fb: &Fourbar) -> Vec<f64> {
        let (lo, hi) = (self.problem.min_link, self.problem.max_link);
        let u = |l: f64| {
            let s = ((l - lo) / (hi - lo)).clamp(1e-9, 1.0 - 1e-9);
            (s / (1.0 - s)).ln()
        };
        vec![u(fb.l1), u(fb.l2), u(fb.l3), u(fb.l4)]
    }
}

impl CostFunction for LinearityCost {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        let fb = self.fourbar(u);
        let p = &self.problem;
        Ok(match linearity_cost(&fb, p.half_stroke, p.target_ratio, p.intervals) {
            Some(c) => c,
            None => {
                let n = p.intervals.max(2);
                let worst = (0..=n)
                    .map(|i| {
                        assembly_violation(&fb, -p.half_stroke + 2.0 * p.half_stroke * i as f64 / n as f64)
                    })
                    .fold(0.0, f64::max);
                1e6 * (1.0 + worst)
            }
        })
    }
}

/// The outcome of [`optimize_transmission`].
#[derive(Clone, Debug, PartialEq)]
pub struct TransmissionOptimum {
    /// The optimised geometry.
    pub fourbar: Fourbar,
    /// Its cost `J` (rad²/m).
    pub cost: f64,
    /// The starting geometry's cost (rad²/m).
    pub start_cost: f64,
    /// The paper's optimum's cost under the same problem (rad²/m), `None` if it does not assemble.
    pub paper_optimum_cost: Option<f64>,
    /// RMS relative slope error of the optimum.
    pub rms_relative_slope_error: f64,
    /// Nelder–Mead iterations used.
    pub iterations: u64,
}

/// Minimises the linearity cost from `start` with Nelder–Mead (bounds by transform).
pub fn optimize_transmission(start: &Fourbar, problem: TransmissionProblem) -> Result<TransmissionOptimum> {
    let p = problem;
    if !(p.half_stroke > 0.0 && p.target_ratio > 0.0 && p.min_link > 0.0 && p.max_link > p.min_link) {
        return Err(Error::InvalidArgument(format!(
            "transmission problem needs half_stroke > 0, target_ratio > 0, 0 < min_link < max_link, got {p:?}"
        )));
    }
    for l in [start.l1, start.l2, start.l3, start.l4] {
        if !(l > p.min_link && l < p.max_link) {
            return Err(Error::InvalidArgument(format!(
                "start link {l:e} m is outside the box ({:e}, {:e}) m",
                p.min_link, p.max_link
            )));
        }
    }
    let start_cost = linearity_cost(start, p.half_stroke, p.target_ratio, p.intervals).ok_or_else(|| {
        Error::InvalidArgument("the starting fourbar does not assemble over the whole stroke".into())
    })?;
    let problem_fn = LinearityCost { problem: p };
    let u0 = problem_fn.unconstrained(start);
    // initial simplex: the start and one vertex per coordinate, 0.3 apart in u (≈ 7 % of the box)
    let mut simplex = vec![u0.clone()];
    for i in 0..4 {
        let mut v = u0.clone();
        v[i] += 0.3;
        simplex.push(v);
    }
    let solver =
        NelderMead::new(simplex).with_sd_tolerance(1e-14).map_err(|e| Error::Optimizer(e.to_string()))?;
    let res = Executor::new(problem_fn, solver)
        .configure(|s| s.max_iters(p.max_iters))
        .run()
        .map_err(|e| Error::Optimizer(e.to_string()))?;
    let state = res.state();
    let best = state.get_best_param().cloned().ok_or_else(|| Error::Optimizer("no best point".into()))?;
    let iterations = state.get_iter();
    let fb = LinearityCost { problem: p }.fourbar(&best);
    let cost = linearity_cost(&fb, p.half_stroke, p.target_ratio, p.intervals)
        .ok_or_else(|| Error::Optimizer("the optimum does not assemble over the stroke".into()))?;
    Ok(TransmissionOptimum {
        fourbar: fb,
        cost,
        start_cost,
        paper_optimum_cost: linearity_cost(
            &Fourbar::paper_optimum(),
            p.half_stroke,
            p.target_ratio,
            p.intervals,
        ),
        rms_relative_slope_error: rms_relative_slope_error(cost, p.half_stroke, p.target_ratio),
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_matches_the_fourbar_and_the_lever() {
        let fb = Fourbar::nominal();
        let c = transmission_curve(&fb, -250e-6, 250e-6, 5e-6).unwrap();
        assert_eq!(c.len(), 101);
        assert!((c[0].0 + 250e-6).abs() < 1e-15 && (c[100].0 - 250e-6).abs() < 1e-12);
        let mid = c[50];
        assert!(mid.0.abs() < 1e-15 && mid.1.abs() < 1e-12 && mid.2.abs() < 1e-12);
        assert!((c[100].2 - 250e-6 / 300e-6).abs() < 1e-9);
        assert!(transmission_curve(&fb, 1.0, 0.0, 1e-6).is_err());
        assert!(transmission_curve(&fb, -5e-3, 0.0, 1e-4).is_err(), "does not assemble at −5 mm");
    }

    #[test]
    fn simpson_cost_of_a_known_integrand() {
        // For the nominal geometry J > 0; for target = mean slope the cost is smaller than for any
        // other constant target (∫(g − T)² is minimised by T = mean g): check both sides.
        let fb = Fourbar::nominal();
        let x = 250e-6;
        let mean = (fb.phi(x) - fb.phi(-x)) / (2.0 * x);
        let c = |t: f64| linearity_cost(&fb, x, t, 400).unwrap();
        assert!(c(mean) < c(mean * 1.01) && c(mean) < c(mean * 0.99));
        // Simpson converges: 200 vs 800 intervals agree to 1e-6 relative
        let (a, b) =
            (linearity_cost(&fb, x, 3000.0, 200).unwrap(), linearity_cost(&fb, x, 3000.0, 800).unwrap());
        assert!((a - b).abs() / b < 1e-6, "{a} {b}");
    }

    #[test]
    fn optimiser_lowers_the_cost_below_the_nominal_geometry() {
        let opt = optimize_transmission(&Fourbar::nominal(), TransmissionProblem::default()).unwrap();
        assert!(opt.cost < 0.6 * opt.start_cost, "{} vs {}", opt.cost, opt.start_cost);
        let fb = opt.fourbar;
        for l in [fb.l1, fb.l2, fb.l3, fb.l4] {
            assert!((100e-6..=1000e-6).contains(&l));
        }
        // assembles over the stroke
        assert!(transmission_curve(&fb, -250e-6, 250e-6, 1e-6).is_ok());
        // The kinematics depend on L2, L4 only through L2 − L4; the optimum's L1 and L2 − L4 are
        // the paper's (312 µm, 400 − 498 = −98 µm), its L3 follows the target ratio.
        assert!((fb.l1 - 312e-6).abs() < 1.5e-6, "L1 = {}", fb.l1);
        assert!((fb.l2 - fb.l4 + 98e-6).abs() < 1.5e-6, "L2 − L4 = {}", fb.l2 - fb.l4);
        // Under this fixed target the paper's optimum (1/L3 = 3436 rad/m) is worse than the nominal
        // geometry; under its own ratio it is better, and the optimiser barely moves it.
        assert!(opt.paper_optimum_cost.unwrap() > opt.start_cost);
        let paper = Fourbar::paper_optimum();
        let own =
            TransmissionProblem { target_ratio: paper.linear_ratio(), ..TransmissionProblem::default() };
        let nominal_own =
            linearity_cost(&Fourbar::nominal(), 250e-6, Fourbar::nominal().linear_ratio(), 200).unwrap();
        let paper_own = linearity_cost(&paper, 250e-6, paper.linear_ratio(), 200).unwrap();
        assert!(paper_own < nominal_own);
        let from_paper = optimize_transmission(&paper, own).unwrap();
        assert!(from_paper.cost < from_paper.start_cost);
        assert!((from_paper.fourbar.l1 - paper.l1).abs() < 1.5e-6);
        assert!((from_paper.fourbar.l3 - paper.l3).abs() < 6e-6);
    }
}
