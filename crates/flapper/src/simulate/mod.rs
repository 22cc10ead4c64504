//! Running the virtual flapper: excitation → amplifier → plant → sensors → A/D, sample by sample.
//!
//! The drive `u_k` (D/A output, V) is held over `[t_k, t_{k+1})` (zero-order hold) and the plant
//! is integrated over the interval by `substeps` RK4 steps. Two linear parts, much faster than
//! the mechanics, are advanced exactly instead of by RK4 (whose stability would otherwise bound
//! the step): the first-order amplifier, whose held input makes its output an exponential known
//! in closed form, and the sensor's low-pass filter, advanced over each substep by its exact
//! response to the cubic Hermite interpolant of its input (see `plant::SensorFilter`). The sample `y_k` is read at `t_k`,
//! before `u_k` acts (a strictly proper sampled system, as an A/D converter sees it):
//!
//! ```text
//! y_k = ADC( gain · Q_res( s₁(t_k) + n_k ) ) / gain
//! ```
//!
//! where `s₁` is the sensor's filter output, `n_k` white Gaussian noise, `Q_res` rounding to the
//! sensor's resolution and `ADC` rounding to the converter's step `2·range/2^bits` with clipping
//! to its range. The noise generator is seeded from the same seed as the excitation (a different
//! stream), so a run is a pure function of (preset, configuration).

use crate::error::{Error, Result};
use crate::excitation::{Excitation, ExcitationKind};
use crate::log::Log;
use crate::plant::{Plant, STATES, State, idx};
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

    fn validate(&self) -> Result<()> {
        if !(self.fs_hz.is_finite() && self.fs_hz > 0.0) {
            return Err(Error::Config(format!("fs {} Hz must be > 0", self.fs_hz)));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) || self.samples() < 2 {
            return Err(Error::Config(format!(
                "duration {} s at {} Hz gives fewer than 2 samples",
                self.duration_s, self.fs_hz
            )));
        }
        if self.substeps == 0 {
            return Err(Error::Config("substeps must be >= 1".into()));
        }
        self.excitation.validate(self.fs_hz)
    }
}

/// Rows per block handed from the page-touching thread to the simulation (64 KiB a column).
const LOG_BLOCK_ROWS: usize = 8192;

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

