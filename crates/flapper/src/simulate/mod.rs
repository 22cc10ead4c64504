//! Running the virtual flapper: excitation → amplifier → plant → sensors → A/D, sample by sample.
//!
//! The drive `u_k` (D/A output, V) is held over `[t_k, t_{k+1})` (zero-order hold) and the plant
//! is integrated over the interval by `substeps` RK4 steps. Three linear parts, much faster than
//! the mechanics, are advanced exactly instead of by RK4 (whose stability and phase error would
//! otherwise bound the step): the first-order amplifier, whose held input makes its output an
//! exponential known in closed form; the output sensor's low-pass filter and the lift sensor's
//! beam (about 1 kHz, `ωh ≈ 0.6` at 10 kHz), each advanced over a substep by its exact response
//! to the cubic Hermite interpolants of its inputs from their values and rates at the substep's
//! ends (see `plant::SensorFilter` and `plant::LiftSensorStep`; at one substep the beam's
//! reading is within 1 % of a 16-substep run where RK4 on the beam was 12 % off). The sample
//! `y_k` is read at `t_k`, before `u_k` acts (a strictly proper sampled system, as an A/D
//! converter sees it):
//!
//! ```text
//! y_k = ADC( gain · Q_res( s₁(t_k) + n_k ) ) / gain
//! ```
//!
//! where `s₁` is the sensor's filter output, `n_k` white Gaussian noise, `Q_res` rounding to the
//! sensor's resolution and `ADC` rounding to the converter's step `2·range/2^bits` with clipping
//! to its range. The noise generator is seeded from the same seed as the excitation (a different
//! stream), so a run is a pure function of (preset, configuration).
//!
//! ## How the work is laid out (speed)
//!
//! Each RK4 stage of the mechanics needs the previous stage's result, along several chains of
//! dependent arithmetic of about the same length: through `ẋ` to `φ̇` and the wing's drag table,
//! through `x` to the fourbar's table and the inverse of the mass matrix, through `ẋ` to the
//! damping forces. Shortening one of them alone changes nothing measurable (the others bound the
//! stage: measured by cutting each out in turn), and the stage's ~180 instructions keep the
//! core's arithmetic ports busy besides; so the run is split by what feeds back, and what does
//! not feed back leaves the mechanics' core:
//!
//! - a mechanics thread integrates the mechanical states `(x, ẋ, z, ż, h)` and writes per sample
//!   a record of what the rest needs (the logged mechanical values, and at each substep's start
//!   `φ̇`, `φ̈`, the measured quantity and its rate);
//! - a sensor thread runs what only listens — the output sensor's filter, the wing's lift and
//!   angle of attack, the lift sensor, noise, resolution and A/D — and writes the rows;
//! - the calling thread prepares the plant and the drive, then hands completed blocks of rows
//!   to the [`RowSink`] of [`simulate_to`] and reports progress; for [`simulate`]'s in-memory
//!   log, a helper makes the log's fresh pages resident (`MADV_POPULATE_WRITE`) ahead of the
//!   writer, from the start of the run.
//!
//! Each thread does the arithmetic a single thread would, in the same order, so the result is
//! the same bit for bit whatever the timing or the number of cores. The hot loops are compiled a
//! second time with fused multiply-add instructions and chosen at run time; the code uses
//! `mul_add`, which is correctly rounded with or without the instruction, so the bits do not
//! depend on the CPU either.

use crate::Compiled;
use crate::error::{Error, Result};
use crate::excitation::{Excitation, ExcitationKind};
use crate::log::Log;
use crate::plant::{
    AnyTables, DecayTable, LiftSensorState, LiftSensorStep, MECHANICAL_STATES, MechanicalState, Plant,
    PlantTables, SensorFilter, WingLoad, idx,
};
use crate::preset::Preset;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use serde_json::json;
use std::sync::mpsc::{Receiver, Sender};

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

/// Rows per block of the log made resident by the page-populating thread (64 KiB a column).
const LOG_BLOCK_ROWS: usize = 8192;

/// Rows per block handed to a [`RowSink`] (256 KiB for the 16 columns: the blocks in flight
/// stay in the cache between the sensor thread and the sink), and the blocks in flight.
const SINK_BLOCK_ROWS: usize = 2048;
const SINK_BLOCKS: usize = 3;

/// Record blocks queued between the mechanics and the sensors.
const RECORD_BLOCKS_IN_FLIGHT: usize = 4;

/// Samples per block handed from the mechanics to the sensor thread (large enough that the
/// hand-over, which may wake a sleeping thread, is rare; small enough to stay in cache).
const BLOCK_SAMPLES: usize = 2048;

/// One sample's record, from the mechanics to the sensors: the logged mechanical values at
/// `t_k`, then per substep `φ̇` and `φ̈` (what drives the lift sensor) and the measured quantity
/// and its rate (what drives the output sensor's filter), at the substep's start.
mod record {
    pub const X: usize = 0;
    pub const Z: usize = 1;
    pub const V: usize = 2;
    pub const H: usize = 3;
    pub const PHI: usize = 4;
    pub const DRAG: usize = 5;
    pub const FORCE: usize = 6;
    /// First of the per-substep blocks.
    pub const STAGES: usize = 7;
    /// In a per-substep block.
    pub const PHIDOT: usize = 0;
    pub const PHIDDOT: usize = 1;
    pub const MEASURED: usize = 2;
    pub const MEASURED_RATE: usize = 3;
    /// Values per substep block.
    pub const PER_SUBSTEP: usize = 4;

