//! Identify a system from arrays: a lightly damped second-order system (a 10 Hz resonance,
//! ζ = 0.05, sampled at 200 Hz) driven by white noise, its output measured with noise; MOESP at
//! order 2 recovers the resonance, and validation on a second record scores the fit.
//!
//! `cargo run --release -p subspace --example identify_from_arrays`

use lti::convert::Discretization;
use lti::random::{InputSignal, add_output_noise, input_signal};
use lti::{StateSpace, mat};
use subspace::data::Experiment;
use subspace::identify::{Identification, Method, Order};

fn main() {
    // ẍ + 2ζω ẋ + ω² x = ω² u, discretised by zero-order hold.
    let (f_n, zeta, dt) = (10.0, 0.05, 1.0 / 200.0);
    let w = 2.0 * std::f64::consts::PI * f_n;
    let plant = StateSpace::continuous(
        mat(&[&[0.0, 1.0], &[-w * w, -2.0 * zeta * w]]),
        mat(&[&[0.0], &[w * w]]),
        mat(&[&[1.0, 0.0]]),
        mat(&[&[0.0]]),
    )
    .and_then(|s| s.c2d(dt, Discretization::Zoh))
    .expect("a valid model");

    let record = |seed: u64| {
        let u = input_signal(InputSignal::White, 4000, 1, seed);
        let mut y = plant.simulate(u.as_ref(), None).expect("simulation");
        add_output_noise(&mut y, 0.05, seed + 100).expect("noise");
        Experiment::new(u, y, format!("record {seed}"))
    };
    let (estimation, validation) = (record(1), record(2));

    let id = Identification::builder()
        .method(Method::Moesp)
        .horizon(10)
        .order(Order::Fixed(2))
        .build()
        .expect("valid settings")
        .run(std::slice::from_ref(&estimation), dt)
        .expect("identification");
    println!("singular values: {:?}", &id.singular_values[..4]);
    for p in id.system.poles().expect("poles") {
        println!(
            "pole z = {:.5} {:+.5}j: f_n = {:.3} Hz, zeta = {:.4}",
            p.value.re,
            p.value.im,
            p.natural_frequency_hz.unwrap_or(f64::NAN),
            p.damping_ratio.unwrap_or(f64::NAN)
        );
    }
    let resonance = id.system.poles().expect("poles")[0].natural_frequency_hz.expect("an oscillating pole");
    assert!((resonance - f_n).abs() < 0.05 * f_n, "resonance {resonance} Hz");

    let report = subspace::validate::validate(&id.model(), &[validation]).expect("validation");
    let fit = report.experiments[0].outputs[0].simulation_fit_percent;
    println!("validation fit on a second record: {fit:.2} %");
    assert!(fit > 90.0);
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_example_runs() {
        super::main();
    }
}