/// One classical RK4 step (as [`crate::integrator::rk4_step`], the same arithmetic in the same
/// order) with the first stage's derivative `k1` given and the amplifier output `(V, V̇)` at the
/// middle and the end of the step (called with the plant rather than a closure so that all three
/// evaluations are inlined).
#[inline(always)]
fn rk4_step_from_k1(plant: &Plant, t: f64, h: f64, [mid, end]: [(f64, f64); 2], k1: &State, x: &mut State) {
    let mut k2 = [0.0; STATES];
    let mut k3 = [0.0; STATES];
    let mut k4 = [0.0; STATES];
    let mut stage = [0.0; STATES];
    for i in 0..STATES {
        stage[i] = x[i] + 0.5 * h * k1[i];
    }
    plant.evaluate_at(t + 0.5 * h, mid.0, mid.1, &stage, &mut k2);
    for i in 0..STATES {
        stage[i] = x[i] + 0.5 * h * k2[i];
    }
    plant.evaluate_at(t + 0.5 * h, mid.0, mid.1, &stage, &mut k3);
    for i in 0..STATES {
        stage[i] = x[i] + h * k3[i];
    }
    plant.evaluate_at(t + h, end.0, end.1, &stage, &mut k4);
    for i in 0..STATES {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// `v` rounded to the nearest integer, ties away from zero: `f64::round` without the libm call
/// (the baseline x86-64 target has no rounding instruction). Exact: `v − trunc(v)` is exact.
#[inline(always)]
fn round_half_away(v: f64) -> f64 {
    // |v| ≥ 2^52 is an integer already (and NaN/∞ pass through).
    if v.is_nan() || v.abs() >= 4_503_599_627_370_496.0 {
        return v;
    }
    let t = v as i64 as f64;
    let frac = v - t;
    let r = if frac >= 0.5 {
        t + 1.0
    } else if frac <= -0.5 {
        t - 1.0
    } else {
        t
    };
    r.copysign(v)
}

/// Quantises `v` to multiples of `step` (no-op for `step == 0`).
#[inline]
fn quantise(v: f64, step: f64) -> f64 {
    if step > 0.0 { round_half_away(v / step) * step } else { v }
}

/// Simulates the preset under `config`; `progress` receives the completed fraction in [0, 1].
pub fn simulate(preset: &Preset, config: &SimulationConfig, progress: &mut dyn FnMut(f64)) -> Result<Log> {
    config.validate()?;
    let n = config.samples();
    let dt = 1.0 / config.fs_hz;
    let u = config.excitation.generate(config.amplitude_v, config.fs_hz, n, config.seed)?;
    let plant = Plant::new(preset)?;
    let (x_lo, x_hi) = plant.x_range();
    let mut state: State = plant.rest_state();
    let mut noise_rng = Xoshiro256PlusPlus::seed_from_u64(config.seed ^ 0x6a09_e667_f3bc_c908);
    let mut lift_rng = Xoshiro256PlusPlus::seed_from_u64(config.seed ^ 0xbb67_ae85_84ca_a73b);
    let sensor = preset.sensor;
    let adc_step = preset.adc.map(|a| (2.0 * a.range_v / 2f64.powi(a.bits as i32), a.range_v));
    let lift_noise = preset.lift_sensor.map_or(0.0, |l| l.noise_rms);
    let report_every = (n / 100).max(1);
    let h = dt / config.substeps as f64;
    let filter = plant.sensor_filter(h);
    let decay = plant.decay_table(h, config.substeps);
    // k1 of the first RK4 stage of a sample is the derivative at the sample instant, which is
    // evaluated anyway for the logged signals: it is computed once.
    let mut k1 = [0.0; STATES];
    // One sample: the logged row at t_k, then the plant advanced to t_{k+1}.
    let mut sample = |k: usize, uk: f64| -> Result<[f64; COLUMNS.len()]> {
        let t = k as f64 * dt;
        let (omega, target) = plant.amplifier(uk);
        let v0 = state[idx::V];
        // The amplifier output at the stage times j·h/2 (exact, see `plant::Drive`).
        let voltage = |j: usize| decay.voltage(omega, v0, target, j);
        let (v, vdot) = voltage(0);
        let sig = plant.evaluate_at(t, v, vdot, &state, &mut k1);
        let clean = state[idx::S1];
        let mut y = clean;
        if sensor.noise_rms > 0.0 {
            let w: f64 = StandardNormal.sample(&mut noise_rng);
            y += sensor.noise_rms * w;
        }
        y = quantise(y, sensor.resolution);
        if let Some((step, range)) = adc_step {
            let volts = (sensor.gain * y).clamp(-range, range);
            y = quantise(volts, step) / sensor.gain;
        }
        let mut lift_reading = sig.lift_sensor;
        if lift_noise > 0.0 {
            let w: f64 = StandardNormal.sample(&mut lift_rng);
            lift_reading += lift_noise * w;
        }
        let row = [
            t,
            uk,
            y,
            clean,
            state[idx::X],
            state[idx::X] + state[idx::Z],
            state[idx::Z],
            sig.phi,
            sig.phidot,
            sig.alpha,
            sig.drag,
            sig.lift,
            lift_reading,
            state[idx::V],
            sig.actuator_force,
            state[idx::H],
        ];
        for j in 0..config.substeps {
            let tj = t + j as f64 * h;
            if j > 0 {
                let (v, vdot) = voltage(2 * j);
                plant.evaluate_at(tj, v, vdot, &state, &mut k1);
            }
            let (m0, md0) = plant.measured(&state);
            let (mid, end) = (voltage(2 * j + 1), voltage(2 * j + 2));
            rk4_step_from_k1(&plant, tj, h, [mid, end], &k1, &mut state);
            let (m1, md1) = plant.measured(&state);
            let (mut s1, mut s2) = (state[idx::S1], state[idx::S2]);
            filter.advance(&mut s1, &mut s2, [m0, h * md0, m1, h * md1]);
            state[idx::S1] = s1;
            state[idx::S2] = s2;
        }
        state[idx::V] = voltage(2 * config.substeps).0;
        // `v·0` is NaN exactly for a non-finite `v`: one test for the whole state.
        if state.iter().fold(0.0, |acc, v| acc + v * 0.0).is_nan() {
            return Err(Error::Diverged { t: t + dt });
        }
        if state[idx::X] < x_lo || state[idx::X] > x_hi {
            return Err(Error::Config(format!(
                "at t = {:.6} s the actuator tip reached x = {:.1} um, outside the fourbar's range [{:.1}, {:.1}] um; reduce the amplitude",
                t + dt,
                state[idx::X] * 1e6,
                x_lo * 1e6,
                x_hi * 1e6
            )));
        }
        Ok(row)
    };
    // The log's 16 columns of n samples are fresh memory whose first touch costs a page fault
    // per 4 KiB (on a VM, as much as the simulation itself). A helper thread touches the pages a
    // block of rows ahead of the simulation and hands each block over; the values written are
    // the same whatever the timing, and on one core the work is merely serialised.
    let mut columns: Vec<Vec<f64>> = COLUMNS.iter().map(|_| vec![0.0; n]).collect();
    let mut failure = None;
    std::thread::scope(|scope| {
        let (ready, blocks) = std::sync::mpsc::channel::<Vec<&mut [f64]>>();
        let mut pieces: Vec<_> = columns.iter_mut().map(|c| c.chunks_mut(LOG_BLOCK_ROWS)).collect();
        let groups: Vec<Vec<&mut [f64]>> = (0..n.div_ceil(LOG_BLOCK_ROWS))
            .map(|_| pieces.iter_mut().filter_map(|p| p.next()).collect())
            .collect();
        scope.spawn(move || {
            for mut group in groups {
                for piece in group.iter_mut() {
                    // One write per page (512 f64) is enough to fault it in.
                    for v in piece.iter_mut().step_by(512) {
                        *v = 0.0;
                    }
                }
                if ready.send(group).is_err() {
                    return; // the simulation stopped early
                }
            }
        });
        let mut k = 0;
        'blocks: for mut group in blocks {
            for r in 0..group[0].len() {
                match sample(k, u[k]) {
                    Ok(row) => {
                        for (column, v) in group.iter_mut().zip(row) {
                            column[r] = v;
                        }
                    }
                    Err(e) => {
                        failure = Some(e);
                        break 'blocks;
                    }
                }
                if k % report_every == 0 {
                    progress(k as f64 / n as f64);
                }
                k += 1;
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    let mut log = Log::from_columns(&COLUMNS, columns);
    progress(1.0);
    log.metadata = json!({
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
        "samples": n,
        "substeps": config.substeps,
        "integrator": "classical RK4, fixed step, zero-order-hold input",
        "output_unit": preset.output_unit(),
        "columns": column_descriptions(preset),
    });
    Ok(log)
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
    use proptest::prelude::*;

    #[test]
    fn round_half_away_matches_f64_round_at_the_edges() {
        for v in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.49999999999999994,
            -0.49999999999999994,
            0.3,
            -0.3,
            4503599627370495.5,
            -4503599627370495.5,
            4503599627370496.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ] {
            assert_eq!(round_half_away(v).to_bits(), v.round().to_bits(), "{v}");
        }
        assert!(round_half_away(f64::NAN).is_nan());
    }

    proptest! {
        #[test]
        fn round_half_away_is_f64_round(v in proptest::num::f64::ANY) {
            prop_assume!(!v.is_nan());
            prop_assert_eq!(round_half_away(v).to_bits(), v.round().to_bits());
        }

        #[test]
        fn round_half_away_is_f64_round_near_halves(k in -1_000_000i64..1_000_000, d in -2i64..=2) {
            let v = f64::from_bits((k as f64 + 0.5).to_bits().wrapping_add(d as u64));
            prop_assert_eq!(round_half_away(v).to_bits(), v.round().to_bits());
        }
    }
}
