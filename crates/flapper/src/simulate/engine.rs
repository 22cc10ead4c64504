//! The engine: [`super::reference`]'s arithmetic, laid out for speed.
//!
//! The run is split by what feeds back. The mechanical states `(x, ẋ, z, ż, h)` are a chain: each
//! RK4 stage needs the previous one. Everything else only listens to them — the output sensor's
//! filter, the wing's lift and angle of attack, the lift sensor, noise, resolution, A/D — and the
//! sink only takes rows. So three threads work in a pipeline:
//!
//! - the mechanics thread integrates the mechanical states and writes, per sample, a record of
//!   what the rest needs: the logged mechanical values at `t_k`, and at each substep's start
//!   `φ̇`, `φ̈`, the measured quantity and its rate (see [`record`]);
//! - the sensor thread turns the records into rows, in blocks;
//! - the calling thread hands the blocks to the [`RowSink`] and reports progress; before that it
//!   prepares the plant while a helper generates the drive.
//!
//! Each thread does the reference's arithmetic in the reference's order, so the rows are the
//! same bit for bit whatever the timing or the number of cores (tested below against
//! [`super::simulate_reference`]). Two things differ from the reference only in how the
//! compiler sees the code, not in the arithmetic:
//!
//! - the two threads' loops are compiled a second time with fused multiply-add instructions
//!   (and SSE4.1's rounding), chosen at run time: `mul_add` is correctly rounded with or without
//!   the instruction, but without it each one is a call into the C library;
//! - the loops are specialised for the usual configuration (exact fourbar and quasi-static wing
//!   looked up straight from their tables; with the linear actuator, its nonlinear terms, which
//!   are then exactly nothing, left out), so the plant's configuration is not matched in every
//!   RK4 stage.

use super::{COLUMNS, Readout, RowSink, SimulationConfig, gaussian, noise_streams};
use crate::Compiled;
use crate::error::{Error, Result};
use crate::plant::{
    AnyTables, DecayTable, LiftSensorState, LiftSensorStep, MECHANICAL_STATES, MechanicalState, Plant,
    PlantTables, SensorFilter, WingLoad, idx,
};
use crate::preset::Preset;
use std::sync::mpsc::{Receiver, Sender};

/// Rows per block handed to the [`RowSink`] (256 KiB for the 16 columns: the blocks in flight
/// stay in the cache between the sensor thread and the sink), and the blocks in flight.
pub(super) const SINK_BLOCK_ROWS: usize = 2048;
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

/// A failure and the sample at which it happened.
type Failure = (usize, Error);

/// A block of records from the mechanics: first sample, number of samples, values.
type RecordBlock = (usize, usize, Vec<f64>);

/// `SINK_BLOCK_ROWS` rows, one array per column (of fixed length, so that writing a row checks
/// its index once, not once a column). Each array is one cache line longer than the rows: with
/// columns exactly 16 KiB apart, a row's 16 values would all fall in one set of the L1 cache,
/// which holds 8 lines of a set.
type Rows = Box<[[f64; SINK_BLOCK_ROWS + 8]]>;

/// A block of rows completed by the sensor thread: first row, number of rows, the rows.
type RowBlock = (usize, usize, Rows);