    /// Values per sample.
    pub fn stride(substeps: usize) -> usize {
        STAGES + PER_SUBSTEP * substeps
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

/// One classical RK4 step of the mechanics (as [`crate::integrator::rk4_step`], with fused
/// multiply-adds) with the first stage's derivative `k1` given and the amplifier output
/// `(V, V̇)` at the middle and the end of the step. By value: the states live in registers.
#[inline(always)]
fn rk4_mechanics<const LINEAR_ACTUATOR: bool>(
    plant: &Plant,
    tables: &impl PlantTables,
    (t, h): (f64, f64),
    [mid, end]: [(f64, f64); 2],
    k1: MechanicalState,
    x: MechanicalState,
) -> MechanicalState {
    // With the linear actuator the hysteresis state's derivative is 0: its lane is `x` itself.
    let fixed = |i: usize| LINEAR_ACTUATOR && i == idx::H;
    let step = |k: &MechanicalState, c: f64| -> MechanicalState {
        std::array::from_fn(|i| if fixed(i) { x[i] } else { c.mul_add(k[i], x[i]) })
    };
    let (k2, _) =
        plant.mechanics_with::<LINEAR_ACTUATOR>(tables, t + 0.5 * h, mid.0, mid.1, step(&k1, 0.5 * h));
    let (k3, _) =
        plant.mechanics_with::<LINEAR_ACTUATOR>(tables, t + 0.5 * h, mid.0, mid.1, step(&k2, 0.5 * h));
    let (k4, _) = plant.mechanics_with::<LINEAR_ACTUATOR>(tables, t + h, end.0, end.1, step(&k3, h));
    std::array::from_fn(|i| {
        if fixed(i) {
            return x[i];
        }
        (h / 6.0).mul_add(2.0f64.mul_add(k3[i], 2.0f64.mul_add(k2[i], k1[i])) + k4[i], x[i])
    })
}

/// `v` rounded to the nearest integer, ties away from zero: `f64::round` without the libm call
/// (the baseline x86-64 target has no rounding instruction) and without a branch on the
/// fraction, which the sensor noise makes unpredictable. Exact: `v − trunc(v)` is exact.
#[inline(always)]
fn round_half_away(v: f64) -> f64 {
    // |v| ≥ 2^52 is an integer already (and NaN/∞ pass through).
    if v.is_nan() || v.abs() >= 4_503_599_627_370_496.0 {
        return v;
    }
    let t = v as i64 as f64;
    let away = if (v - t).abs() >= 0.5 { 1.0 } else { 0.0 };
    (t.abs() + away).copysign(v)
}

/// Quantises `v` to multiples of `step` (no-op for `step == 0`). With `ROUNDING_INSTRUCTION`
/// (code compiled where SSE4.1 is enabled) `f64::round` becomes a rounding instruction and is
/// used; otherwise [`round_half_away`], which gives the same bits (tested below). Measured on the
/// sensor thread: 15 % less time with the instruction than with the conversions to an integer
/// and back.
#[inline(always)]
fn quantise<const ROUNDING_INSTRUCTION: bool>(v: f64, step: f64) -> f64 {
    if step > 0.0 {
        let r = v / step;
        (if ROUNDING_INSTRUCTION { r.round() } else { round_half_away(r) }) * step
    } else {
        v
    }
}

/// The output sensor's reading chain after its filter: noise, resolution, A/D.
struct Readout {
    noise_rms: f64,
    resolution: f64,
    gain: f64,
    /// A/D step and range (V).
    adc: Option<(f64, f64)>,
}

impl Readout {
    #[inline(always)]
    fn read<const ROUNDING_INSTRUCTION: bool>(&self, clean: f64, rng: &mut Xoshiro256PlusPlus) -> f64 {
        let mut y = clean;
        if self.noise_rms > 0.0 {
            let w: f64 = StandardNormal.sample(rng);
            y += self.noise_rms * w;
        }
        y = quantise::<ROUNDING_INSTRUCTION>(y, self.resolution);
        if let Some((step, range)) = self.adc {
            let volts = (self.gain * y).clamp(-range, range);
            y = quantise::<ROUNDING_INSTRUCTION>(volts, step) / self.gain;
        }
        y
    }
}

/// A failure and the sample at which it happened.
type Failure = (usize, Error);

/// A block of records from the mechanics: first sample, number of samples, values.
type RecordBlock = (usize, usize, Vec<f64>);

/// A block of the log's rows completed by the sensor thread: first row, number of rows, and the
/// block itself (one vector per column) when the rows go to a [`RowSink`].
type DoneRows = (usize, usize, Option<Vec<Vec<f64>>>);

/// Where the sensor thread writes the log's rows.
enum Rows<'log> {
    /// Into the log's own columns, `LOG_BLOCK_ROWS` rows at a time and in order, made resident
    /// by the page-populating thread (the `u` column's pieces are empty: it is the drive itself).
    Log { resident: Receiver<Vec<&'log mut [f64]>>, current: Vec<&'log mut [f64]> },
    /// Into reused blocks of `SINK_BLOCK_ROWS` rows, which stay in the cache until the calling
    /// thread has given them to the sink.
    Blocks { pool: Receiver<Vec<Vec<f64>>>, current: Option<Vec<Vec<f64>>> },
}

impl Rows<'_> {
    fn rows_per_block(&self) -> usize {
        match self {
            Rows::Log { .. } => LOG_BLOCK_ROWS,
            Rows::Blocks { .. } => SINK_BLOCK_ROWS,
        }
    }

