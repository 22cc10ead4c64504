//! The definition of a run: one loop over the samples, on one thread.
//!
//! For sample `k` at `t_k = kΔt`, with the drive `u_k` held over `[t_k, t_{k+1})`:
//!
//! 1. the amplifier's output over the interval is `V(t) = V* + (V(t_k) − V*) e^{−ω_a (t − t_k)}`,
//!    `V* = clip(G u_k)` (`plant::Drive`, exact);
//! 2. at the start `t_j = t_k + jh` of each substep `j = 0 … substeps−1`:
//!    - the plant's signals at `(t_j, x(t_j))`: `φ`, `φ̇`, `φ̈`, the drag and the actuator force
//!      ([`Plant::mechanics`]), the measured quantity and its rate ([`Plant::measured`]), the wing's
//!      load on the lift sensor ([`Plant::wing_load`]);
//!    - the listening parts — the output sensor's filter and the lift sensor's beam — are brought
//!      from the previous substep's start to `t_j` by their exact steps for the Hermite
//!      interpolants of their inputs between the two instants (`plant::SensorFilter`,
//!      `plant::LiftSensorStep`);
//!    - at `j = 0` these make the row of `t_k`: the readings `y_k` (noise, resolution, A/D) and the
//!      lift sensor's (plus its noise), and the true signals;
//!    - the mechanical state `(x, ẋ, z, ż, h)` takes one RK4 step ([`rk4_step`]) of
//!      `ẋ = f(t, x, V(t), V̇(t))`;
//! 3. `V(t_{k+1})` carries over; a state that is not finite, or a stroke outside the fourbar's
//!    range, ends the run with an error at `t_{k+1}`.
//!
//! This is written for reading, not speed (the engine of [`super::simulate`] computes the same
//! bits several times faster); it is the one to change first when the physics change.

use super::{COLUMNS, Readout, SimulationConfig, gaussian, noise_streams, sidecar};
use crate::error::{Error, Result};
use crate::integrator::rk4_step;
use crate::log::Log;
use crate::plant::{MECHANICAL_STATES, MechanicalState, Plant, WingLoad, idx};
use crate::preset::Preset;

/// What the listening parts are driven by, at one instant.
#[derive(Clone, Copy)]
struct Heard {
    /// The measured quantity and its rate.
    measured: (f64, f64),
    /// The wing's load on the lift sensor.
    load: WingLoad,
}

/// Simulates the preset under `config` by the definition above: the same log, bit for bit, as
/// [`super::simulate`], in one plain loop.
pub fn simulate_reference(preset: &Preset, config: &SimulationConfig) -> Result<Log> {
    config.validate()?;
    let n = config.samples();
    let dt = 1.0 / config.fs_hz;
    let substeps = config.substeps;
    let h = dt / substeps as f64;
    let mut u = vec![0.0; n];
    config.excitation.generate_into(config.amplitude_v, config.fs_hz, config.seed, &mut u)?;

    let plant = Plant::new(preset)?;
    let decay = plant.decay_table(h, substeps);
    let filter = plant.sensor_filter(h);
    let lift_sensor = plant.lift_sensor_step(h);
    let readout = Readout::new(preset);
    let (mut output_noise, mut lift_noise) = noise_streams(config.seed);

    let rest = plant.rest_state();
    let mut mechanical: MechanicalState = rest[..MECHANICAL_STATES].try_into().expect("5 of 10");
    let mut v = rest[idx::V];
    let (mut s1, mut s2) = (rest[idx::S1], rest[idx::S2]);
    let mut q = [rest[idx::Q], rest[idx::QD]];
    let mut heard_before: Option<Heard> = None;

    let mut columns: Vec<Vec<f64>> = (0..COLUMNS.len()).map(|_| Vec::with_capacity(n)).collect();
    for (k, &u_k) in u.iter().enumerate() {
        let t = k as f64 * dt;
        let drive = plant.drive(t, v, u_k, Some(&decay));
        let rhs = |t: f64, s: &MechanicalState, ds: &mut MechanicalState| {
            let (v, vdot) = drive.voltage(t);
            *ds = plant.mechanics(t, v, vdot, *s).0;
        };
        for j in 0..substeps {
            let tj = t + j as f64 * h;
            let (vj, vdotj) = drive.voltage(tj);
            let (_, signals) = plant.mechanics(tj, vj, vdotj, mechanical);
            let heard = Heard {
                measured: plant.measured(&mechanical),
                load: plant.wing_load(tj, signals.phidot, signals.phiddot),
            };
            if let Some(before) = heard_before {
                filter.advance_between(&mut s1, &mut s2, before.measured, heard.measured);
                if let Some(beam) = &lift_sensor {
                    beam.advance_between(&mut q, &before.load, &heard.load);
                }
            }
            heard_before = Some(heard);
            if j == 0 {
                let y = readout.read(s1, &mut output_noise);
                let mut lift_reading =
                    lift_sensor.as_ref().map_or(0.0, |beam| beam.reading(&q, heard.load.z_w));
                if plant.lift_sensor_noise() > 0.0 {
                    lift_reading += plant.lift_sensor_noise() * gaussian(&mut lift_noise);
                }
                let (x, z) = (mechanical[idx::X], mechanical[idx::Z]);
                let row = [
                    t,
                    u_k,
                    y,
                    s1,
                    x,
                    x + z,
                    z,
                    signals.phi,
                    signals.phidot,
                    heard.load.alpha,
                    signals.drag,
                    heard.load.lift,
                    lift_reading,
                    v,
                    signals.actuator_force,
                    mechanical[idx::H],
                ];
                columns.iter_mut().zip(row).for_each(|(column, value)| column.push(value));
            }
            rk4_step(&rhs, tj, h, &mut mechanical);
        }
        v = drive.voltage(t + dt).0;
        if mechanical.iter().chain([&v]).any(|s| !s.is_finite()) {
            return Err(Error::Diverged { t: t + dt });
        }
        let (x, range) = (mechanical[idx::X], plant.x_range());
        if x < range.0 || x > range.1 {
            return Err(Error::OutOfRange { t_s: t + dt, x_m: x, range_m: range });
        }
    }
    let mut log = Log::from_columns(&COLUMNS, columns);
    log.metadata = sidecar(preset, config);
    Ok(log)
}