/// Runs the preset under `config` (validated), giving the rows to `sink` block by block.
pub(super) fn run(
    preset: &Preset,
    config: &SimulationConfig,
    sink: &mut dyn RowSink,
    progress: &mut dyn FnMut(f64),
    compiled: Compiled,
) -> Result<()> {
    let n = config.samples();
    let dt = 1.0 / config.fs_hz;
    let substeps = config.substeps;
    let h = dt / substeps as f64;
    // Nothing can start before the drive is known (the noise is scaled to its RMS over the whole
    // record): the plant and the sensors' exact steps are prepared beside it.
    let mut u = vec![0.0; n];
    let (prepared, generated) = std::thread::scope(|scope| {
        let generated = scope.spawn(|| {
            config.excitation.generate_compiled(
                config.amplitude_v,
                config.fs_hz,
                config.seed,
                &mut u,
                compiled,
            )
        });
        let prepared = Plant::new(preset).map(|plant| {
            let (filter, lift_step) = (plant.sensor_filter(h), plant.lift_sensor_step(h));
            (plant, filter, lift_step)
        });
        (prepared, generated.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
    });
    let (plant, filter, lift_step) = prepared?;
    generated?;
    let u: &[f64] = &u;
    let rest = plant.rest_state();
    let readout = Readout::new(preset);
    let decay = plant.decay_table(h, substeps);
    let stride = record::stride(substeps);
    let mechanics = Mechanics {
        plant: &plant,
        decay: &decay,
        dt,
        h,
        substeps,
        stride,
        x_range: plant.x_range(),
        compiled,
    };
    let mut carried =
        Carried { mechanical: rest[..MECHANICAL_STATES].try_into().expect("5 of 10"), v: rest[idx::V] };
    let (pool, pooled) = std::sync::mpsc::channel::<Rows>();
    for _ in 0..SINK_BLOCKS {
        let _ = pool.send(vec![[0.0; SINK_BLOCK_ROWS + 8]; COLUMNS.len()].into_boxed_slice());
    }
    let (full, blocks) = std::sync::mpsc::sync_channel::<RecordBlock>(RECORD_BLOCKS_IN_FLIGHT);
    let (spare, spares) = std::sync::mpsc::channel::<Vec<f64>>();
    let (done, done_rows) = std::sync::mpsc::channel::<RowBlock>();
    let listened =
        Listened { plant: &plant, readout: &readout, filter: &filter, lift_step: &lift_step, drive: u };
    let work = SensorWork { config, blocks, spare, pool: pooled, done };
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
                    break; // the sensors stopped
                }
            }
            None
        });
        // This thread: the sink and the progress, as blocks of rows are completed.
        let report_every = (n / 100).max(1);
        let mut sink_failure = None;
        for (first, count, block) in done_rows.iter() {
            let columns: Vec<&[f64]> = block.iter().map(|c| &c[..count]).collect();
            if let Err(e) = sink.write_rows(first, &columns) {
                sink_failure = Some((first, Error::Sink { row: first, source: e }));
                break;
            }
            let _ = pool.send(block);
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
            #[allow(unsafe_code)]
            // SAFETY: the CPU has the feature the function is compiled for.
            return unsafe { self.run_block_fma(self.plant, self.decay, first, u, records, carried) };
        }
        self.run_block_specialised(self.plant, self.decay, first, u, records, carried)
    }

    /// [`Mechanics::run_block`] compiled with fused multiply-add instructions. The plant and the
    /// decay table are arguments, not only fields of `self`: as arguments the compiler knows that
    /// the records written cannot change them, and keeps their coefficients in registers.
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
            // The amplifier output at the stage times j·h/2 (as `plant::Drive::voltage` there).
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
                // The derivative at the substep's start is RK4's first stage and gives the signals.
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
            if x < self.x_range.0 || x > self.x_range.1 {
                failure = Some((k, Error::OutOfRange { t_s: t + self.dt, x_m: x, range_m: self.x_range }));
                break;
            }
        }
        *carried = Carried { mechanical, v };
        failure.map_or(Ok(()), Err)
    }
}

/// One RK4 step of the mechanics: [`crate::integrator::rk4_step`]'s arithmetic, with the first
/// stage's derivative `k1` given and the amplifier output `(V, V̇)` at the middle and the end of
/// the step. By value: the states live in registers.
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

/// What the sensor thread reads besides the records: the plant, the output's reading chain, the
/// exact steps of the output filter and of the lift sensor, and the drive (the log's `u`).
struct Listened<'a> {
    plant: &'a Plant,
    readout: &'a Readout,
    filter: &'a SensorFilter,
    lift_step: &'a Option<LiftSensorStep>,
    drive: &'a [f64],
}

/// What the sensor thread works with.
struct SensorWork<'a> {
    config: &'a SimulationConfig,
    /// Record blocks from the mechanics, and the way back for the emptied buffers.
    blocks: Receiver<RecordBlock>,
    spare: Sender<Vec<f64>>,
    /// Empty blocks of rows, and where the completed ones go.
    pool: Receiver<Rows>,
    done: Sender<RowBlock>,
}

/// The sensors, in their own thread: the rows of the log from the records the mechanics hand
/// over block by block. Nothing here can fail: every part is a linear system advanced exactly,
/// or a reading, driven by finite mechanics (whose thread checks them).
fn run_sensors(listened: Listened<'_>, work: SensorWork<'_>, compiled: Compiled) {
    #[cfg(target_arch = "x86_64")]
    if compiled.fma() {
        let Listened { plant, readout, filter, lift_step, drive } = listened;
        #[allow(unsafe_code)]
        // SAFETY: the CPU has the feature the function is compiled for.
        return unsafe { run_sensors_fma(plant, readout, filter, lift_step, drive, work) };
    }
    run_sensors_specialised(listened, work)
}

