//! Simulate the flapper: a short run of the `linear` preset (the fly with linear drag and a linear
//! transmission), the log's output, and the resonances of the preset's exact linear model (the
//! first near the paper's 127 Hz).
//!
//! `cargo run --release -p flapper --example simulate_flapper`

use flapper::{Preset, SimulationConfig, linear_model, simulate};

fn main() {
    let preset = Preset::load("linear").expect("a built-in preset");
    let mut config = SimulationConfig::from_preset(&preset);
    config.duration_s = 0.2;
    let log = simulate(&preset, &config, &mut |_| {}).expect("the run stays inside the fourbar's range");
    let (u, y) = (log.column("u").expect("input"), log.column("y").expect("output"));
    let rms = (y.iter().map(|v| v * v).sum::<f64>() / y.len() as f64).sqrt();
    println!("{}: {} samples at {} Hz, output RMS {rms:.4e} m", preset.name, y.len(), config.fs_hz);

    let model = linear_model(&preset).expect("the preset's linear model");
    let peaks = lti::freq::resonant_peaks(&model, 0, 0, &lti::freq::log_space(10.0, 2000.0, 2000))
        .expect("frequency response");
    for p in &peaks {
        println!("linear model: resonant peak at {:.1} Hz, {:.1} dB", p.freq_hz, p.magnitude_db);
    }
    assert!(peaks.iter().any(|p| (p.freq_hz - 127.0).abs() < 15.0), "{peaks:?}");
    println!("first samples of the log: u = {:.3?} V, y = {:?} m", &u[..3], &y[..3]);
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_example_runs() {
        super::main();
    }
}