    /// Takes the next block to write; `false` when the run is stopping.
    fn next_block(&mut self) -> bool {
        match self {
            Rows::Log { resident, current } => resident.recv().map(|block| *current = block).is_ok(),
            Rows::Blocks { pool, current } => pool.recv().map(|block| *current = Some(block)).is_ok(),
        }
    }

    /// Hands over the current block, whose first `count` rows (from row `first` of the log) are
    /// written; `false` when the run is stopping.
    fn hand_over(&mut self, first: usize, count: usize, done: &Sender<DoneRows>) -> bool {
        let block = match self {
            Rows::Log { .. } => {
                // Orders the streaming stores before the message (and anything after it).
                #[cfg(target_arch = "x86_64")]
                // SAFETY: a store fence has no preconditions.
                unsafe {
                    std::arch::x86_64::_mm_sfence()
                };
                None
            }
            Rows::Blocks { current, .. } => current.take(),
        };
        done.send((first, count, block)).is_ok()
    }

    /// Writes `lines[c][..filled]` into rows `start..start + filled` of the current block.
    #[inline(always)]
    fn write_lines(&mut self, start: usize, filled: usize, lines: &[[f64; 8]; COLUMNS.len()]) {
        match self {
            Rows::Log { current, .. } => {
                for (column, line) in current.iter_mut().zip(lines) {
                    let Some(dst) = column.get_mut(start..start + filled) else { continue };
                    stream_line(dst, line);
                }
            }
            Rows::Blocks { current: Some(block), .. } => {
                for (column, line) in block.iter_mut().zip(lines) {
                    column[start..start + filled].copy_from_slice(&line[..filled]);
                }
            }
            Rows::Blocks { current: None, .. } => {}
        }
    }
}

/// Copies `line[..dst.len()]` to `dst`, a whole 64-byte line by non-temporal (streaming)
/// stores where it can: the log is far larger than the caches and is not read again while the
/// run lasts, and a streaming store does not first read the line from memory, which halves the
/// memory traffic of writing it (measured: the log's writes were 40 % of the sensor thread).
#[inline(always)]
fn stream_line(dst: &mut [f64], line: &[f64; 8]) {
    #[cfg(target_arch = "x86_64")]
    if dst.len() == 8 && (dst.as_ptr() as usize).is_multiple_of(16) {
        use std::arch::x86_64::{_mm_loadu_pd, _mm_stream_pd};
        for pair in 0..4 {
            // SAFETY: `dst` holds 8 values and is 16-byte aligned (checked), so each pair is an
            // aligned, in-bounds 16-byte store; the source is a local array.
            unsafe {
                _mm_stream_pd(dst.as_mut_ptr().add(2 * pair), _mm_loadu_pd(line.as_ptr().add(2 * pair)))
            };
        }
        return;
    }
    dst.copy_from_slice(&line[..dst.len()]);
}

/// What the sensor thread works with.
struct SensorWork<'a, 'log> {
    config: &'a SimulationConfig,
    /// Record blocks from the mechanics, and the way back for the emptied buffers.
    blocks: Receiver<RecordBlock>,
    spare: Sender<Vec<f64>>,
    /// Where the rows go, and where completed blocks are announced.
    rows: Rows<'log>,
    done: Sender<DoneRows>,
}

/// The sensors and the log, in their own thread: the wing's lift and angle of attack, the lift
/// sensor, noise, resolution and A/D of the output, and the rows of the log, from the records
/// the mechanics hand over block by block. Nothing here can fail: every part is a linear
/// system advanced exactly, or a reading, driven by finite mechanics (whose thread checks them).
fn run_sensors(listened: Listened<'_>, work: SensorWork<'_, '_>, compiled: Compiled) {
    #[cfg(target_arch = "x86_64")]
    if compiled.fma() {
        let Listened { plant, readout, filter, lift_step, drive } = listened;
        // SAFETY: the CPU has the feature the function is compiled for.
        return unsafe { run_sensors_fma(plant, readout, filter, lift_step, drive, work) };
    }
    run_sensors_specialised::<false>(listened, work)
}

/// What the sensor thread reads besides the records: the plant, the output's reading chain, the
/// exact steps of the output filter and of the lift sensor, and the drive (the log's `u`).
struct Listened<'a> {
    plant: &'a Plant,
    readout: &'a Readout,
    filter: &'a SensorFilter,
    lift_step: &'a Option<LiftSensorStep>,
    drive: &'a [f64],
}

/// [`run_sensors`] with fused multiply-add instructions (see [`Mechanics::run_block_fma`]),
/// and the rounding instruction of SSE4.1, which `fma` implies (every CPU with FMA has it).
/// What the sensors only read comes as separate arguments, not in a struct: the compiler then
/// knows that the rows written cannot change it, and keeps its values instead of loading them
/// again after every store (39 instructions a sample fewer).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma,sse4.1")]
fn run_sensors_fma(
    plant: &Plant,
    readout: &Readout,
    filter: &SensorFilter,
    lift_step: &Option<LiftSensorStep>,
    drive: &[f64],
    work: SensorWork<'_, '_>,
) {
    run_sensors_specialised::<true>(Listened { plant, readout, filter, lift_step, drive }, work)
}

