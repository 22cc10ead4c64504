//! Running the virtual flapper: excitation → amplifier → plant → sensors → A/D, sample by sample.
//!
//! The drive `u_k` (D/A output, V) is held over `[t_k, t_{k+1})` (zero-order hold) and the
//! mechanical states `(x, ẋ, z, ż, h)` are integrated over the interval by `substeps` RK4 steps
//! of `h = Δt/substeps` ([`crate::integrator`]). Three linear parts, much faster than the
//! mechanics, are advanced exactly instead (RK4's stability and phase error would otherwise bound
//! the step): the first-order amplifier, whose held input makes its output an exponential known
//! in closed form (`plant::Drive`); the output sensor's low-pass filter and the lift sensor's beam
//! (about 1 kHz, `ωh ≈ 0.6` at 10 kHz), each advanced over a substep by its exact response to the
//! cubic Hermite interpolants of its inputs from their values and rates at the substep's ends
//! (`plant::SensorFilter`, `plant::LiftSensorStep`). The sample `y_k` is read at `t_k`, before
//! `u_k` acts (a strictly proper sampled system, as an A/D converter sees it):
//!
//! ```text
//! y_k = ADC( gain · Q_res( s₁(t_k) + n_k ) ) / gain
//! ```
//!
//! where `s₁` is the sensor's filter output, `n_k` white Gaussian noise, `Q_res` rounding to the
//! sensor's resolution and `ADC` rounding to the converter's step `2·range/2^bits` with clipping
//! to its range. The noise generators are seeded from the same seed as the excitation (other
//! streams), so a run is a pure function of (preset, configuration).
//!
//! ## Design
//!
//! - [`mod@reference`] is the definition: one loop on one thread, in the order above, with the
//!   plant's functions and [`crate::integrator`]'s RK4. A change to the physics is made there
//!   (and in `plant`) first.
//! - `engine` computes the same numbers faster (see its docs): [`simulate`] and [`simulate_to`]
//!   run it. Its arithmetic is the reference's, operation for operation, so a test holds it to
//!   the reference bit for bit in every configuration it treats differently.

pub mod diagnose;
mod engine;
pub mod reference;

pub use reference::simulate_reference;

use crate::error::{Error, Result};
use crate::excitation::{Excitation, ExcitationKind};
use crate::log::Log;
use crate::preset::Preset;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use serde_json::json;

/// One experiment: signal, amplitude, duration, sampling, seed and integration substeps.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationConfig {
    /// The drive signal.
    pub excitation: Excitation,
    /// Amplitude at the D/A (V): peak for deterministic signals, RMS for noise.
    pub amplitude_v: f64,
    /// Record length (s).
    pub duration_s: f64,
    /// Sampling frequency (Hz).
    pub fs_hz: f64,
    /// Seed of the excitation and of the sensor noise.
    pub seed: u64,
    /// RK4 steps per sample.
    pub substeps: usize,
}

/// The most RK4 substeps a sample may have (as a preset's `simulation.substeps`): far beyond the
/// 1 % accuracy one substep gives, and each substep adds a record of its stages to every block.
pub const MAX_SUBSTEPS: usize = 1000;

impl SimulationConfig {
    /// The preset's defaults with its default excitation.
    pub fn from_preset(preset: &Preset) -> SimulationConfig {
        Self::for_kind(preset, preset.simulation.excitation)
    }

    /// The preset's defaults with the given excitation kind (band and amplitude from the preset).
    pub fn for_kind(preset: &Preset, kind: ExcitationKind) -> SimulationConfig {
        let d = preset.excitation_default(kind);
        SimulationConfig {
            excitation: d.excitation.clone(),
            amplitude_v: d.amplitude_v,
            duration_s: preset.simulation.duration_s,
            fs_hz: preset.simulation.fs_hz,
            seed: preset.simulation.seed,
            substeps: preset.simulation.substeps,
        }
    }

    /// Number of samples.
    pub fn samples(&self) -> usize {
        (self.duration_s * self.fs_hz).round() as usize
    }

    pub(crate) fn validate(&self) -> Result<()> {
        if !(self.fs_hz.is_finite() && self.fs_hz > 0.0) {
            return Err(Error::Config(format!("fs {} Hz must be > 0", self.fs_hz)));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) || self.samples() < 2 {
            return Err(Error::Config(format!(
                "duration {} s at {} Hz gives fewer than 2 samples",
                self.duration_s, self.fs_hz
            )));
        }
        if !(self.amplitude_v.is_finite() && self.amplitude_v >= 0.0) {
            return Err(Error::Config(format!("amplitude {} V must be finite and >= 0", self.amplitude_v)));
        }
        if !(1..=MAX_SUBSTEPS).contains(&self.substeps) {
            return Err(Error::Config(format!(
                "substeps {} must be 1 to {MAX_SUBSTEPS} (each substep adds a record of its stages to every sample's block)",
                self.substeps
            )));
        }
        self.excitation.validate(self.fs_hz)
    }
}

