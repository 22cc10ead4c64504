//! Identification speed: the one-pass correlation step and the rest, separately.
//!
//! * N = 10⁶ samples, SISO, order 4, s = 10 (SLICOT's IB01AD + IB01BD take 0.04–0.19 s for this);
//! * N = 10⁵ and 10⁶ samples, SISO, order 48, s = 50 (the fly's P_I);
//! * N = 10⁵ samples, 2 inputs and 2 outputs, order 8, s = 10.
//!
//! Run with `cargo bench -p subspace --bench identify`.

use faer::Mat;
use std::sync::LazyLock;
use subspace::data::Experiment;
use subspace::identify::{CorrelationAccumulator, Identification, Order};

fn main() {
    divan::main();
}

/// splitmix64 + Box–Muller: deterministic white noise.
struct Noise(u64);
impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A SISO system of `modes` lightly damped second-order sections in parallel, driven by white
/// noise, with 1 % output noise.
fn experiment(n_samples: usize, modes: usize) -> Experiment {
    let mut rng = Noise(7);
    let sections: Vec<(f64, f64)> = (0..modes)
        .map(|k| {
            let r = 0.9 + 0.08 * (k as f64 + 0.5) / modes as f64;
            let th = 0.1 + 2.8 * (k as f64 + 0.5) / modes as f64;
            (2.0 * r * th.cos(), -r * r)
        })
        .collect();
    let mut state = vec![(0.0f64, 0.0f64); modes];
    let mut u = Mat::zeros(n_samples, 1);
    let mut y = Mat::zeros(n_samples, 1);
    for t in 0..n_samples {
        let ut = rng.normal();
        let mut yt = 0.0;
        for (s, &(a1, a2)) in state.iter_mut().zip(&sections) {
            // x[k] = a1 x[k−1] + a2 x[k−2] + u[k−1]
            yt += s.0;
            let next = a1 * s.0 + a2 * s.1 + ut;
            *s = (next, s.0);
        }
        u[(t, 0)] = ut;
        y[(t, 0)] = yt;
    }
    let rms = ((0..n_samples).map(|t| y[(t, 0)] * y[(t, 0)]).sum::<f64>() / n_samples as f64).sqrt();
    for t in 0..n_samples {
        y[(t, 0)] += 0.01 * rms * rng.normal();
    }
    Experiment { u, y, source: format!("bench N={n_samples} order {}", 2 * modes) }
}

static LONG: LazyLock<Experiment> = LazyLock::new(|| experiment(1_000_000, 2));
static WIDE: LazyLock<Experiment> = LazyLock::new(|| experiment(100_000, 24));
static WIDE_LONG: LazyLock<Experiment> = LazyLock::new(|| experiment(1_000_000, 24));
/// Two SISO records side by side: a 2×2 system of order 8 (block diagonal).
static MIMO: LazyLock<Experiment> = LazyLock::new(|| {
    let (a, b) = (experiment(100_000, 2), experiment(100_000, 2));
    let (ab, bb) = (experiment_shifted(&b), &a);
    let n = a.u.nrows();
    Experiment {
        u: Mat::from_fn(n, 2, |i, j| if j == 0 { bb.u[(i, 0)] } else { ab.u[(i, 0)] }),
        y: Mat::from_fn(n, 2, |i, j| if j == 0 { bb.y[(i, 0)] } else { ab.y[(i, 0)] }),
        source: "bench 2x2 N=100000 order 8".into(),
    }
});

/// The same record delayed by a quarter of its length (circularly): a second, independent-looking
/// input channel with the same statistics.
fn experiment_shifted(e: &Experiment) -> Experiment {
    let n = e.u.nrows();
    let k = n / 4;
    Experiment {
        u: Mat::from_fn(n, 1, |i, _| e.u[((i + k) % n, 0)]),
        y: Mat::from_fn(n, 1, |i, _| e.y[((i + k) % n, 0)]),
        source: e.source.clone(),
    }
}

#[divan::bench(sample_count = 5)]
fn siso_1e6_s10_correlation_pass(bencher: divan::Bencher) {
    let e = &*LONG;
    bencher.bench(|| {
        let mut acc = CorrelationAccumulator::new(1, 1, 10, 10).unwrap();
        acc.push_experiment(e).unwrap();
        divan::black_box(acc)
    });
}