/// The sensors with the plant's tables looked up directly where the configuration allows.
#[inline(always)]
fn run_sensors_specialised<const ROUNDING_INSTRUCTION: bool>(
    listened: Listened<'_>,
    work: SensorWork<'_, '_>,
) {
    let plant = listened.plant;
    match plant.direct_tables() {
        Some(tables) => run_sensors_body::<ROUNDING_INSTRUCTION>(listened, work, &tables),
        None => run_sensors_body::<ROUNDING_INSTRUCTION>(listened, work, &AnyTables(plant)),
    }
}

#[inline(always)]
fn run_sensors_body<const ROUNDING_INSTRUCTION: bool>(
    listened: Listened<'_>,
    work: SensorWork<'_, '_>,
    tables: &impl PlantTables,
) {
    let Listened { plant, readout, filter, lift_step, drive } = listened;
    let lift_step = lift_step.as_ref();
    let SensorWork { config, blocks, spare, mut rows, done } = work;
    let dt = 1.0 / config.fs_hz;
    let h = dt / config.substeps as f64;
    let stride = record::stride(config.substeps);
    let mut noise_rng = Xoshiro256PlusPlus::seed_from_u64(config.seed ^ 0x6a09_e667_f3bc_c908);
    let mut lift_rng = Xoshiro256PlusPlus::seed_from_u64(config.seed ^ 0xbb67_ae85_84ca_a73b);
    let lift_noise = plant.lift_sensor_noise();
    let rest = plant.rest_state();
    let mut q: LiftSensorState = [rest[idx::Q], rest[idx::QD]];
    // The output sensor's filter, and the measured quantity and rate at the last substep start.
    let (mut s1, mut s2) = (rest[idx::S1], rest[idx::S2]);
    let mut measured_before: Option<(f64, f64)> = None;
    // The wing's load at the last substep start (the lift sensor's step starts there).
    let mut load_before: Option<WingLoad> = None;
    let per_block = rows.rows_per_block();
    // The block being written holds rows `block_start..end`; none before the first row.
    let (mut block_start, mut end, mut started) = (0, 0, false);
    let mut lines = RowLines { lines: [[0.0; 8]; COLUMNS.len()], start: 0 };
    let mut filled = 0;
    for (first, count, records) in blocks {
        for (r, rec) in records.chunks_exact(stride).take(count).enumerate() {
            let k = first + r;
            if !started || k >= block_start + per_block {
                if started {
                    lines.flush(&mut rows, &mut filled);
                    if !rows.hand_over(block_start, k - block_start, &done) {
                        return;
                    }
                }
                if !rows.next_block() {
                    return;
                }
                (block_start, started) = (k, true);
            }
            end = k + 1;
            let t = k as f64 * dt;
            let (head, substeps) = rec.split_at(record::STAGES);
            let (substeps, _) = substeps.as_chunks::<{ record::PER_SUBSTEP }>();
            // The filter and the lift sensor over the substeps up to `t_k` give their outputs at
            // `t_k`; the later substeps advance them towards `t_{k+1}`.
            let (mut clean, mut start, mut lift_reading) = (s1, WingLoad::default(), 0.0);
            for (j, stages) in substeps.iter().enumerate() {
                let now = (stages[record::MEASURED], stages[record::MEASURED_RATE]);
                if let Some((m0, md0)) = measured_before {
                    filter.advance(&mut s1, &mut s2, [m0, h * md0, now.0, h * now.1]);
                }
                measured_before = Some(now);
                let tj = t + j as f64 * h;
                let load = plant.wing_load_with(tables, tj, stages[record::PHIDOT], stages[record::PHIDDOT]);
                if let (Some(step), Some(b)) = (lift_step, &load_before) {
                    let l = &load;
                    step.advance(
                        &mut q,
                        [
                            b.lift,
                            h * b.lift_rate,
                            l.lift,
                            h * l.lift_rate,
                            b.z_w,
                            h * b.zd_w,
                            l.z_w,
                            h * l.zd_w,
                        ],
                    );
                }
                load_before = Some(load);
                if j == 0 {
                    (clean, start) = (s1, load);
                    lift_reading = lift_step.map_or(0.0, |step| step.reading(&q, load.z_w));
                }
            }
            let y = readout.read::<ROUNDING_INSTRUCTION>(clean, &mut noise_rng);
            if lift_noise > 0.0 {
                let w: f64 = StandardNormal.sample(&mut lift_rng);
                lift_reading += lift_noise * w;
            }
            let (x, z) = (head[record::X], head[record::Z]);
            let row = [
                t,
                drive[k],
                y,
                clean,
                x,
                x + z,
                z,
                head[record::PHI],
                substeps[0][record::PHIDOT],
                start.alpha,
                head[record::DRAG],
                start.lift,
                lift_reading,
                head[record::V],
                head[record::FORCE],
                head[record::H],
            ];
            if filled == 0 {
                lines.start = k - block_start;
            }
            for (line, v) in lines.lines.iter_mut().zip(row) {
                line[filled & 7] = v;
            }
            filled += 1;
            if filled == 8 {
                lines.flush(&mut rows, &mut filled);
            }
        }
        // The mechanics may have finished (and dropped the way back) with blocks still queued.
        let _ = spare.send(records);
    }
    if started {
        lines.flush(&mut rows, &mut filled);
        rows.hand_over(block_start, end - block_start, &done);
    }
}

