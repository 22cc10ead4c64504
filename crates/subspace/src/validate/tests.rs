//! Tests of validation: fits, initial state, residual tests.

use super::correlation::{autocorrelation_test, cross_correlation_test};
use super::*;
use crate::data::{ColumnSpec, LoadOptions, TimeBase, load_experiment};
use lti::mat;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

const DT: f64 = 0.01;

/// A 3-state, 2-input, 2-output model with poles 0.9·e^{±0.3j} and 0.5.
fn test_system() -> StateSpace {
    let (r, w) = (0.9f64, 0.3f64);
    let a = mat(&[&[r * w.cos(), r * w.sin(), 0.0], &[-r * w.sin(), r * w.cos(), 0.0], &[0.0, 0.0, 0.5]]);
    let b = mat(&[&[1.0, 0.0], &[0.5, -0.3], &[0.0, 1.0]]);
    let c = mat(&[&[1.0, 0.0, 1.0], &[0.3, -1.0, 0.2]]);
    let d = mat(&[&[0.0, 0.1], &[0.0, 0.0]]);
    StateSpace::discrete(a, b, c, d, DT).unwrap()
}

fn kalman_gain() -> Mat<f64> {
    mat(&[&[0.3, 0.1], &[-0.2, 0.2], &[0.1, 0.0]])
}

fn gaussian(rng: &mut StdRng, n: usize, m: usize, sd: f64) -> Mat<f64> {
    Mat::from_fn(n, m, |_, _| sd * rng.sample::<f64, _>(StandardNormal))
}

/// Innovation-form data: `x⁺ = A x + B u + K e`, `y = C x + D u + e`, by simulating the system
/// with inputs `[u e]`, `B_e = [B K]`, `D_e = [D I]`.
fn innovation_data(sys: &StateSpace, k: &Mat<f64>, u: &Mat<f64>, e: &Mat<f64>, x0: &[f64]) -> Mat<f64> {
    let (n, m, p) = (sys.order(), sys.n_inputs(), sys.n_outputs());
    let be = Mat::from_fn(n, m + p, |i, j| if j < m { sys.b()[(i, j)] } else { k[(i, j - m)] });
    let de = Mat::from_fn(p, m + p, |i, j| {
        if j < m {
            sys.d()[(i, j)]
        } else if i == j - m {
            1.0
        } else {
            0.0
        }
    });
    let ext = StateSpace::discrete(sys.a().clone(), be, sys.c().clone(), de, DT).unwrap();
    let ue = Mat::from_fn(u.nrows(), m + p, |t, j| if j < m { u[(t, j)] } else { e[(t, j - m)] });
    ext.simulate(ue.as_ref(), Some(x0)).unwrap()
}

fn experiment(u: Mat<f64>, y: Mat<f64>) -> Experiment {
    Experiment { u, y, source: "synthetic".into() }
}

#[test]
fn own_noise_free_data_fit_100_percent_and_recover_x0() {
    let sys = test_system();
    let mut rng = StdRng::seed_from_u64(7);
    let u = gaussian(&mut rng, 2000, 2, 1.0);
    let x0 = [1.0, -2.0, 0.5];
    let y = sys.simulate(u.as_ref(), Some(&x0)).unwrap();
    let exp = experiment(u, y);
    let est = estimate_initial_state(&sys, &exp).unwrap();
    for (a, b) in est.iter().zip(&x0) {
        assert!((a - b).abs() < 1e-9, "{est:?}");
    }
    for model in [lti::Model::new(sys.clone()), {
        let mut m = lti::Model::new(sys.clone());
        m.kalman_gain = Some(kalman_gain());
        m
    }] {
        let report = validate(&model, std::slice::from_ref(&exp)).unwrap();
        let ev = &report.experiments[0];
        assert_eq!(ev.samples, 2000);
        for o in &ev.outputs {
            assert!((o.simulation_fit_percent - 100.0).abs() < 1e-8, "{}", o.simulation_fit_percent);
            if let Some(f) = o.prediction_fit_percent {
                assert!((f - 100.0).abs() < 1e-8, "{f}");
            }
            assert!(o.residual_autocorrelation.negligible_signal);
            assert!(o.residual_tests_pass());
            assert_eq!(o.input_residual_cross_correlation.len(), 2);
            assert_eq!(o.residual_autocorrelation.lags, (1..=25).collect::<Vec<_>>());
            assert_eq!(o.input_residual_cross_correlation[0].lags, (-25..=25).collect::<Vec<_>>());
        }
        assert!(report.residual_tests_pass());
        assert_eq!(report.output_names, vec!["y1", "y2"]);
        assert_eq!(ev.simulated.shape(), (2000, 2));
        assert_eq!(
            ev.residuals,
            if model.kalman_gain.is_some() { ResidualKind::Prediction } else { ResidualKind::Simulation }
        );
        let json = report.summary_json();
        assert_eq!(json["experiments"][0]["outputs"].as_array().unwrap().len(), 2);
    }
}