/// Column names of the log, in order.
pub const COLUMNS: [&str; 16] = [
    "t",
    "u",
    "y",
    "y_clean",
    "x_true",
    "tip_true",
    "z_mount",
    "phi_true",
    "phidot_true",
    "alpha_true",
    "drag",
    "lift",
    "lift_sensor",
    "voltage",
    "actuator_force",
    "hysteresis",
];

/// Column descriptions for the sidecar.
fn column_descriptions(preset: &Preset) -> serde_json::Value {
    let unit = preset.output_unit();
    json!({
        "t": "time (s)",
        "u": "drive at the D/A, into the amplifier (V)",
        "y": format!("measured output after noise, sensor resolution and A/D ({unit}): {}", match preset.sensor.kind {
            crate::preset::SensorKind::Laser => "laser on the actuator tip, relative to the lab",
            crate::preset::SensorKind::Force => "force sensor holding the actuator tip",
        }),
        "y_clean": format!("sensor filter output before noise and quantisation ({unit})"),
        "x_true": "actuator tip deflection relative to the airframe, the transmission input (m)",
        "tip_true": "actuator tip relative to the lab, x + z (m)",
        "z_mount": "airframe (mount) displacement relative to the lab (m)",
        "phi_true": "flapping angle (rad)",
        "phidot_true": "flapping velocity (rad/s)",
        "alpha_true": "angle of attack (rad; 90 deg = wing vertical)",
        "drag": "aerodynamic drag, signed with phidot (N)",
        "lift": "quasi-steady lift (N)",
        "lift_sensor": "lift sensor reading: beam dynamics on lift plus the wing's inertial reaction, with noise (N)",
        "voltage": "amplifier output at the actuator (V)",
        "actuator_force": "actuator force F_a (N)",
        "hysteresis": "Bouc-Wen hysteresis variable (V)",
    })
}

/// The output sensor's reading chain after its filter: noise, resolution, A/D.
pub(crate) struct Readout {
    noise_rms: f64,
    resolution: f64,
    gain: f64,
    /// A/D step and range (V).
    adc: Option<(f64, f64)>,
}

impl Readout {
    pub(crate) fn new(preset: &Preset) -> Readout {
        let sensor = preset.sensor;
        Readout {
            noise_rms: sensor.noise_rms,
            resolution: sensor.resolution,
            gain: sensor.gain,
            adc: preset.adc.map(|a| (2.0 * a.range_v / 2f64.powi(a.bits as i32), a.range_v)),
        }
    }

    /// The reading `y_k` of the filter output `clean` (one draw of the output noise).
    #[inline(always)]
    pub(crate) fn read(&self, clean: f64, noise: &mut Xoshiro256PlusPlus) -> f64 {
        let mut y = clean;
        if self.noise_rms > 0.0 {
            let w: f64 = StandardNormal.sample(noise);
            y += self.noise_rms * w;
        }
        y = quantise(y, self.resolution);
        if let Some((step, range)) = self.adc {
            let volts = (self.gain * y).clamp(-range, range);
            y = quantise(volts, step) / self.gain;
        }
        y
    }
}

/// `v` rounded to a multiple of `step`, ties away from zero (no-op for `step == 0`).
#[inline(always)]
fn quantise(v: f64, step: f64) -> f64 {
    if step > 0.0 { (v / step).round() * step } else { v }
}

/// The two noise streams of a run, from its seed: the output sensor's and the lift sensor's.
pub(crate) fn noise_streams(seed: u64) -> (Xoshiro256PlusPlus, Xoshiro256PlusPlus) {
    (
        Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x6a09_e667_f3bc_c908),
        Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xbb67_ae85_84ca_a73b),
    )
}

/// One standard normal draw.
#[inline(always)]
pub(crate) fn gaussian(stream: &mut Xoshiro256PlusPlus) -> f64 {
    StandardNormal.sample(stream)
}

/// Receives the rows of a run as they are made, in order and block by block (see
/// [`simulate_to`]): for runs too long to hold in memory, or when only some signals are kept.
pub trait RowSink {
    /// Rows `first..first + columns[0].len()` of the log; `columns[c]` is column `COLUMNS[c]`.
    /// An error stops the run, which then returns it as [`Error::Sink`].
    fn write_rows(&mut self, first: usize, columns: &[&[f64]]) -> std::io::Result<()>;
}

/// The rows of a run collected into columns, for [`simulate`]'s in-memory log.
struct Columns(Vec<Vec<f64>>);

impl RowSink for Columns {
    fn write_rows(&mut self, _first: usize, columns: &[&[f64]]) -> std::io::Result<()> {
        for (kept, given) in self.0.iter_mut().zip(columns) {
            kept.extend_from_slice(given);
        }
        Ok(())
    }
}