/// Rows of the log gathered eight at a time, so that each column receives whole 64-byte lines
/// (see [`stream_line`]). The row count is the caller's local variable, so that placing a value
/// is one store with the count in a register.
struct RowLines {
    lines: [[f64; 8]; COLUMNS.len()],
    /// The row index (in the block) of the first gathered row.
    start: usize,
}

impl RowLines {
    /// Writes the `filled` gathered rows and empties the gathering.
    #[inline(always)]
    fn flush(&self, rows: &mut Rows<'_>, filled: &mut usize) {
        if *filled > 0 {
            rows.write_lines(self.start, *filled, &self.lines);
            *filled = 0;
        }
    }
}

/// Makes the pages of `piece` resident (`MADV_POPULATE_WRITE`, one call instead of a page
/// fault per 4 KiB), or touches one value per page where that is not available. The values
/// (zeros) are unchanged.
fn make_resident(piece: &mut [f64]) {
    #[cfg(target_os = "linux")]
    {
        const PAGE: usize = 4096;
        let start = piece.as_mut_ptr() as usize;
        let end = start + std::mem::size_of_val(piece);
        let (first_page, last_page) = (start.next_multiple_of(PAGE), end & !(PAGE - 1));
        if last_page > first_page {
            // SAFETY: the range lies inside `piece`, which is borrowed mutably here; populating
            // pages leaves their contents as they are.
            let done = unsafe {
                libc::madvise(
                    first_page as *mut libc::c_void,
                    last_page - first_page,
                    libc::MADV_POPULATE_WRITE,
                )
            } == 0;
            if done {
                // The partial pages at either end.
                if let (Some(a), Some(b)) = (piece.first().copied(), piece.last().copied()) {
                    piece[0] = a;
                    let last = piece.len() - 1;
                    piece[last] = b;
                }
                return;
            }
        }
    }
    for v in piece.iter_mut().step_by(512) {
        *v = 0.0;
    }
}

/// What the mechanics carry from one sample to the next.
struct Carried {
    mechanical: MechanicalState,
    /// Amplifier output (V).
    v: f64,
}

/// The mechanics, integrated sample by sample.
struct Mechanics<'a> {
    plant: &'a Plant,
    decay: &'a DecayTable,
    dt: f64,
    h: f64,
    substeps: usize,
    stride: usize,
    x_range: (f64, f64),
    compiled: Compiled,
}