#[test]
fn innovation_residuals_are_white_and_prediction_beats_simulation() {
    let sys = test_system();
    let k = kalman_gain();
    let mut rng = StdRng::seed_from_u64(11);
    let n = 4000;
    let u = gaussian(&mut rng, n, 2, 1.0);
    let e = gaussian(&mut rng, n, 2, 0.3);
    let y = innovation_data(&sys, &k, &u, &e, &[0.5, 0.0, -1.0]);
    let mut model = lti::Model::new(sys);
    model.kalman_gain = Some(k);
    let report = validate(&model, &[experiment(u, y.clone())]).unwrap();
    let ev = &report.experiments[0];
    let predicted = ev.predicted.as_ref().unwrap();
    for (i, o) in ev.outputs.iter().enumerate() {
        let pf = o.prediction_fit_percent.unwrap();
        assert!(pf > o.simulation_fit_percent + 1.0, "{pf} vs {}", o.simulation_fit_percent);
        assert!(!o.residual_autocorrelation.negligible_signal);
        assert!(o.residual_tests_pass(), "{o:?}");
        // The true predictor's residual is the innovation itself, once the initial transient
        // (x̂0 − x0 decaying through A − KC) has died away.
        let worst = (200..n).map(|t| (y[(t, i)] - predicted[(t, i)] - e[(t, i)]).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-6, "{worst}");
    }
}

/// Output noise only: the true model's simulation residual is the white measurement noise.
#[test]
fn a_wrong_model_scores_less_and_fails_the_residual_tests() {
    let sys = test_system();
    let mut rng = StdRng::seed_from_u64(5);
    let n = 3000;
    let u = gaussian(&mut rng, n, 2, 1.0);
    let v = gaussian(&mut rng, n, 2, 0.05);
    let y = &sys.simulate(u.as_ref(), None).unwrap() + &v;
    let exps = [experiment(u, y)];
    let good = validate(&lti::Model::new(sys.clone()), &exps).unwrap();
    assert!(good.residual_tests_pass(), "{:?}", good.experiments[0].outputs);
    // The oscillatory poles moved from radius 0.9 to 0.8.
    let (r, w) = (0.8f64, 0.3f64);
    let mut a = sys.a().clone();
    a[(0, 0)] = r * w.cos();
    a[(0, 1)] = r * w.sin();
    a[(1, 0)] = -r * w.sin();
    a[(1, 1)] = r * w.cos();
    let wrong = StateSpace::discrete(a, sys.b().clone(), sys.c().clone(), sys.d().clone(), DT).unwrap();
    let bad = validate(&lti::Model::new(wrong), &exps).unwrap();
    for (g, b) in good.experiments[0].outputs.iter().zip(&bad.experiments[0].outputs) {
        assert!(g.simulation_fit_percent > 95.0, "{}", g.simulation_fit_percent);
        assert!(b.simulation_fit_percent < g.simulation_fit_percent - 10.0, "{}", b.simulation_fit_percent);
        assert!(!b.residual_tests_pass());
        assert!(b.residual_autocorrelation.outside > 10);
    }
    assert!(bad.worst_simulation_fit_percent() < good.worst_simulation_fit_percent());
}