#[divan::bench(sample_count = 5)]
fn siso_1e6_s10_rest_without_x0(bencher: divan::Bencher) {
    let mut acc = CorrelationAccumulator::new(1, 1, 10, 10).unwrap();
    acc.push_experiment(&LONG).unwrap();
    let settings = Identification::builder().horizon(10).order(Order::Fixed(4)).build().unwrap();
    bencher.bench(|| divan::black_box(settings.run_accumulated(&acc, 1.0).unwrap()));
}

#[divan::bench(sample_count = 5)]
fn siso_1e6_s10_full_run_with_x0(bencher: divan::Bencher) {
    let settings = Identification::builder().horizon(10).order(Order::Fixed(4)).build().unwrap();
    let e = std::slice::from_ref(&*LONG);
    bencher.bench(|| divan::black_box(settings.run(e, 1.0).unwrap()));
}

#[divan::bench(sample_count = 3)]
fn siso_1e5_order48_s50_full_run(bencher: divan::Bencher) {
    let settings = Identification::builder().horizon(50).order(Order::Fixed(48)).build().unwrap();
    let e = std::slice::from_ref(&*WIDE);
    bencher.bench(|| divan::black_box(settings.run(e, 1.0).unwrap()));
}

#[divan::bench(sample_count = 3)]
fn siso_1e5_s50_correlation_pass(bencher: divan::Bencher) {
    let e = &*WIDE;
    bencher.bench(|| {
        let mut acc = CorrelationAccumulator::new(1, 1, 50, 50).unwrap();
        acc.push_experiment(e).unwrap();
        divan::black_box(acc)
    });
}

#[divan::bench(sample_count = 3)]
fn siso_1e6_order48_s50_full_run(bencher: divan::Bencher) {
    let settings = Identification::builder().horizon(50).order(Order::Fixed(48)).build().unwrap();
    let e = std::slice::from_ref(&*WIDE_LONG);
    bencher.bench(|| divan::black_box(settings.run(e, 1.0).unwrap()));
}

#[divan::bench(sample_count = 10)]
fn mimo2x2_1e5_s10_correlation_pass(bencher: divan::Bencher) {
    let e = &*MIMO;
    bencher.bench(|| {
        let mut acc = CorrelationAccumulator::new(2, 2, 10, 10).unwrap();
        acc.push_experiment(e).unwrap();
        divan::black_box(acc)
    });
}

#[divan::bench(sample_count = 20)]
fn mimo2x2_1e4_s10_order8_full_run(bencher: divan::Bencher) {
    let settings = Identification::builder().horizon(10).order(Order::Fixed(8)).build().unwrap();
    let e = &*MIMO;
    let short = Experiment {
        u: e.u.subrows(0, 10_000).to_owned(),
        y: e.y.subrows(0, 10_000).to_owned(),
        source: "bench 2x2 N=10000 order 8".into(),
    };
    let e = std::slice::from_ref(&short);
    bencher.bench(|| divan::black_box(settings.run(e, 1.0).unwrap()));
}

#[divan::bench(sample_count = 10)]
fn mimo2x2_1e5_s10_order8_full_run(bencher: divan::Bencher) {
    let settings = Identification::builder().horizon(10).order(Order::Fixed(8)).build().unwrap();
    let e = std::slice::from_ref(&*MIMO);
    bencher.bench(|| divan::black_box(settings.run(e, 1.0).unwrap()));
}

/// The order's evidence alone: the R factor of accumulated correlations (s = 50, SISO: a 200 ×
/// 200 Cholesky factor), its MOESP weighted projection (a 50 × 100 block of L) and the singular
/// value decomposition — the step that reveals the order.
#[divan::bench(sample_count = 20)]
fn siso_s50_r_factor_and_svd(bencher: divan::Bencher) {
    let mut acc = CorrelationAccumulator::new(1, 1, 50, 50).unwrap();
    acc.push_experiment(&WIDE).unwrap();
    let settings = Identification::builder().horizon(50).build().unwrap();
    bencher.bench(|| divan::black_box(settings.singular_values(&acc).unwrap()));
}