/// Simulates the preset under `config`; `progress` receives the completed fraction in [0, 1].
/// The log is [`simulate_reference`]'s, bit for bit.
pub fn simulate(preset: &Preset, config: &SimulationConfig, progress: &mut dyn FnMut(f64)) -> Result<Log> {
    config.validate()?;
    let n = config.samples();
    let mut columns = Columns((0..COLUMNS.len()).map(|_| Vec::with_capacity(n)).collect());
    engine::run(preset, config, &mut columns, progress, crate::Compiled::Detected)?;
    let mut log = Log::from_columns(&COLUMNS, columns.0);
    log.metadata = sidecar(preset, config);
    Ok(log)
}

/// Simulates the preset under `config` as [`simulate`] does, giving the rows to `sink` block by
/// block instead of keeping them (only the drive is held: 8 bytes a sample); returns the
/// sidecar. The rows are the same, bit for bit, as [`simulate`]'s log.
pub fn simulate_to(
    preset: &Preset,
    config: &SimulationConfig,
    sink: &mut dyn RowSink,
    progress: &mut dyn FnMut(f64),
) -> Result<serde_json::Value> {
    config.validate()?;
    engine::run(preset, config, sink, progress, crate::Compiled::Detected)?;
    Ok(sidecar(preset, config))
}

/// The sidecar of a run: the preset and every parameter, seed, excitation, sampling, version.
pub(crate) fn sidecar(preset: &Preset, config: &SimulationConfig) -> serde_json::Value {
    json!({
        "format": "flapper-log/1",
        "generator": format!("flapper {}", env!("CARGO_PKG_VERSION")),
        "preset": preset.name,
        "description": preset.description,
        "parameters": preset.document,
        "seed": config.seed,
        "excitation": config.excitation,
        "amplitude_v": config.amplitude_v,
        "amplitude_meaning": if config.excitation.kind() == ExcitationKind::Noise { "RMS" } else { "peak" },
        "duration_s": config.duration_s,
        "fs_hz": config.fs_hz,
        "samples": config.samples(),
        "substeps": config.substeps,
        "integrator": "classical RK4, fixed step, zero-order-hold input",
        "output_unit": preset.output_unit(),
        "columns": column_descriptions(preset),
    })
}

/// The result of the step-halving accuracy check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccuracyReport {
    /// Largest difference of the noise-free output between `substeps` and `2·substeps`.
    pub max_abs_difference: f64,
    /// RMS of the noise-free output (for scale).
    pub output_rms: f64,
    /// `max_abs_difference / output_rms`.
    pub relative: f64,
}