#[test]
fn white_noise_falls_outside_the_band_about_one_percent_of_lags() {
    let mut rng = StdRng::seed_from_u64(3);
    let (series, n) = (400, 1000);
    let (mut outside, mut lags) = (0, 0);
    let (mut xoutside, mut xlags) = (0, 0);
    for _ in 0..series {
        let e: Vec<f64> = (0..n).map(|_| rng.sample(StandardNormal)).collect();
        let u: Vec<f64> = (0..n).map(|_| rng.sample(StandardNormal)).collect();
        let t = autocorrelation_test(&e, MAX_LAG, 1.0);
        assert!((t.band - 2.576 / (n as f64).sqrt()).abs() < 1e-15);
        outside += t.outside;
        lags += t.lags.len();
        let x = cross_correlation_test(&u, &e, MAX_LAG, 1.0);
        xoutside += x.outside;
        xlags += x.lags.len();
    }
    let frac = outside as f64 / lags as f64;
    let xfrac = xoutside as f64 / xlags as f64;
    // 10 000 and 20 400 lags: the binomial standard deviation of the fraction is 0.1 % and 0.07 %.
    assert!((0.006..0.014).contains(&frac), "autocorrelation: {frac}");
    assert!((0.006..0.014).contains(&xfrac), "cross-correlation: {xfrac}");
}

#[test]
fn initial_state_matches_a_dense_least_squares_solve() {
    // Noisy data, so the least-squares solution is not the true x0: compare with Γ formed in full.
    let sys = test_system();
    let mut rng = StdRng::seed_from_u64(21);
    let n = 300;
    let u = gaussian(&mut rng, n, 2, 1.0);
    let y = &sys.simulate(u.as_ref(), Some(&[2.0, 1.0, -1.0])).unwrap() + &gaussian(&mut rng, n, 2, 0.5);
    let est = estimate_initial_state(&sys, &experiment(u.clone(), y.clone())).unwrap();
    let r = &y - &sys.simulate(u.as_ref(), None).unwrap();
    let p = 2;
    let mut gamma = Mat::<f64>::zeros(n * p, 3);
    let mut rhs = Mat::<f64>::zeros(n * p, 1);
    let mut power = sys.c().clone();
    for t in 0..n {
        for i in 0..p {
            for j in 0..3 {
                gamma[(t * p + i, j)] = power[(i, j)];
            }
            rhs[(t * p + i, 0)] = r[(t, i)];
        }
        power = &power * sys.a();
    }
    // Normal equations in full (well conditioned here): Γᵀ Γ x = Γᵀ r.
    use faer::linalg::solvers::Solve;
    let x = (gamma.transpose() * &gamma).partial_piv_lu().solve(gamma.transpose() * &rhs);
    for j in 0..3 {
        assert!((est[j] - x[(j, 0)]).abs() < 1e-10, "{est:?} vs {x:?}");
    }
}

#[test]
fn initial_state_over_a_long_record_with_a_marginally_stable_mode() {
    // An integrator (pole at 1) never decays: all 50 000 rows count; the stable mode's rows are cut.
    let a = mat(&[&[1.0, 0.0], &[0.0, 0.3]]);
    let sys =
        StateSpace::discrete(a, mat(&[&[0.01], &[1.0]]), mat(&[&[1.0, 1.0]]), mat(&[&[0.0]]), DT).unwrap();
    let mut rng = StdRng::seed_from_u64(2);
    let u = gaussian(&mut rng, 50_000, 1, 1.0);
    let y = sys.simulate(u.as_ref(), Some(&[-3.0, 4.0])).unwrap();
    let est = estimate_initial_state(&sys, &experiment(u, y)).unwrap();
    assert!((est[0] + 3.0).abs() < 1e-8 && (est[1] - 4.0).abs() < 1e-8, "{est:?}");
}

#[test]
fn unobservable_state_gets_the_minimum_norm_estimate() {
    // The second state never reaches the output: its x0 is undetermined and set to 0.
    let a = mat(&[&[0.8, 0.0], &[0.0, 0.5]]);
    let sys =
        StateSpace::discrete(a, mat(&[&[1.0], &[1.0]]), mat(&[&[2.0, 0.0]]), mat(&[&[0.0]]), DT).unwrap();
    let u = Mat::from_fn(100, 1, |k, _| (0.3 * k as f64).sin());
    let y = sys.simulate(u.as_ref(), Some(&[1.5, 7.0])).unwrap();
    let est = estimate_initial_state(&sys, &experiment(u, y)).unwrap();
    assert!((est[0] - 1.5).abs() < 1e-10 && est[1].abs() < 1e-10, "{est:?}");
}

