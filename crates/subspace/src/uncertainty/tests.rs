use super::*;
use crate::identify::{Identification, Method, Order};
use crate::refine::{RefineOptions, refine_output_error};
use lti::random::{InputSignal, RandomStable, add_output_noise, input_signal};
use lti::uncertainty::{frequency_response_uncertainty, pole_uncertainty};

/// One noisy record of `truth` (white input, output noise `noise` of each output's std).
fn record(truth: &StateSpace, samples: usize, noise: f64, seed: u64) -> Experiment {
    let u = input_signal(InputSignal::White, samples, truth.n_inputs(), seed);
    let mut y = truth.simulate(u.as_ref(), None).unwrap();
    add_output_noise(&mut y, noise, seed ^ 0x5eed).unwrap();
    Experiment::new(u, y, format!("record {seed}"))
}

/// A record of `truth` whose output noise is coloured: white noise through the resonance
/// `1/(1 − 2ρ cos ω q⁻¹ + ρ² q⁻²)` at `f_hz`, scaled to `noise` of each output's std.
fn coloured_record(truth: &StateSpace, samples: usize, noise: f64, f_hz: f64, seed: u64) -> Experiment {
    let u = input_signal(InputSignal::White, samples, truth.n_inputs(), seed);
    let y = truth.simulate(u.as_ref(), None).unwrap();
    let white = input_signal(InputSignal::White, samples, truth.n_outputs(), seed ^ 0x5eed);
    let (rho, w) = (0.97, 2.0 * std::f64::consts::PI * f_hz * truth.dt().unwrap());
    let (a1, a2) = (-2.0 * rho * w.cos(), rho * rho);
    let mut noisy = y.clone();
    for r in 0..truth.n_outputs() {
        let mut v = vec![0.0; samples];
        for k in 0..samples {
            v[k] = white[(k, r)]
                - if k >= 1 { a1 * v[k - 1] } else { 0.0 }
                - if k >= 2 { a2 * v[k - 2] } else { 0.0 };
        }
        let std = |x: &mut dyn Iterator<Item = f64>| {
            let v: Vec<f64> = x.collect();
            let m = mean(&v);
            (v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
        };
        let gain = noise * std(&mut (0..samples).map(|k| y[(k, r)])) / std(&mut v.iter().copied());
        for k in 0..samples {
            noisy[(k, r)] += gain * v[k];
        }
    }
    Experiment::new(u, noisy, format!("coloured record {seed}"))
}

/// MOESP then output-error refinement, and the covariance at the optimum with the residuals
/// modelled as `residuals` says.
fn identify_refined_with(
    exp: &Experiment,
    order: usize,
    dt: f64,
    residuals: ResidualSpectrum,
) -> (StateSpace, ParameterCovariance) {
    let id = Identification::builder()
        .method(Method::Moesp)
        .horizon(10)
        .order(Order::Fixed(order))
        .build()
        .unwrap()
        .run(std::slice::from_ref(exp), dt)
        .unwrap();
    let refined =
        refine_output_error(&id.system, std::slice::from_ref(exp), &RefineOptions::default()).unwrap();
    let cov = output_error_covariance(
        &refined.system,
        std::slice::from_ref(exp),
        Some(&refined.x0),
        &CovarianceOptions { residuals, ..CovarianceOptions::default() },
    )
    .unwrap();
    (refined.system, cov)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn sample_std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Over seeded runs, the predicted standard deviation of a pole's natural frequency and damping
/// and of |G| in dB matches the spread of the estimates, and the 95 % intervals cover the truth.
fn calibration(truth: &StateSpace, runs: usize, samples: usize) {
    let (checks, coverage) = calibration_checks(truth, runs, samples, None, ResidualSpectrum::Estimated);
    assert_calibrated(&checks, coverage);
}

/// (what, spread of the estimates, RMS predicted std) for f_n, ζ and |G| at three frequencies,
/// and the 95 % intervals' coverage of the truth; the output noise white, or coloured by a
/// resonance at `coloured_at_hz`.
fn calibration_checks(
    truth: &StateSpace,
    runs: usize,
    samples: usize,
    coloured_at_hz: Option<f64>,
    residuals: ResidualSpectrum,
) -> (Vec<(&'static str, f64, f64)>, f64) {
    let true_poles = truth.poles().unwrap();
    // the oscillating pole with positive imaginary part of largest |z|
    let target = true_poles
        .iter()
        .filter(|p| p.value.im > 0.0)
        .max_by(|a, b| a.value.norm().total_cmp(&b.value.norm()))
        .copied()
        .expect("an oscillating pole");
    let f_true = target.natural_frequency_hz.unwrap();
    let zeta_true = target.damping_ratio.unwrap();
    // below, at and above the resonance (Nyquist is 500 Hz at the default 1 ms)
    let probe = [0.2 * f_true, f_true, (2.0 * f_true).min(450.0)];
    let g_true: Vec<f64> = truth.freq_response(&probe).unwrap().magnitude_db(0, 0).into_iter().collect();
    let (mut f, mut f_sd, mut z, mut z_sd) = (vec![], vec![], vec![], vec![]);
    let mut g = vec![vec![]; probe.len()];
    let mut g_sd = vec![vec![]; probe.len()];
    let mut covered = 0usize;
    let mut intervals = 0usize;
    for run in 0..runs {
        let exp = match coloured_at_hz {
            None => record(truth, samples, 0.1, 1000 + run as u64),
            Some(f) => coloured_record(truth, samples, 0.1, f, 1000 + run as u64),
        };
        let (sys, cov) = identify_refined_with(&exp, truth.order(), truth.dt().unwrap(), residuals);
        let poles = pole_uncertainty(&sys, &cov).unwrap();
        let p = poles
            .iter()
            .filter(|p| p.pole.value.im > 0.0)
            .min_by(|a, b| {
                (a.pole.value - target.value).norm().total_cmp(&(b.pole.value - target.value).norm())
            })
            .unwrap();
        let (fe, fs) = (p.pole.natural_frequency_hz.unwrap(), p.natural_frequency_hz_std.unwrap());
        let (ze, zs) = (p.pole.damping_ratio.unwrap(), p.damping_ratio_std.unwrap());
        covered +=
            usize::from((fe - f_true).abs() <= 1.96 * fs) + usize::from((ze - zeta_true).abs() <= 1.96 * zs);
        intervals += 2;
        f.push(fe);
        f_sd.push(fs);
        z.push(ze);
        z_sd.push(zs);
        let resp = sys.freq_response(&probe).unwrap().magnitude_db(0, 0);
        let unc = frequency_response_uncertainty(&sys, &cov, &probe).unwrap();
        for k in 0..probe.len() {
            let sd = unc.magnitude_db_std(0, 0, sys.n_inputs())[k];
            covered += usize::from((resp[k] - g_true[k]).abs() <= 1.96 * sd);
            intervals += 1;
            g[k].push(resp[k]);
            g_sd[k].push(sd);
        }
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let mut checks = vec![("f_n", sample_std(&f), rms(&f_sd)), ("zeta", sample_std(&z), rms(&z_sd))];
    for k in 0..probe.len() {
        checks.push(("|G| dB", sample_std(&g[k]), rms(&g_sd[k])));
    }
    eprintln!("coverage {covered}/{intervals}; (what, spread, predicted): {checks:?}");
    (checks, covered as f64 / intervals as f64)
}

fn assert_calibrated(checks: &[(&str, f64, f64)], coverage: f64) {
    for &(what, empirical, predicted) in checks {
        let ratio = predicted / empirical;
        assert!(
            (0.6..=1.6).contains(&ratio),
            "{what}: predicted std {predicted:.3e} against the spread {empirical:.3e} (ratio {ratio:.2})"
        );
    }
    assert!(
        (0.85..=1.0).contains(&coverage),
        "95 % intervals covered the truth in {:.1} % of cases",
        100.0 * coverage
    );
}

#[test]
fn predicted_spread_matches_the_monte_carlo_spread_siso() {
    let truth = RandomStable::new(2, 1, 1).seed(7).radius(0.6, 0.95).build().unwrap().system;
    calibration(&truth, 50, 2000);
}

#[test]
fn coloured_output_noise_is_calibrated_by_the_sandwich_and_not_by_the_white_expression() {
    // Output noise concentrated at the lightly damped mode, as a nonlinear plant's residual is.
    let truth = RandomStable::new(2, 1, 1).seed(7).radius(0.6, 0.95).build().unwrap().system;
    let mode = truth
        .poles()
        .unwrap()
        .iter()
        .filter(|p| p.value.im > 0.0)
        .max_by(|a, b| a.value.norm().total_cmp(&b.value.norm()))
        .and_then(|p| p.natural_frequency_hz)
        .unwrap();
    let (checks, coverage) = calibration_checks(&truth, 50, 4000, Some(mode), ResidualSpectrum::Estimated);
    assert_calibrated(&checks, coverage);
    // The white expression on the same records spreads the noise evenly over the band: too small
    // at the mode, too large away from it (the failure the sandwich mends).
    let (white, _) = calibration_checks(&truth, 50, 4000, Some(mode), ResidualSpectrum::White);
    assert!(
        white.iter().any(|(_, spread, predicted)| !(0.6..=1.6).contains(&(predicted / spread))),
        "the white expression passed on coloured noise: {white:?}"
    );
}

#[test]
fn the_covariance_halves_with_four_times_the_data_and_doubles_with_the_noise() {
    let truth = RandomStable::new(3, 1, 1).seed(3).radius(0.5, 0.9).build().unwrap().system;
    let std_at = |samples: usize, noise: f64| {
        let exp = record(&truth, samples, noise, 11);
        // the covariance at the true model isolates the expression from the estimate's scatter
        let cov =
            output_error_covariance(&truth, std::slice::from_ref(&exp), None, &CovarianceOptions::default())
                .unwrap();
        pole_uncertainty(&truth, &cov).unwrap().iter().map(|p| p.re_std).collect::<Vec<_>>()
    };
    let base = std_at(4000, 0.1);
    let more = std_at(16000, 0.1);
    let noisier = std_at(4000, 0.2);
    for i in 0..base.len() {
        assert!((more[i] / base[i] - 0.5).abs() < 0.1, "{} vs {}", more[i], base[i]);
        assert!((noisier[i] / base[i] - 2.0).abs() < 0.2, "{} vs {}", noisier[i], base[i]);
    }
}

#[test]
fn the_factor_has_the_identifiable_rank_and_no_gauge_component() {
    let truth = RandomStable::new(3, 2, 2).seed(5).radius(0.5, 0.9).build().unwrap().system;
    let exp = record(&truth, 3000, 0.1, 4);
    let cov =
        output_error_covariance(&truth, std::slice::from_ref(&exp), None, &CovarianceOptions::default())
            .unwrap();
    let (n, m, p) = (3, 2, 2);
    assert_eq!(cov.factor.nrows(), n * n + n * m + p * n + p * m);
    // n(m + p) + pm identifiable numbers of the model, plus the initial state's n
    assert!(cov.rank() <= n * (m + p) + p * m + n, "rank {}", cov.rank());
    assert_eq!(cov.residual_variance.len(), p);
    assert!(cov.samples == 3000);
}

#[test]
fn too_few_samples_is_an_error() {
    let truth = RandomStable::new(4, 1, 1).seed(1).build().unwrap().system;
    let exp = record(&truth, 10, 0.1, 1);
    let err =
        output_error_covariance(&truth, std::slice::from_ref(&exp), None, &CovarianceOptions::default())
            .unwrap_err();
    assert!(matches!(err, UncertaintyError::TooFewSamples { .. }), "{err}");
}

#[test]
fn predicted_spread_matches_the_monte_carlo_spread_mimo() {
    let truth = RandomStable::new(4, 2, 2).seed(21).radius(0.6, 0.95).build().unwrap().system;
    calibration(&truth, 50, 2000);
}

/// The covariance of `sys` on `exp` from one Jacobian.
fn covariance_in(
    sys: &StateSpace,
    exp: &Experiment,
    coordinates: JacobianCoordinates,
) -> ParameterCovariance {
    let options = CovarianceOptions { coordinates: Some(coordinates), ..Default::default() };
    output_error_covariance(sys, std::slice::from_ref(exp), None, &options).unwrap()
}

/// The modal and the full Jacobian describe the same first-order covariance: every quantity that
/// does not depend on the coordinates has the same standard deviation from either.
fn modal_agrees_with_full(truth: &StateSpace, samples: usize) {
    modal_agrees_with_full_on(truth, &record(truth, samples, 0.1, 17));
}

fn modal_agrees_with_full_on(truth: &StateSpace, exp: &Experiment) {
    let exp = exp.clone();
    let full = covariance_in(truth, &exp, JacobianCoordinates::Full);
    let modal = covariance_in(truth, &exp, JacobianCoordinates::Modal);
    assert!(modal.method.contains("modal coordinates"), "{}", modal.method);
    assert_eq!(full.rank(), modal.rank());
    let (pf, pm) = (pole_uncertainty(truth, &full).unwrap(), pole_uncertainty(truth, &modal).unwrap());
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()) + 1e-300;
    for (a, b) in pf.iter().zip(&pm) {
        assert!(close(a.re_std, b.re_std), "re std {} vs {}", a.re_std, b.re_std);
        assert!(close(a.im_std, b.im_std), "im std {} vs {}", a.im_std, b.im_std);
    }
    let freqs = [1.0, 50.0, 200.0];
    let (rf, rm) = (
        frequency_response_uncertainty(truth, &full, &freqs).unwrap(),
        frequency_response_uncertainty(truth, &modal, &freqs).unwrap(),
    );
    let (m, p) = (truth.n_inputs(), truth.n_outputs());
    for out in 0..p {
        for inp in 0..m {
            for (a, b) in rf.magnitude_db_std(out, inp, m).iter().zip(rm.magnitude_db_std(out, inp, m)) {
                assert!(close(*a, b), "|G| std {a} vs {b}");
            }
        }
    }
    for (a, b) in full.residual_variance.iter().zip(&modal.residual_variance) {
        assert!(close(*a, *b), "residual variance {a} vs {b}");
    }
}

#[test]
fn the_modal_jacobian_gives_the_full_jacobians_covariance_siso() {
    let truth = RandomStable::new(4, 1, 1).seed(9).radius(0.5, 0.95).build().unwrap().system;
    modal_agrees_with_full(&truth, 3000);
}

#[test]
fn the_modal_jacobian_gives_the_full_jacobians_covariance_with_coloured_residuals() {
    // Noise concentrated at 120 Hz: both Jacobians filtered by the same noise models.
    let truth = RandomStable::new(6, 2, 2).seed(4).radius(0.5, 0.95).build().unwrap().system;
    let exp = coloured_record(&truth, 3000, 0.1, 120.0, 5);
    let full = covariance_in(&truth, &exp, JacobianCoordinates::Full);
    assert!(full.method.contains("residuals coloured"), "{}", full.method);
    modal_agrees_with_full_on(&truth, &exp);
}

#[test]
fn the_modal_jacobian_gives_the_full_jacobians_covariance_mimo() {
    let truth = RandomStable::new(6, 2, 2).seed(4).radius(0.5, 0.95).build().unwrap().system;
    modal_agrees_with_full(&truth, 3000);
}

#[test]
fn the_plan_takes_the_modal_jacobian_at_high_order_and_the_full_one_for_a_jordan_block() {
    let high = RandomStable::new(40, 1, 1).seed(2).radius(0.5, 0.99).build().unwrap().system;
    let plan = CovariancePlan::for_model(&high, 100_000, 1);
    assert_eq!(plan.coordinates, JacobianCoordinates::Modal);
    assert!(plan.cost < covariance_cost(40, 1, 1, 100_000, 1) / 100.0);
    // A = [0.5 1; 0 0.5] has one eigenvector: no modal form.
    let jordan = StateSpace::new(
        Mat::from_fn(2, 2, |i, j| match (i, j) {
            (0, 0) | (1, 1) => 0.5,
            (0, 1) => 1.0,
            _ => 0.0,
        }),
        Mat::from_fn(2, 1, |_, _| 1.0),
        Mat::from_fn(1, 2, |_, _| 1.0),
        Mat::zeros(1, 1),
        Some(1e-3),
    )
    .unwrap();
    let plan = CovariancePlan::for_model(&jordan, 1000, 1);
    assert_eq!(plan.coordinates, JacobianCoordinates::Full);
    assert!(
        plan.no_modal_form.as_deref().is_some_and(|w| w.contains("eigenvectors")),
        "{:?}",
        plan.no_modal_form
    );
    // The covariance still comes, from the full Jacobian.
    let exp = record(&jordan, 1000, 0.1, 3);
    let cov =
        output_error_covariance(&jordan, std::slice::from_ref(&exp), None, &CovarianceOptions::default())
            .unwrap();
    assert!(!cov.method.contains("modal"));
}

#[test]
fn the_fit_interval_leaves_out_unstable_draws_and_refuses_when_most_are() {
    let truth = RandomStable::new(2, 1, 1).seed(7).radius(0.6, 0.95).build().unwrap().system;
    let exp = record(&truth, 2000, 0.1, 3);
    let cov = covariance_in(&truth, &exp, JacobianCoordinates::Full);
    let mut model = lti::Model::new(truth.clone());
    model.covariance = Some(cov.clone());
    let interval = fit_interval(&model, std::slice::from_ref(&exp)).unwrap();
    assert_eq!((interval.unstable_draws, interval.draws), (0, FIT_DRAWS));
    let (low, high) = interval.bounds[0][0];
    assert!(low < high && high <= 100.0, "{low} .. {high}");
    // A covariance a thousand times wider admits mostly unstable models: no interval, said so.
    let mut wide = cov;
    wide.factor = &wide.factor * faer::Scale(1e3);
    model.covariance = Some(wide);
    match fit_interval(&model, std::slice::from_ref(&exp)) {
        Err(UncertaintyError::UnstableDraws { unstable, draws }) => assert!(2 * unstable > draws),
        other => panic!("expected UnstableDraws, got {other:?}"),
    }
}

/// The draws are validated on any thread but made from one serial stream and gathered in draw
/// order: 1, 2 and 3 threads give the same bits of every interval and the same unstable count.
#[test]
fn the_thread_count_changes_no_bit_of_the_fit_interval() {
    let truth = RandomStable::new(4, 2, 2).seed(21).radius(0.6, 0.95).build().unwrap().system;
    let exps = [record(&truth, 1500, 0.1, 4), record(&truth, 1000, 0.1, 5)];
    let mut cov = covariance_in(&truth, &exps[0], JacobianCoordinates::Full);
    // Wide enough that some draws are unstable and are counted, not used.
    cov.factor = &cov.factor * faer::Scale(60.0);
    let mut model = lti::Model::new(truth);
    model.covariance = Some(cov);
    let at = |threads: usize| {
        let interval = lti::parallel::with_threads(threads, || fit_interval(&model, &exps).unwrap());
        let bits: Vec<u64> =
            interval.bounds.iter().flatten().flat_map(|(lo, hi)| [lo.to_bits(), hi.to_bits()]).collect();
        (bits, interval.unstable_draws)
    };
    let one = at(1);
    assert!(one.1 > 0, "some draws should be unstable");
    assert_eq!(one.0.len(), 2 * 2 * 2);
    assert_eq!(one, at(2));
    assert_eq!(one, at(3));
}