impl Mechanics<'_> {
    /// Advances `carried` over the samples `first..first + u.len()` (drive `u`), writing each
    /// sample's record; on failure, the failing sample's index (its record is complete).
    fn run_block(
        &self,
        first: usize,
        u: &[f64],
        records: &mut [f64],
        carried: &mut Carried,
    ) -> std::result::Result<(), Failure> {
        #[cfg(target_arch = "x86_64")]
        if self.compiled.fma() {
            // SAFETY: the CPU has the feature the function is compiled for.
            return unsafe { self.run_block_fma(self.plant, self.decay, first, u, records, carried) };
        }
        self.run_block_specialised(self.plant, self.decay, first, u, records, carried)
    }

    /// [`Mechanics::run_block`] compiled with fused multiply-add instructions (the arithmetic
    /// uses `mul_add` throughout, which is correctly rounded either way: the same bits, faster).
    /// The plant and the decay table are arguments, not only fields of `self`: as arguments the
    /// compiler knows that the records written cannot change them, and does not load their
    /// coefficients again after every store (52 instructions a sample fewer).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    fn run_block_fma(
        &self,
        plant: &Plant,
        decay: &DecayTable,
        first: usize,
        u: &[f64],
        records: &mut [f64],
        carried: &mut Carried,
    ) -> std::result::Result<(), Failure> {
        self.run_block_specialised(plant, decay, first, u, records, carried)
    }

    /// The block with the plant's tables looked up directly where the configuration allows.
    #[inline(always)]
    fn run_block_specialised(
        &self,
        plant: &Plant,
        decay: &DecayTable,
        first: usize,
        u: &[f64],
        records: &mut [f64],
        carried: &mut Carried,
    ) -> std::result::Result<(), Failure> {
        match (plant.direct_tables(), plant.linear_actuator()) {
            (Some(tables), true) => {
                self.run_block_body::<true>(plant, decay, &tables, first, u, records, carried)
            }
            (Some(tables), false) => {
                self.run_block_body::<false>(plant, decay, &tables, first, u, records, carried)
            }
            // The uncommon configurations keep one copy of the loop.
            (None, _) => {
                self.run_block_body::<false>(plant, decay, &AnyTables(plant), first, u, records, carried)
            }
        }
    }

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn run_block_body<const LINEAR_ACTUATOR: bool>(
        &self,
        plant: &Plant,
        decay: &DecayTable,
        tables: &impl PlantTables,
        first: usize,
        u: &[f64],
        records: &mut [f64],
        carried: &mut Carried,
    ) -> std::result::Result<(), Failure> {
        let h = self.h;
        let Carried { mut mechanical, mut v } = *carried;
        let mut failure = None;
        for (r, (rec, &uk)) in records.chunks_exact_mut(self.stride).zip(u).enumerate() {
            let k = first + r;
            let t = k as f64 * self.dt;
            let (omega, target) = plant.amplifier(uk);
            let v0 = v;
            // The amplifier output at the stage times j·h/2 (exact, see `plant::Drive`).
            let voltage = |j: usize| decay.voltage(omega, v0, target, j);
            let (head, substeps) = rec.split_at_mut(record::STAGES);
            let (substeps, _) = substeps.as_chunks_mut::<{ record::PER_SUBSTEP }>();
            head[record::X] = mechanical[idx::X];
            head[record::Z] = mechanical[idx::Z];
            head[record::V] = v;
            head[record::H] = mechanical[idx::H];
            for (j, stages) in substeps.iter_mut().enumerate() {
                let tj = t + j as f64 * h;
                let (vj, vdotj) = voltage(2 * j);
                // k1 of the first RK4 stage is the derivative at the sample instant, which is
                // evaluated anyway for the logged signals.
                let (k1, start) = plant.mechanics_with::<LINEAR_ACTUATOR>(tables, tj, vj, vdotj, mechanical);
                if j == 0 {
                    head[record::PHI] = start.phi;
                    head[record::DRAG] = start.drag;
                    head[record::FORCE] = start.actuator_force;
                }
                stages[record::PHIDOT] = start.phidot;
                stages[record::PHIDDOT] = start.phiddot;
                (stages[record::MEASURED], stages[record::MEASURED_RATE]) = plant.measured(&mechanical);
                let (mid, end) = (voltage(2 * j + 1), voltage(2 * j + 2));
                mechanical =
                    rk4_mechanics::<LINEAR_ACTUATOR>(plant, tables, (tj, h), [mid, end], k1, mechanical);
            }
            v = voltage(2 * self.substeps).0;
            // `v·0` is NaN exactly for a non-finite `v`: one test for the whole state.
            if mechanical.iter().chain([&v]).fold(0.0, |acc, v| acc + v * 0.0).is_nan() {
                failure = Some((k, Error::Diverged { t: t + self.dt }));
                break;
            }
            let x = mechanical[idx::X];
            let (x_lo, x_hi) = self.x_range;
            if x < x_lo || x > x_hi {
                failure = Some((k, Error::OutOfRange { t_s: t + self.dt, x_m: x, range_m: self.x_range }));
                break;
            }
        }
        *carried = Carried { mechanical, v };
        failure.map_or(Ok(()), Err)
    }
}

/// Receives the rows of a run as they are made, in order and block by block (see
/// [`simulate_to`]): for runs too long to hold in memory, or when only some signals are kept.
pub trait RowSink {
    /// Rows `first..first + columns[0].len()` of the log; `columns[c]` is column `COLUMNS[c]`.
    /// An error stops the run, which then returns it as [`Error::Sink`].
    fn write_rows(&mut self, first: usize, columns: &[&[f64]]) -> std::io::Result<()>;
}

