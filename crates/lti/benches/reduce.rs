//! Model reduction and Riccati benchmarks: balanced truncation 48 → 4 of a random stable discrete
//! model (the size of the identified `P_I` in the main pipeline), its Hankel singular values alone,
//! the Schur form it starts from, and a DARE of order 48.

use lti::faer::Mat;
use lti::reduce::{TruncationMethod, balanced_truncation, hankel_singular_values, singular_perturbation};
use lti::riccati::{kalman_gain, solve_dare};
use lti::{StateSpace, schur};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

fn main() {
    divan::main();
}

fn random(rng: &mut StdRng, rows: usize, cols: usize) -> Mat<f64> {
    Mat::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
}

/// A random discrete model of order `n` with spectral radius `radius`.
fn random_discrete(n: usize, radius: f64) -> StateSpace {
    let mut rng = StdRng::seed_from_u64(48);
    let a0 = random(&mut rng, n, n);
    let rho = a0.eigenvalues().unwrap().iter().map(|z| z.norm()).fold(0.0, f64::max);
    let a = Mat::from_fn(n, n, |i, j| a0[(i, j)] * radius / rho);
    StateSpace::discrete(a, random(&mut rng, n, 1), random(&mut rng, 1, n), Mat::zeros(1, 1), 1e-4).unwrap()
}

#[divan::bench]
fn real_schur_48(bencher: divan::Bencher) {
    let sys = random_discrete(48, 0.99);
    bencher.bench(|| schur::real_schur(divan::black_box(sys.a().as_ref())).unwrap());
}

#[divan::bench(args = [TruncationMethod::SquareRoot, TruncationMethod::BalancingFreeSquareRoot])]
fn balanced_truncation_48_to_4(bencher: divan::Bencher, method: TruncationMethod) {
    let sys = random_discrete(48, 0.99);
    bencher.bench(|| balanced_truncation(divan::black_box(&sys), 4, method).unwrap());
}

#[divan::bench]
fn singular_perturbation_48_to_4(bencher: divan::Bencher) {
    let sys = random_discrete(48, 0.99);
    bencher.bench(|| singular_perturbation(divan::black_box(&sys), 4).unwrap());
}

#[divan::bench]
fn dare_48(bencher: divan::Bencher) {
    let sys = random_discrete(48, 0.99);
    let q = sys.c().transpose() * sys.c() + Mat::<f64>::identity(48, 48) * lti::faer::Scale(0.01);
    let r = Mat::<f64>::identity(1, 1);
    bencher.bench(|| {
        solve_dare(divan::black_box(sys.a().as_ref()), sys.b().as_ref(), q.as_ref(), r.as_ref(), None)
            .unwrap()
    });
}

#[divan::bench]
fn kalman_gain_48(bencher: divan::Bencher) {
    let sys = random_discrete(48, 0.99);
    let q = sys.b() * sys.b().transpose() + Mat::<f64>::identity(48, 48) * lti::faer::Scale(0.01);
    let r = Mat::<f64>::identity(1, 1);
    let s = Mat::<f64>::zeros(48, 1);
    bencher.bench(|| {
        kalman_gain(divan::black_box(sys.a().as_ref()), sys.c().as_ref(), q.as_ref(), r.as_ref(), s.as_ref())
            .unwrap()
    });
}

#[divan::bench]
fn hankel_singular_values_48(bencher: divan::Bencher) {
    let sys = random_discrete(48, 0.99);
    bencher.bench(|| hankel_singular_values(divan::black_box(&sys)).unwrap());
}
