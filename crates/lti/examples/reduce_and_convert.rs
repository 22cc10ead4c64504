//! Reduce and convert: a sixth-order discrete model, balanced truncation to order 2 with Glover's
//! error bound checked on a frequency grid, then the reduced model in continuous time (d2c) and
//! back (c2d), which returns the same matrices.
//!
//! `cargo run --release -p lti --example reduce_and_convert`

use lti::convert::Discretization;
use lti::reduce::{TruncationMethod, balanced_truncation};
use lti::{StateSpace, mat};

fn main() {
    // Two lightly damped modes that dominate and a fast mode that barely shows.
    let dt = 0.01;
    let block =
        |r: f64, theta: f64| [[r * theta.cos(), -r * theta.sin()], [r * theta.sin(), r * theta.cos()]];
    let modes = [block(0.99, 0.2), block(0.5, 1.2), block(0.2, 2.5)];
    let mut a = faer::Mat::zeros(6, 6);
    for (k, m) in modes.iter().enumerate() {
        for i in 0..2 {
            for j in 0..2 {
                a[(2 * k + i, 2 * k + j)] = m[i][j];
            }
        }
    }
    let b = mat(&[&[1.0], &[0.0], &[0.3], &[0.0], &[0.05], &[0.0]]);
    let c = mat(&[&[1.0, 0.5, 1.0, 0.5, 1.0, 0.5]]);
    let d = mat(&[&[0.0]]);
    let sys = StateSpace::discrete(a, b, c, d, dt).expect("a valid model");

    let reduced = balanced_truncation(&sys, 2, TruncationMethod::SquareRoot).expect("a stable model reduces");
    println!("Hankel singular values: {:?}", reduced.hankel_singular_values);
    println!("error bound 2·Σ(discarded) = {:.4e}", reduced.error_bound);

    // The bound holds at every frequency: |G(e^{jωT}) − G_r(e^{jωT})| ≤ bound.
    let freqs = lti::freq::log_space(0.01, 0.5 / dt, 400);
    let full = sys.freq_response(&freqs).expect("response").channel(0, 0);
    let red = reduced.system.freq_response(&freqs).expect("response").channel(0, 0);
    let worst = full.iter().zip(&red).map(|(g, r)| (g - r).norm()).fold(0.0, f64::max);
    println!("largest error on the grid {worst:.4e}");
    assert!(worst <= reduced.error_bound * (1.0 + 1e-9), "Glover's bound is violated");

    let continuous =
        reduced.system.d2c(Discretization::Zoh).expect("no pole at z = 0 or on the negative axis");
    for p in continuous.poles().expect("poles") {
        println!(
            "pole s = {:.4} {:+.4}j: f_n = {:.3} Hz, zeta = {:.4}",
            p.value.re,
            p.value.im,
            p.natural_frequency_hz.unwrap_or(f64::NAN),
            p.damping_ratio.unwrap_or(f64::NAN)
        );
    }
    let back = continuous.c2d(dt, Discretization::Zoh).expect("c2d");
    let diff = (back.a() - reduced.system.a()).norm_max();
    println!("c2d(d2c(A_r)) − A_r = {diff:.2e}");
    assert!(diff < 1e-12);
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_example_runs() {
        super::main();
    }
}