/// Where a run's rows go.
enum Destination<'log, 'sink> {
    /// The log's columns, in blocks made resident by the page-populating thread.
    Log(Receiver<Vec<&'log mut [f64]>>),
    /// A sink on the calling thread.
    Sink(&'sink mut dyn RowSink),
}

/// Simulates the preset under `config`; `progress` receives the completed fraction in [0, 1].
///
/// One thread integrates the mechanics (the states that feed back, whose RK4 stages are chains
/// of dependent arithmetic); a second runs the sensors that only listen (the output
/// filter, the wing's lift and angle of attack, the lift sensor, noise and A/D) and writes the
/// log; a third makes the log's memory resident ahead of it (see the module docs). The sensors
/// get the values they need in records, so the arithmetic, and every bit of the result, is the
/// same as in one thread.
pub fn simulate(preset: &Preset, config: &SimulationConfig, progress: &mut dyn FnMut(f64)) -> Result<Log> {
    simulate_compiled(preset, config, progress, Compiled::Detected)
}

/// [`simulate`] by the given compiled copy of the hot loops.
fn simulate_compiled(
    preset: &Preset,
    config: &SimulationConfig,
    progress: &mut dyn FnMut(f64),
    compiled: Compiled,
) -> Result<Log> {
    config.validate()?;
    let n = config.samples();
    // The log's columns are fresh memory whose first touch costs a page fault per 4 KiB (on a
    // VM, a third of the run). A helper thread makes them resident block by block from the
    // start, while the drive and the plant are prepared, and hands each block on to the sensor
    // thread; the values are the same whatever the timing. The `u` column is the drive itself.
    let u_column = COLUMNS.iter().position(|&c| c == "u").expect("a u column");
    let mut columns: Vec<Vec<f64>> = (0..COLUMNS.len()).map(|_| vec![0.0; n]).collect();
    let mut u = std::mem::take(&mut columns[u_column]);
    std::thread::scope(|scope| -> Result<()> {
        let (resident, log_blocks) = std::sync::mpsc::channel::<Vec<&mut [f64]>>();
        let mut pieces: Vec<_> = columns.iter_mut().map(|c| c.chunks_mut(LOG_BLOCK_ROWS)).collect();
        let groups: Vec<Vec<&mut [f64]>> = (0..n.div_ceil(LOG_BLOCK_ROWS))
            .map(|_| pieces.iter_mut().map(|p| p.next().unwrap_or_default()).collect())
            .collect();
        // The drive column first: it is lent to the helper and handed back resident.
        let (u_resident, u_ready) = std::sync::mpsc::channel::<&mut [f64]>();
        let drive: &mut [f64] = &mut u;
        scope.spawn(move || {
            make_resident(drive);
            if u_resident.send(drive).is_err() {
                return;
            }
            for mut group in groups {
                group.iter_mut().for_each(|piece| make_resident(piece));
                if resident.send(group).is_err() {
                    return; // the simulation stopped early
                }
            }
        });
        let drive =
            move || u_ready.recv().map_err(|_| Error::Config("the page-populating thread stopped".into()));
        run(preset, config, drive, Destination::Log(log_blocks), progress, compiled)
    })?;
    columns[u_column] = u;
    let mut log = Log::from_columns(&COLUMNS, columns);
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
    let mut u = vec![0.0; config.samples()];
    let u: &mut [f64] = &mut u;
    let drive = move || {
        make_resident(u);
        Ok(u)
    };
    run(preset, config, drive, Destination::Sink(sink), progress, Compiled::Detected)?;
    Ok(sidecar(preset, config))
}

/// One run: prepares the plant and the sensors' exact steps while another thread generates the
/// drive into the slice `drive` returns (both are on the critical path: nothing can start
/// before the drive's scale is known), then runs the mechanics and the sensors in two threads while this one hands
/// completed rows to the sink, if any, and reports progress.
fn run<'log>(
    preset: &Preset,
    config: &SimulationConfig,
    drive: impl FnOnce() -> Result<&'log mut [f64]> + Send,
    destination: Destination<'log, '_>,
    progress: &mut dyn FnMut(f64),
    compiled: Compiled,
) -> Result<()> {
    let n = config.samples();
    let dt = 1.0 / config.fs_hz;
    let substeps = config.substeps;
    let h = dt / substeps as f64;
    let (prepared, drive) = std::thread::scope(|scope| {
        let generated = scope.spawn(move || -> Result<&'log mut [f64]> {
            let drive = drive()?;
            config.excitation.generate_compiled(
                config.amplitude_v,
                config.fs_hz,
                config.seed,
                drive,
                compiled,
            )?;
            Ok(drive)
        });
        let prepared = Plant::new(preset).map(|plant| {
            let (filter, lift_step) = (plant.sensor_filter(h), plant.lift_sensor_step(h));
            (plant, filter, lift_step)
        });
        (prepared, generated.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
    });
    let (plant, filter, lift_step) = prepared?;
    let u: &[f64] = drive?;
    let (x_lo, x_hi) = plant.x_range();
    let rest = plant.rest_state();
    let mechanical: MechanicalState = rest[..MECHANICAL_STATES].try_into().expect("5 of 10");
    let v = rest[idx::V];
    let sensor = preset.sensor;
    let readout = Readout {
        noise_rms: sensor.noise_rms,
        resolution: sensor.resolution,
        gain: sensor.gain,
        adc: preset.adc.map(|a| (2.0 * a.range_v / 2f64.powi(a.bits as i32), a.range_v)),
    };
    let decay = plant.decay_table(h, substeps);
    let stride = record::stride(substeps);
    let mechanics =
        Mechanics { plant: &plant, decay: &decay, dt, h, substeps, stride, x_range: (x_lo, x_hi), compiled };
    let mut carried = Carried { mechanical, v };
    let (rows, mut sink, pool) = match destination {
        Destination::Log(resident) => (Rows::Log { resident, current: Vec::new() }, None, None),
        Destination::Sink(sink) => {
            let (pool, blocks) = std::sync::mpsc::channel();
            for _ in 0..SINK_BLOCKS {
                let _ = pool.send(vec![vec![0.0; SINK_BLOCK_ROWS]; COLUMNS.len()]);
            }
            (Rows::Blocks { pool: blocks, current: None }, Some(sink), Some(pool))
        }
    };
    let (full, blocks) = std::sync::mpsc::sync_channel::<RecordBlock>(RECORD_BLOCKS_IN_FLIGHT);
    let (spare, spares) = std::sync::mpsc::channel::<Vec<f64>>();
    let (done, done_rows) = std::sync::mpsc::channel::<DoneRows>();
    let listened =
        Listened { plant: &plant, readout: &readout, filter: &filter, lift_step: &lift_step, drive: u };
    let work = SensorWork { config, blocks, spare, rows, done };
    let (mechanics_failure, sink_failure) = std::thread::scope(|scope| {
        let sensors = scope.spawn(move || run_sensors(listened, work, compiled));
        let mechanics = scope.spawn(move || {
            // A fixed pool of record buffers, recycled through the sensor thread.
            let mut pool: Vec<Vec<f64>> =
                (0..RECORD_BLOCKS_IN_FLIGHT + 2).map(|_| vec![0.0; stride * BLOCK_SAMPLES]).collect();
            let mut k = 0;
            while k < n {
                let Some(mut records) = pool.pop().or_else(|| spares.recv().ok()) else { break };
                let first = k;
                let count = BLOCK_SAMPLES.min(n - k);
                if let Err((failed, e)) =
                    mechanics.run_block(first, &u[first..first + count], &mut records, &mut carried)
                {
                    // The failing sample's record is complete: the sensors take it too.
                    let _ = full.send((first, failed + 1 - first, records));
                    return Some((failed, e));
                }
                k += count;
                if full.send((first, count, records)).is_err() {
                    break; // the sensors failed
                }
            }
            None
        });
        // This thread: the sink and the progress, as blocks of rows are completed.
        let report_every = (n / 100).max(1);
        let mut sink_failure = None;
        for (first, count, block) in done_rows.iter() {
            if let (Some(block), Some(sink)) = (block, sink.as_mut()) {
                let columns: Vec<&[f64]> = block.iter().map(|c| &c[..count]).collect();
                if let Err(e) = sink.write_rows(first, &columns) {
                    sink_failure = Some((first, Error::Sink { row: first, source: e }));
                    break;
                }
                if let Some(pool) = &pool {
                    let _ = pool.send(block);
                }
            }
            let end = first + count;
            if end / report_every != first / report_every {
                progress(end as f64 / n as f64);
            }
        }
        // Closing the channels stops the other threads if the sink failed.
        drop((done_rows, pool));
        let mechanics_failure = mechanics.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        sensors.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (mechanics_failure, sink_failure)
    });
    // The first failure in time.
    if let Some((_, e)) = [mechanics_failure, sink_failure].into_iter().flatten().min_by_key(|(k, _)| *k) {
        return Err(e);
    }
    progress(1.0);
    Ok(())
}

/// The sidecar of a run: the preset and every parameter, seed, excitation, sampling, version.
fn sidecar(preset: &Preset, config: &SimulationConfig) -> serde_json::Value {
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
    use proptest::prelude::*;
    use serde_json::Value;

    /// The copy of the hot loops compiled for any x86-64 (multiply-adds by the C library's
    /// correctly rounded `fma`, rounding by integer conversions) gives the same log, bit for bit,
    /// as the copy the CPU chooses (FMA and SSE4.1 instructions where it has them), in every
    /// configuration the loops specialise: direct tables with the linear or the nonlinear
    /// actuator, the prescribed wing (general lookups), several substeps, the actuator bench.
    #[test]
    fn both_compiled_copies_give_the_same_bits() {
        use crate::preset::{BoucWen, WingRotation};
        let hmf = Preset::builtin("hmf-2011").unwrap();
        let mut nonlinear = hmf.clone();
        nonlinear.plant.hysteresis = Some(BoucWen { a: 0.1, beta_per_v: 0.03, gamma_per_v: 0.01 });
        nonlinear.plant.softening = Some(0.3);
        nonlinear.plant.force_saturation = Some(0.05);
        let mut prescribed = hmf.clone();
        prescribed.plant.wing_rotation = WingRotation::Prescribed { frequency_hz: 100.0, phase_rad: 0.3 };
        let bench = Preset::builtin("actuator-bench").unwrap();
        let cases = [
            ("hmf-2011 noise", &hmf, ExcitationKind::Noise, 1),
            ("hmf-2011 noise, 3 substeps", &hmf, ExcitationKind::Noise, 3),
            ("nonlinear actuator, sine", &nonlinear, ExcitationKind::Sine, 1),
            ("prescribed wing, chirp", &prescribed, ExcitationKind::Chirp, 2),
            ("actuator bench, noise", &bench, ExcitationKind::Noise, 1),
        ];
        for (label, preset, kind, substeps) in cases {
            let mut config = SimulationConfig::for_kind(preset, kind);
            config.duration_s = 0.15;
            config.substeps = substeps;
            let detected = simulate_compiled(preset, &config, &mut |_| {}, Compiled::Detected).unwrap();
            let baseline = simulate_compiled(preset, &config, &mut |_| {}, Compiled::Baseline).unwrap();
            for name in COLUMNS {
                let (a, b) = (detected.column(name).unwrap(), baseline.column(name).unwrap());
                let differing = a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits());
                assert_eq!(differing, None, "{label}: column {name} differs at row {differing:?}");
            }
        }
    }

    /// Over several record and log blocks and a partial last group of rows, two runs give the
    /// same log bit for bit (the threads' timing does not enter), and every row is written.
    #[test]
    fn runs_across_blocks_are_identical_and_complete() {
        let preset = Preset::builtin("hmf-2011").unwrap();
        let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Noise);
        config.duration_s = (3 * LOG_BLOCK_ROWS + 5) as f64 / config.fs_hz;
        let (a, b) = (
            simulate(&preset, &config, &mut |_| {}).unwrap(),
            simulate(&preset, &config, &mut |_| {}).unwrap(),
        );
        assert_eq!(a.len(), 3 * LOG_BLOCK_ROWS + 5);
        assert_eq!(a, b);
        let t = a.column("t").unwrap();
        let dt = 1.0 / config.fs_hz;
        assert!(t.iter().enumerate().all(|(k, &t)| t == k as f64 * dt), "every row written");
        let y = a.column("y_clean").unwrap();
        assert!(y[y.len() - 3..].iter().all(|v| *v != 0.0), "the last rows are written");
    }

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
        config.duration_s = (3 * SINK_BLOCK_ROWS + 5) as f64 / config.fs_hz;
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
                assert_eq!(row, SINK_BLOCK_ROWS);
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