/// [`run_sensors`] with fused multiply-add instructions, and the rounding instruction of SSE4.1,
/// which every CPU with FMA has. What the sensors only read comes as separate arguments, not in
/// a struct: the compiler then knows that the rows written cannot change it.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma,sse4.1")]
fn run_sensors_fma(
    plant: &Plant,
    readout: &Readout,
    filter: &SensorFilter,
    lift_step: &Option<LiftSensorStep>,
    drive: &[f64],
    work: SensorWork<'_>,
) {
    run_sensors_specialised(Listened { plant, readout, filter, lift_step, drive }, work)
}

/// The sensors with the plant's tables looked up directly where the configuration allows.
#[inline(always)]
fn run_sensors_specialised(listened: Listened<'_>, work: SensorWork<'_>) {
    let plant = listened.plant;
    match plant.direct_tables() {
        Some(tables) => run_sensors_body(listened, work, &tables),
        None => run_sensors_body(listened, work, &AnyTables(plant)),
    }
}

#[inline(always)]
fn run_sensors_body(listened: Listened<'_>, work: SensorWork<'_>, tables: &impl PlantTables) {
    let Listened { plant, readout, filter, lift_step, drive } = listened;
    let lift_step = lift_step.as_ref();
    let SensorWork { config, blocks, spare, pool, done } = work;
    let dt = 1.0 / config.fs_hz;
    let h = dt / config.substeps as f64;
    let stride = record::stride(config.substeps);
    let (mut output_noise, mut lift_noise) = noise_streams(config.seed);
    let lift_noise_rms = plant.lift_sensor_noise();
    let rest = plant.rest_state();
    let mut q: LiftSensorState = [rest[idx::Q], rest[idx::QD]];
    let (mut s1, mut s2) = (rest[idx::S1], rest[idx::S2]);
    // The measured quantity and rate, and the wing's load, at the last substep's start.
    let mut before: Option<((f64, f64), WingLoad)> = None;
    // The block of rows being written, and its first row.
    let mut block: Option<(usize, Rows)> = None;
    let mut end = 0;
    for (first, count, records) in blocks {
        for (r, rec) in records.chunks_exact(stride).take(count).enumerate() {
            let k = first + r;
            let t = k as f64 * dt;
            let (head, substeps) = rec.split_at(record::STAGES);
            let (substeps, _) = substeps.as_chunks::<{ record::PER_SUBSTEP }>();
            // The filter and the lift sensor over the substeps up to `t_k` give their outputs at
            // `t_k`; the later substeps advance them towards `t_{k+1}`.
            let (mut clean, mut start, mut lift_reading) = (s1, WingLoad::default(), 0.0);
            for (j, stages) in substeps.iter().enumerate() {
                let measured = (stages[record::MEASURED], stages[record::MEASURED_RATE]);
                let tj = t + j as f64 * h;
                let load = plant.wing_load_with(tables, tj, stages[record::PHIDOT], stages[record::PHIDDOT]);
                if let Some((measured_before, load_before)) = &before {
                    filter.advance_between(&mut s1, &mut s2, *measured_before, measured);
                    if let Some(step) = lift_step {
                        step.advance_between(&mut q, load_before, &load);
                    }
                }
                before = Some((measured, load));
                if j == 0 {
                    (clean, start) = (s1, load);
                    lift_reading = lift_step.map_or(0.0, |step| step.reading(&q, load.z_w));
                }
            }
            let y = readout.read(clean, &mut output_noise);
            if lift_noise_rms > 0.0 {
                lift_reading += lift_noise_rms * gaussian(&mut lift_noise);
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
            if block.is_none() {
                let Ok(columns) = pool.recv() else { return };
                block = Some((k, columns));
            }
            let Some((block_first, columns)) = &mut block else { return };
            let i = k - *block_first;
            for (column, value) in columns.iter_mut().zip(row) {
                column[i] = value;
            }
            end = k + 1;
            if i + 1 == SINK_BLOCK_ROWS {
                let (block_first, columns) = block.take().expect("the block being written");
                if done.send((block_first, SINK_BLOCK_ROWS, columns)).is_err() {
                    return;
                }
            }
        }
        // The mechanics may have finished (and dropped the way back) with blocks still queued.
        let _ = spare.send(records);
    }
    if let Some((block_first, columns)) = block {
        let _ = done.send((block_first, end - block_first, columns));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::excitation::ExcitationKind;
    use crate::log::Log;
    use crate::preset::{BoucWen, WingRotation};
    use crate::simulate::{Columns, simulate_reference};

    fn engine_log(preset: &Preset, config: &SimulationConfig, compiled: Compiled) -> Result<Log> {
        let mut columns = Columns(vec![Vec::new(); COLUMNS.len()]);
        run(preset, config, &mut columns, &mut |_| {}, compiled)?;
        Ok(Log::from_columns(&COLUMNS, columns.0))
    }

    /// The first row and column at which two logs differ in any bit.
    fn first_difference(a: &Log, b: &Log) -> Option<(usize, &'static str)> {
        COLUMNS.iter().find_map(|&name| {
            let (x, y) = (a.column(name).unwrap(), b.column(name).unwrap());
            assert_eq!(x.len(), y.len(), "column {name}");
            x.iter().zip(y).position(|(p, q)| p.to_bits() != q.to_bits()).map(|row| (row, name))
        })
    }

    /// The configurations the engine treats differently: direct tables with the linear or the
    /// nonlinear actuator, the prescribed wing (general lookups), several substeps, the actuator
    /// bench, the linear preset; each over more than one block of records and of rows.
    fn cases() -> Vec<(&'static str, Preset, SimulationConfig)> {
        let hmf = Preset::builtin("hmf-2011").unwrap();
        let mut nonlinear = hmf.clone();
        nonlinear.plant.hysteresis = Some(BoucWen { a: 0.1, beta_per_v: 0.03, gamma_per_v: 0.01 });
        nonlinear.plant.softening = Some(0.3);
        nonlinear.plant.force_saturation = Some(0.05);
        let mut prescribed = hmf.clone();
        prescribed.plant.wing_rotation = WingRotation::Prescribed { frequency_hz: 100.0, phase_rad: 0.3 };
        let bench = Preset::builtin("actuator-bench").unwrap();
        let linear = Preset::builtin("linear").unwrap();
        let rows = 2 * SINK_BLOCK_ROWS.max(BLOCK_SAMPLES) + 5;
        // (label, preset, excitation, substeps, amplitude as a fraction of the preset's)
        [
            ("hmf-2011 noise", hmf.clone(), ExcitationKind::Noise, 1, 1.0),
            ("hmf-2011 chirp, 4 substeps", hmf.clone(), ExcitationKind::Chirp, 4, 0.5),
            ("hmf-2011 sine, 3 substeps", hmf, ExcitationKind::Sine, 3, 1.0),
            ("nonlinear actuator, sine", nonlinear, ExcitationKind::Sine, 1, 1.0),
            ("prescribed wing, chirp", prescribed, ExcitationKind::Chirp, 2, 0.5),
            ("actuator bench, noise", bench, ExcitationKind::Noise, 1, 1.0),
            ("linear, multisine", linear, ExcitationKind::Multisine, 2, 1.0),
        ]
        .into_iter()
        .map(|(label, preset, kind, substeps, amplitude)| {
            let mut config = SimulationConfig::for_kind(&preset, kind);
            config.duration_s = rows as f64 / config.fs_hz;
            config.substeps = substeps;
            config.amplitude_v *= amplitude;
            (label, preset, config)
        })
        .collect()
    }

    /// The engine gives the reference's log bit for bit, by either compiled copy of its loops.
    #[test]
    fn the_engine_reproduces_the_reference_bit_for_bit() {
        for (label, preset, config) in cases() {
            let reference = simulate_reference(&preset, &config).unwrap();
            assert_eq!(reference.len(), config.samples(), "{label}");
            for compiled in [Compiled::Detected, Compiled::Baseline] {
                let engine = engine_log(&preset, &config, compiled).unwrap();
                assert_eq!(first_difference(&reference, &engine), None, "{label}, {compiled:?}");
            }
        }
    }

    /// The comparison above sees a change in the last bits: a drive larger by one part in 10¹²
    /// gives a different log.
    #[test]
    fn a_perturbed_run_differs_from_the_reference() {
        let (_, preset, config) = cases().swap_remove(0);
        let reference = simulate_reference(&preset, &config).unwrap();
        let perturbed = SimulationConfig { amplitude_v: config.amplitude_v * (1.0 + 1e-12), ..config };
        let engine = engine_log(&preset, &perturbed, Compiled::Detected).unwrap();
        assert!(first_difference(&reference, &engine).is_some());
    }

    /// A run that fails (the stroke beyond the fourbar) fails the same way in both.
    #[test]
    fn the_engine_fails_where_the_reference_does() {
        let preset = Preset::builtin("hmf-2011").unwrap();
        let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Sine);
        config.amplitude_v = 6.0;
        config.duration_s = 0.5;
        let reference = simulate_reference(&preset, &config).unwrap_err().to_string();
        let engine = engine_log(&preset, &config, Compiled::Detected).unwrap_err().to_string();
        assert_eq!(reference, engine);
        assert!(engine.contains("outside the fourbar's range"), "{engine}");
    }
}
