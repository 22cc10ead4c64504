//! Frequency-domain speed: Welch's H1 of 10⁶ samples (SISO, 1024-sample segments, half overlap),
//! and frequency-domain subspace identification from 2000 lines at order 8 (horizon 16).
//!
//! Run with `cargo bench -p subspace --bench frequency`.

use faer::Mat;
use lti::faer::c64;
use std::sync::LazyLock;
use subspace::data::Experiment;
use subspace::frequency::mckelvey::{Domain, FrfOptions, FrfOrder, identify_frf};
use subspace::frequency::{Frf, WelchOptions, Window, welch};

fn main() {
    divan::main();
}

/// A xorshift64* stream of uniform numbers in (−0.5, 0.5): a deterministic white input.
fn white(n: usize, mut state: u64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

static RECORD: LazyLock<Experiment> = LazyLock::new(|| {
    let n = 1_000_000;
    let u = white(n, 1);
    // y[k] = 1.5 y[k−1] − 0.7 y[k−2] + u[k−1], plus a little noise.
    let e = white(n, 2);
    let mut y = vec![0.0; n];
    for k in 2..n {
        y[k] = 1.5 * y[k - 1] - 0.7 * y[k - 2] + u[k - 1] + 0.01 * e[k];
    }
    Experiment {
        u: Mat::from_fn(n, 1, |k, _| u[k]),
        y: Mat::from_fn(n, 1, |k, _| y[k]),
        source: "bench".into(),
    }
});

static LINES: LazyLock<Frf> = LazyLock::new(|| {
    let drawn = lti::random::RandomStable::new(8, 1, 1).seed(3).build().unwrap();
    let freqs = lti::freq::lin_space(0.25, 499.75, 2000);
    let r = drawn.system.freq_response(&freqs).unwrap();
    let values: Vec<c64> = (0..freqs.len()).map(|k| r.value(k, 0, 0)).collect();
    Frf::new(freqs, vec!["y".into()], vec!["u".into()], values).unwrap()
});

#[divan::bench]
fn welch_h1_one_million_samples() -> usize {
    let opts = WelchOptions { segment: 1024, overlap: 0.5, window: Window::Hann };
    welch(std::slice::from_ref(&*RECORD), 1e-3, &opts, &["y".into()], &["u".into()]).unwrap().segments
}

#[divan::bench]
fn identify_frf_2000_lines_order_8() -> usize {
    let opts = FrfOptions {
        domain: Domain::Discrete { dt: 1e-3 },
        order: FrfOrder::Fixed(8),
        horizon: Some(16),
        weight_by_variance: false,
        feedthrough: true,
    };
    identify_frf(&LINES, &opts).unwrap().order
}
