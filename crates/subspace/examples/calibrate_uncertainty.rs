//! The calibration study of the parameter covariance (`subspace::uncertainty`): over seeded Monte
//! Carlo runs of known systems, does the predicted standard deviation of each pole's natural
//! frequency and damping, and of |G| in dB at three frequencies, match the spread of the
//! estimates, and do the 95 % intervals cover the truth 95 % of the time?
//!
//! Systems: a random stable SISO system of order 4 and a 2×2 system of order 6 (`RandomStable`,
//! radii 0.6–0.95, dt = 1 ms), white-noise input, output noise 10 % of each output's standard
//! deviation, N = 2000 and 20 000. Each run: MOESP (horizon 10), output-error refinement, the
//! covariance at the optimum. Prints a Markdown table (`scripts/calibrate-uncertainty` writes it
//! to `scripts/results/uncertainty.md`).
//!
//! `cargo run --release -p subspace --example calibrate_uncertainty -- [RUNS] [THREADS]` (default
//! 200 runs on all cores; the table is the same for any thread count; the test suite runs a
//! 50-run version of each system with wider tolerances).

use lti::StateSpace;
use lti::random::{InputSignal, RandomStable, add_output_noise, input_signal};
use lti::uncertainty::{frequency_response_uncertainty, pole_uncertainty};
use subspace::data::Experiment;
use subspace::identify::{Identification, Method, Order};
use subspace::refine::{RefineOptions, refine_output_error};
use subspace::uncertainty::{CovarianceOptions, output_error_covariance};

/// One estimate: (value, predicted std) of each tracked quantity.
type Estimate = Vec<(f64, f64)>;

fn main() {
    let runs: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    if let Some(threads) = std::env::args().nth(2).and_then(|a| a.parse().ok()) {
        lti::parallel::set_threads(threads);
    }
    let systems = [
        ("SISO, order 4", RandomStable::new(4, 1, 1).seed(7).radius(0.6, 0.95).build().unwrap().system),
        ("2×2, order 6", RandomStable::new(6, 2, 2).seed(21).radius(0.6, 0.95).build().unwrap().system),
    ];
    println!(
        "| system | N | quantity | truth | spread of estimates | predicted std (RMS) | ratio | 95 % coverage |"
    );
    println!("|---|---:|---|---:|---:|---:|---:|---:|");
    for (name, truth) in &systems {
        for samples in [2000usize, 20_000] {
            let (names, truths, estimates, failed) = study(truth, runs, samples);
            for (q, what) in names.iter().enumerate() {
                let values: Vec<f64> = estimates.iter().map(|e| e[q].0).collect();
                let predicted: Vec<f64> = estimates.iter().map(|e| e[q].1).collect();
                let spread = sample_std(&values);
                let rms = (predicted.iter().map(|x| x * x).sum::<f64>() / predicted.len() as f64).sqrt();
                let covered = estimates.iter().filter(|e| (e[q].0 - truths[q]).abs() <= 1.96 * e[q].1).count()
                    as f64
                    / estimates.len() as f64;
                println!(
                    "| {name} | {samples} | {what} | {:.5} | {spread:.3e} | {rms:.3e} | {:.2} | {:.1} % |",
                    truths[q],
                    rms / spread,
                    100.0 * covered
                );
            }
            if failed > 0 {
                println!("| {name} | {samples} | ({failed} of {runs} runs failed) | | | | | |");
            }
        }
    }
}

/// The tracked quantities' names and true values, each run's estimates, and the failed runs.
fn study(truth: &StateSpace, runs: usize, samples: usize) -> (Vec<String>, Vec<f64>, Vec<Estimate>, usize) {
    let poles: Vec<_> = truth.poles().unwrap().into_iter().filter(|p| p.value.im > 0.0).collect();
    let f0: Vec<f64> = poles.iter().map(|p| p.natural_frequency_hz.unwrap()).collect();
    let slowest = f0.iter().copied().fold(f64::INFINITY, f64::min);
    let probe = [0.3 * slowest, slowest, (1.5 * f0.iter().copied().fold(0.0, f64::max)).min(450.0)];
    let mut names = Vec::new();
    let mut truths = Vec::new();
    for (p, f) in poles.iter().zip(&f0) {
        names.push(format!("f_n of the {f:.1} Hz pole (Hz)"));
        truths.push(*f);
        names.push(format!("ζ of the {f:.1} Hz pole"));
        truths.push(p.damping_ratio.unwrap());
    }
    let g_true = truth.freq_response(&probe).unwrap().magnitude_db(0, 0);
    for (f, g) in probe.iter().zip(&g_true) {
        names.push(format!("gain of G₁₁ at {f:.1} Hz (dB)"));
        truths.push(*g);
    }
    // Each run is seeded by its index alone, so the runs can go to any thread; gathered in order.
    let outcomes =
        lti::parallel::map_indexed(runs, |run| one_run(truth, samples, 1000 + run as u64, &poles, &probe));
    let failed = outcomes.iter().filter(|e| e.is_none()).count();
    (names, truths, outcomes.into_iter().flatten().collect(), failed)
}

fn one_run(
    truth: &StateSpace,
    samples: usize,
    seed: u64,
    poles: &[lti::Pole],
    probe: &[f64],
) -> Option<Estimate> {
    let u = input_signal(InputSignal::White, samples, truth.n_inputs(), seed);
    let mut y = truth.simulate(u.as_ref(), None).ok()?;
    add_output_noise(&mut y, 0.1, seed ^ 0x5eed).ok()?;
    let exp = [Experiment::new(u, y, format!("run {seed}"))];
    let id = Identification::builder()
        .method(Method::Moesp)
        .horizon(10)
        .order(Order::Fixed(truth.order()))
        .build()
        .ok()?
        .run(&exp, truth.dt()?)
        .ok()?;
    let refined = refine_output_error(&id.system, &exp, &RefineOptions::default()).ok()?;
    let cov =
        output_error_covariance(&refined.system, &exp, Some(&refined.x0), &CovarianceOptions::default())
            .ok()?;
    let sys = &refined.system;
    let estimated = pole_uncertainty(sys, &cov).ok()?;
    let mut out = Vec::new();
    for p in poles {
        let e = estimated
            .iter()
            .filter(|e| e.pole.value.im > 0.0)
            .min_by(|a, b| (a.pole.value - p.value).norm().total_cmp(&(b.pole.value - p.value).norm()))?;
        out.push((e.pole.natural_frequency_hz?, e.natural_frequency_hz_std?));
        out.push((e.pole.damping_ratio?, e.damping_ratio_std?));
    }
    let g = sys.freq_response(probe).ok()?.magnitude_db(0, 0);
    let g_std = frequency_response_uncertainty(sys, &cov, probe).ok()?.magnitude_db_std(0, 0, sys.n_inputs());
    out.extend(g.into_iter().zip(g_std));
    Some(out)
}

fn sample_std(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}
