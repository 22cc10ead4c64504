//! Speed of the frequency response and of the continuous/discrete conversions at the fly's order.
//!
//! * Bode of a random stable order-48 SISO model (dense `A`) at 2000 log-spaced frequencies;
//! * ZOH c2d and d2c of that model (`expm` / `logm` of a 49 × 49 matrix), Tustin c2d;
//! * simulation of the discretised model for 10⁵ samples.
//!
//! Run with `cargo bench -p lti --bench bode`.

use faer::Mat;
use lti::StateSpace;
use lti::convert::Discretization;
use lti::freq::log_space;
use std::sync::LazyLock;

fn main() {
    divan::main();
}

/// splitmix64: deterministic uniform numbers in `[lo, hi)`.
struct Uniform(u64);
impl Uniform {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        lo + (hi - lo) * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64)
    }
}

const DT: f64 = 1e-4;

/// 24 lightly damped modes between 10 Hz and 2 kHz, rotated into a dense basis by an orthogonal
/// matrix (Gram–Schmidt of a random matrix).
fn order_48() -> StateSpace {
    let n = 48;
    let mut rng = Uniform(48);
    let mut a = Mat::<f64>::zeros(n, n);
    for k in 0..n / 2 {
        let wn = 2.0 * std::f64::consts::PI * 10.0 * 200f64.powf(k as f64 / (n / 2 - 1) as f64);
        let zeta = rng.next(0.01, 0.3);
        let (sigma, wd) = (-zeta * wn, wn * (1.0 - zeta * zeta).sqrt());
        let i = 2 * k;
        a[(i, i)] = sigma;
        a[(i + 1, i + 1)] = sigma;
        a[(i, i + 1)] = wd;
        a[(i + 1, i)] = -wd;
    }
    let mut q = Mat::from_fn(n, n, |_, _| rng.next(-1.0, 1.0));
    for j in 0..n {
        for _ in 0..2 {
            for k in 0..j {
                let dot: f64 = (0..n).map(|i| q[(i, j)] * q[(i, k)]).sum();
                for i in 0..n {
                    q[(i, j)] -= dot * q[(i, k)];
                }
            }
        }
        let norm = (0..n).map(|i| q[(i, j)] * q[(i, j)]).sum::<f64>().sqrt();
        for i in 0..n {
            q[(i, j)] /= norm;
        }
    }
    let a = &q * &a * q.transpose();
    let b = Mat::from_fn(n, 1, |_, _| rng.next(-1.0, 1.0) * 100.0);
    let c = Mat::from_fn(1, n, |_, _| rng.next(-1.0, 1.0));
    StateSpace::continuous(a, b, c, Mat::zeros(1, 1)).expect("a well-formed benchmark model")
}

static CONTINUOUS: LazyLock<StateSpace> = LazyLock::new(order_48);
static DISCRETE: LazyLock<StateSpace> =
    LazyLock::new(|| CONTINUOUS.c2d(DT, Discretization::Zoh).expect("ZOH of a stable model"));
static FREQS: LazyLock<Vec<f64>> = LazyLock::new(|| log_space(1.0, 4999.0, 2000));

#[divan::bench]
fn bode_order_48_continuous_2000_points() -> f64 {
    let resp = divan::black_box(&*CONTINUOUS).freq_response(&FREQS).unwrap();
    resp.magnitude_db(0, 0)[1000] + resp.phase_deg(0, 0)[1999]
}

#[divan::bench]
fn bode_order_48_discrete_2000_points() -> f64 {
    let resp = divan::black_box(&*DISCRETE).freq_response(&FREQS).unwrap();
    resp.magnitude_db(0, 0)[1000] + resp.phase_deg(0, 0)[1999]
}

#[divan::bench]
fn c2d_zoh_order_48() -> StateSpace {
    divan::black_box(&*CONTINUOUS).c2d(DT, Discretization::Zoh).unwrap()
}

#[divan::bench]
fn c2d_tustin_order_48() -> StateSpace {
    divan::black_box(&*CONTINUOUS).c2d(DT, Discretization::Tustin { prewarp_hz: None }).unwrap()
}

#[divan::bench]
fn d2c_zoh_order_48() -> StateSpace {
    divan::black_box(&*DISCRETE).d2c(Discretization::Zoh).unwrap()
}

#[divan::bench]
fn simulate_order_48_100k_samples() -> f64 {
    let u = Mat::from_fn(100_000, 1, |k, _| ((k * 7919) % 101) as f64 / 50.0 - 1.0);
    divan::black_box(&*DISCRETE).simulate(u.as_ref(), None).unwrap()[(99_999, 0)]
}