/// SLICOT IB01CD on the dryer data (raw, not detrended): given its A, C, B, D (printed to 4
/// decimals), the least-squares x0 is x0 = [−11.4329 −0.6767 0.0472 0.3600] (IB01CD.res).
#[test]
fn slicot_ib01cd_initial_state_on_the_dryer_data() {
    let a = mat(&[
        &[0.8924, 0.3887, 0.1285, 0.1716],
        &[-0.0837, 0.6186, -0.6273, -0.4582],
        &[0.0052, 0.1307, 0.6685, -0.6755],
        &[0.0055, 0.0734, -0.2148, 0.4788],
    ]);
    let c = mat(&[&[-0.4442, 0.6663, 0.3961, 0.4102]]);
    let b = mat(&[&[-0.2150], &[-0.1962], &[0.0511], &[0.0373]]);
    let d = mat(&[&[-0.0018]]);
    let sys = StateSpace::discrete(a, b, c, d, 0.08).unwrap();
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/daisy/dryer.dat");
    let opts = LoadOptions {
        inputs: vec![ColumnSpec::Index(1)],
        outputs: vec![ColumnSpec::Index(2)],
        time: TimeBase::SampleRate(12.5),
        range: None,
    };
    let exp = load_experiment(&path, &opts).unwrap().experiment;
    let x0 = estimate_initial_state(&sys, &exp).unwrap();
    let slicot = [-11.4329, -0.6767, 0.0472, 0.3600];
    for (ours, theirs) in x0.iter().zip(slicot) {
        assert!((ours - theirs).abs() < TOL_IB01CD, "{x0:?} vs {slicot:?}");
    }
}

/// The printed model is rounded to 4 decimals and x0 inherits that rounding: moving every printed
/// entry by up to ±5e-5 moves our x0 by up to 0.015 (x0 = [−11.4292 −0.6747 0.0380 0.3705] from the
/// printed values; SLICOT's own full-precision model gives the .res values).
const TOL_IB01CD: f64 = 0.02;

#[test]
fn mismatched_or_continuous_models_are_errors() {
    let sys = test_system();
    let exp = experiment(Mat::zeros(10, 2), Mat::zeros(10, 2));
    let one_input = experiment(Mat::zeros(10, 1), Mat::zeros(10, 2));
    let e = validate(&lti::Model::new(sys.clone()), &[one_input]).unwrap_err();
    assert_eq!(e.to_string(), "the model has 2 inputs but synthetic has 1");
    let three_outputs = experiment(Mat::zeros(10, 2), Mat::zeros(10, 3));
    assert!(matches!(
        validate(&lti::Model::new(sys.clone()), &[three_outputs]),
        Err(ValidateError::OutputCount { model: 2, data: 3, .. })
    ));
    let (a, b, c, d, _) = sys.clone().into_parts();
    let cont = StateSpace::continuous(a, b, c, d).unwrap();
    assert_eq!(
        validate(&lti::Model::new(cont.clone()), std::slice::from_ref(&exp)),
        Err(ValidateError::Continuous)
    );
    assert_eq!(estimate_initial_state(&cont, &exp), Err(ValidateError::Continuous));
    let mut bad_k = lti::Model::new(sys.clone());
    bad_k.kalman_gain = Some(Mat::zeros(3, 1));
    assert!(matches!(
        validate(&bad_k, std::slice::from_ref(&exp)),
        Err(ValidateError::KalmanGainShape { .. })
    ));
    assert_eq!(validate(&lti::Model::new(sys.clone()), &[]), Err(ValidateError::NoExperiments));
    // Too short for the model: refused, not 100 % or -inf %.
    let needed = min_samples(sys.order(), sys.n_outputs());
    for n in [1, 2, needed - 1] {
        let short = experiment(Mat::from_fn(n, 2, |k, j| ((k + j) as f64).sin()), Mat::zeros(n, 2));
        let e = validate(&lti::Model::new(sys.clone()), &[short]).unwrap_err();
        assert!(matches!(e, ValidateError::TooShort { .. }), "{e}");
        assert!(e.to_string().contains(&format!("at least {needed}")), "{e}");
    }
    let enough =
        experiment(Mat::from_fn(needed, 2, |k, j| ((k * 7 + j) as f64).sin()), Mat::zeros(needed, 2));
    assert!(!matches!(validate(&lti::Model::new(sys), &[enough]), Err(ValidateError::TooShort { .. })));
}