/// Runs the configuration twice, with `substeps` and `2·substeps`, and compares the noise-free
/// output `y_clean`. For RK4 the error of the coarser run is about 16/15 of the difference.
pub fn step_halving_check(preset: &Preset, config: &SimulationConfig) -> Result<AccuracyReport> {
    let coarse = simulate(preset, config, &mut |_| {})?;
    let mut fine_cfg = config.clone();
    fine_cfg.substeps *= 2;
    let fine = simulate(preset, &fine_cfg, &mut |_| {})?;
    let (a, b) = (coarse.column("y_clean").unwrap_or_default(), fine.column("y_clean").unwrap_or_default());
    let max_abs_difference = a.iter().zip(b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
    let output_rms = (b.iter().map(|v| v * v).sum::<f64>() / b.len().max(1) as f64).sqrt();
    Ok(AccuracyReport {
        max_abs_difference,
        output_rms,
        relative: if output_rms > 0.0 { max_abs_difference / output_rms } else { 0.0 },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::CsvRows;
    use crate::preset::LiftSensor;
    use serde_json::Value;

    /// Keeps what a sink is given, and fails from a given call on.
    struct Collect {
        columns: Vec<Vec<f64>>,
        calls: usize,
        fail_at_call: Option<usize>,
    }

    impl RowSink for Collect {
        fn write_rows(&mut self, first: usize, columns: &[&[f64]]) -> std::io::Result<()> {
            self.calls += 1;
            if Some(self.calls) == self.fail_at_call {
                return Err(std::io::Error::other("disk full"));
            }
            assert_eq!(first, self.columns[0].len(), "blocks arrive in order");
            for (kept, given) in self.columns.iter_mut().zip(columns) {
                kept.extend_from_slice(given);
            }
            Ok(())
        }
    }

    /// A streamed run gives the sink every row of `simulate`'s log, bit for bit, over several
    /// blocks and a partial last one; its CSV is byte for byte the log's.
    #[test]
    fn a_streamed_run_gives_the_same_rows_and_csv() {
        let preset = Preset::builtin("hmf-2011").unwrap();
        let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Noise);
        config.duration_s = (3 * engine::SINK_BLOCK_ROWS + 5) as f64 / config.fs_hz;
        let log = simulate(&preset, &config, &mut |_| {}).unwrap();
        let mut sink = Collect { columns: vec![Vec::new(); COLUMNS.len()], calls: 0, fail_at_call: None };
        let mut last_progress = 0.0;
        let sidecar = simulate_to(&preset, &config, &mut sink, &mut |f| last_progress = f).unwrap();
        assert_eq!(sink.calls, 4);
        assert_eq!(last_progress, 1.0);
        assert_eq!(sidecar, log.metadata);
        let mut held_rows = log.clone();
        held_rows.metadata = Value::Null;
        assert_eq!(Log::from_columns(&COLUMNS, sink.columns), held_rows);
        let mut streamed = Vec::new();
        simulate_to(&preset, &config, &mut CsvRows::new(&mut streamed, &COLUMNS).unwrap(), &mut |_| {})
            .unwrap();
        let mut held = Vec::new();
        log.to_csv(&mut held).unwrap();
        assert!(streamed == held, "the streamed CSV differs from the log's");
    }

    /// A sink that fails stops the run, which reports the row and the sink's error.
    #[test]
    fn a_failing_sink_stops_the_run() {
        let preset = Preset::builtin("hmf-2011").unwrap();
        let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Noise);
        config.duration_s = 2.0;
        let mut sink = Collect { columns: vec![Vec::new(); COLUMNS.len()], calls: 0, fail_at_call: Some(2) };
        match simulate_to(&preset, &config, &mut sink, &mut |_| {}) {
            Err(Error::Sink { row, source }) => {
                assert_eq!(row, engine::SINK_BLOCK_ROWS);
                assert_eq!(source.to_string(), "disk full");
            }
            other => panic!("expected the sink's error, got {other:?}"),
        }
        assert_eq!(sink.calls, 2, "no rows after the failure");
    }

    /// The lift sensor, advanced exactly for the Hermite interpolants of its inputs, converges at
    /// fourth order in the step (halving it divides the error by about 16) and at the preset's
    /// one substep is within 2 % of its RMS (RK4 on the beam was 12 % off there).
    #[test]
    fn the_lift_sensor_converges_at_fourth_order() {
        let mut preset = Preset::builtin("hmf-2011").unwrap();
        preset.lift_sensor.as_mut().unwrap().noise_rms = 0.0;
        let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Sine);
        config.duration_s = 0.2;
        let reading = |substeps: usize| {
            let config = SimulationConfig { substeps, ..config.clone() };
            simulate(&preset, &config, &mut |_| {}).unwrap().column("lift_sensor").unwrap().to_vec()
        };
        let reference = reading(16);
        let rms = (reference.iter().map(|v| v * v).sum::<f64>() / reference.len() as f64).sqrt();
        let error = |substeps: usize| {
            reading(substeps).iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / rms
        };
        let (e1, e2) = (error(1), error(2));
        assert!(e1 < 0.02, "one substep: {e1:.3e} of the RMS");
        assert!(e1 / e2 > 10.0, "halving the step: {e1:.3e} -> {e2:.3e}");
    }

    /// A lift sensor far faster than the step (1 MHz at 10 kHz, where RK4 on the beam diverged
    /// within 50 ms) stays bounded: under a steady sine drive the reading's peak is the same in
    /// the run's second half as in the first.
    #[test]
    fn a_lift_sensor_faster_than_the_step_stays_bounded() {
        let mut preset = Preset::builtin("hmf-2011").unwrap();
        preset.lift_sensor =
            Some(LiftSensor { natural_frequency_hz: 1e6, damping_ratio: 0.05, noise_rms: 0.0 });
        let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Sine);
        config.duration_s = 1.0;
        let log = simulate(&preset, &config, &mut |_| {}).unwrap();
        let reading = log.column("lift_sensor").unwrap();
        let peak = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let n = reading.len();
        let (early, late) = (peak(&reading[n / 4..n / 2]), peak(&reading[n / 2..]));
        assert!(reading.iter().all(|v| v.is_finite()));
        assert!((late / early - 1.0).abs() < 0.2, "peak {early:.3e} then {late:.3e}");
    }

    /// A failure of the mechanics (the stroke beyond the fourbar's range) ends the run with the
    /// message naming the time and the range.
    #[test]
    fn a_stroke_beyond_the_fourbar_is_reported() {
        let preset = Preset::builtin("hmf-2011").unwrap();
        let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Sine);
        config.amplitude_v = 6.0;
        config.duration_s = 0.5;
        match simulate(&preset, &config, &mut |_| {}) {
            Err(e @ Error::OutOfRange { .. }) => {
                let message = e.to_string();
                assert!(message.contains("outside the fourbar's range"), "{message}")
            }
            other => panic!("expected the range error, got {other:?}"),
        }
    }
}
