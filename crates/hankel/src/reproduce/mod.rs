//! `hankel reproduce [--out-dir DIR] [--quick] [--json]`: the whole paper end to end.
//!
//! 1. **Experiment** (Fig. 5's): the `hmf-2011` virtual flapper driven by band-limited noise at the
//!    preset's default amplitude, 10 s at 10 kHz, seed 1.
//! 2. **Identification**: `P_I` by PI-MOESP ([`study::P_I_METHOD`]) with horizon `s = 60` (past = future) at order 48, without
//!    feedthrough (the A/D samples `y_k` before `u_k` acts, so `D = 0`), means removed; reduced
//!    to order 4 by balanced truncation (square-root method) of its stable part, then to continuous time by ZOH
//!    (`A_c = log(A_d)/dt`).
//! 3. **Theory**: `P_T = (F_b/V_max)/(m_eq s² + b_eq s + k_eq)` from Table I (eq. 14–17).
//! 4. **Comparison**: the resonance of each model is the frequency of its largest magnitude peak
//!    in 40–400 Hz (what §IV compares: `|P_T|` peaks at `ω_n√(1−2ζ²)`, 132.7 Hz); the error is
//!    `100 (f_T − f_I)/f_I` %, as the paper's 133 vs 127 Hz ≈ 5 % and 170 vs 110 Hz ≈ 50 %.
//! 5. **Beyond the paper**: `P_I` at a series of drive amplitudes up to a ~120° stroke (order 10,
//!    `s = 30` is enough to read the first resonance), beside `P_T` and beside the flapper
//!    linearised statistically at each run's RMS wing velocity; the spread of `P_I`'s resonance
//!    over 8 noise seeds at the headline settings; the paper's misprints.
//! 6. **Models from measured FRFs** ([`frf_section`]): the actuator bench and `hmf-2011` driven by
//!    periodic multisines, their FRFs by the periodic method with the noise variance per line,
//!    models identified from the FRFs alone and refined in the frequency domain; the bench's mode
//!    against its exact linearisation, `P_I`'s two peaks against the time-domain `P_I`'s.
//!
//! The independent jobs (the headline experiment, each seed, each amplitude, the actuator bench,
//! the two FRF studies, the design studies) are pure functions of their settings and run on up to two threads
//! (`std::thread::scope`); the results are assembled in a fixed order, so the files are the same
//! bytes on every run. Progress (one line per stage with its time) goes to stderr.

mod content;
pub mod figures;
pub mod frf_section;
pub mod recipe;
pub mod report;
pub mod study;

use crate::error::{CliError, CliResult};
use crate::output::{Staged, commit_all, print_json, stage_with, stage_with_digest};
use clap::Args as ClapArgs;
use flapper::Preset;
use fwmav::PhysicalParams;
use fwmav::design::{L3Point, StrokeKinematics, TransmissionOptimum, TransmissionProblem};
use fwmav::theory::{DerivedValue, Erratum, TheoreticalModel};
use lti::StateSpace;
use lti::reduce::{Reduction, TruncationMethod, balanced_truncation};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use study::{ModalPole, RESONANCE_BAND_HZ, Resonance, Run};
use subspace::identify::{Identified, Method};

/// The CSV file a preset's log is written to (its sidecar adds `.json`).
pub fn log_file(preset: &str) -> String {
    format!("{preset}.csv")
}

/// Arguments of `hankel reproduce`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR", default_value = "reproduce")]
    pub out_dir: PathBuf,
    /// A shorter run for tests: shorter records, fewer amplitudes and seeds, lower orders.
    #[arg(long)]
    pub quick: bool,
    /// Print summary.json's content on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Every setting of a run (the full run or `--quick`).
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Whether this is the `--quick` variant.
    pub quick: bool,
    /// Record length of the headline experiment and the seed study (s).
    pub duration_s: f64,
    /// Sampling frequency (Hz).
    pub fs_hz: f64,
    /// Seed of the headline experiment; the seed study uses `seed, seed + 1, ...`.
    pub seed: u64,
    /// Order of `P_I`.
    pub order: usize,
    /// Past and future horizon of `P_I`'s identification.
    pub horizon: usize,
    /// Order of the reduced model.
    pub reduced_order: usize,
    /// Number of seeds in the seed study (the headline experiment is the first).
    pub seeds: usize,
    /// Drive amplitudes of the amplitude study (V RMS at the D/A).
    pub amplitudes_v: Vec<f64>,
    /// Record length of the amplitude study (s).
    pub amplitude_duration_s: f64,
    /// Order and horizon of the amplitude study.
    pub amplitude_order: (usize, usize),
    /// Record length of the actuator bench (s); its preset gives the sampling frequency.
    pub bench_duration_s: f64,
    /// Order and horizon of the actuator bench's model.
    pub bench_order: (usize, usize),
    /// L3 range of Figs 17–18 (m) and number of points.
    pub l3_range: (f64, f64),
    /// Points of the L3 sweep.
    pub l3_points: usize,
}

impl Settings {
    /// The full reproduction.
    pub fn full() -> Settings {
        Settings {
            quick: false,
            duration_s: 10.0,
            fs_hz: 10_000.0,
            seed: 1,
            order: 48,
            horizon: 60,
            reduced_order: 4,
            seeds: 8,
            amplitudes_v: vec![0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0],
            amplitude_duration_s: 5.0,
            amplitude_order: (10, 30),
            bench_duration_s: 5.0,
            bench_order: (10, 30),
            l3_range: (100e-6, 1500e-6),
            l3_points: 281,
        }
    }

    /// The `--quick` variant: 2 s records, order 24, 3 seeds, 2 amplitudes.
    pub fn quick() -> Settings {
        Settings {
            quick: true,
            duration_s: 2.0,
            order: 24,
            horizon: 30,
            seeds: 3,
            amplitudes_v: vec![0.5, 3.0],
            amplitude_duration_s: 2.0,
            amplitude_order: (10, 25),
            bench_duration_s: 1.0,
            bench_order: (8, 20),
            l3_points: 141,
            ..Settings::full()
        }
    }
}

/// The headline experiment and its models.
pub struct Headline {
    /// The simulated experiment.
    pub run: Run,
    /// `P_I` at the full order.
    pub identified: Identified,
    /// The balanced truncation to the reduced order.
    pub reduction: Reduction,
    /// The reduced model in continuous time (ZOH).
    pub reduced_continuous: StateSpace,
    /// Resonance of `P_I` (full order).
    pub peak: Resonance,
    /// Resonance of the reduced discrete and continuous models.
    pub reduced_peak: Option<Resonance>,
    /// Resonance of the reduced continuous model.
    pub reduced_continuous_peak: Option<Resonance>,
    /// The standard deviation (Hz) of the resonance from this one experiment: the output-error
    /// covariance of the reduced model on the record, propagated to its peak.
    pub peak_std_hz: Option<f64>,
    /// The pole behind `P_I`'s resonance.
    pub pole: Option<ModalPole>,
    /// `P_I`'s unstable poles (upper half plane and real), dropped before the reduction.
    pub unstable: Vec<ModalPole>,
    /// How many unstable poles `P_I` has.
    pub unstable_count: usize,
    /// `P_I`'s other prominent peaks up to 2 kHz (Hz).
    pub peaks_hz: Vec<f64>,
    /// The prominent peaks of the reduced model (Hz).
    pub reduced_peaks_hz: Vec<f64>,
    /// Stroke peak to peak (deg) and RMS wing velocity (rad/s) of the run.
    pub stroke_pp_deg: f64,
    /// RMS flapping velocity (rad/s).
    pub phidot_rms: f64,
}

/// The actuator bench (Fig. 9).
pub struct Bench {
    /// The simulated experiment.
    pub run: Run,
    /// The identified model.
    pub identified: Identified,
    /// The preset's exact linear model, ZOH-sampled at the bench's rate.
    pub truth: StateSpace,
    /// Largest deviation of the DC-normalised magnitude from 0 dB below 300 Hz.
    pub flat_band_dev_db: f64,
    /// Phase at 100 Hz (deg).
    pub phase_100hz_deg: f64,
    /// The identified model's first resonance above 300 Hz.
    pub resonance: Option<Resonance>,
}

/// One point of the amplitude study.
#[derive(Clone, Debug, PartialEq)]
pub struct AmplitudePoint {
    /// RMS drive at the D/A (V).
    pub amplitude_v: f64,
    /// The outcome, or why the run could not be made.
    pub outcome: Result<AmplitudeOutcome, String>,
}

/// What an amplitude run gave.
#[derive(Clone, Debug, PartialEq)]
pub struct AmplitudeOutcome {
    /// Stroke peak to peak after the start (deg).
    pub stroke_pp_deg: f64,
    /// RMS flapping velocity (rad/s).
    pub phidot_rms: f64,
    /// `P_I`'s resonance.
    pub peak: Option<Resonance>,
    /// The pole behind it.
    pub pole: Option<ModalPole>,
    /// The flapper linearised at the run's RMS velocity: resonance and pole.
    pub linearised_peak: Option<Resonance>,
    /// Its pole.
    pub linearised_pole: Option<ModalPole>,
}

/// One point of the seed study.
pub struct SeedPoint {
    /// The seed.
    pub seed: u64,
    /// `P_I`'s resonance (Hz).
    pub peak_hz: f64,
    /// `P_I` (for the overlay figure).
    pub system: StateSpace,
}

/// A geometry of Fig. 11: its name, the fourbar and samples `(x, φ(x), x/L3)`.
pub type TransmissionCurve = (String, fwmav::Fourbar, Vec<(f64, f64, f64)>);

/// The `P_T` side and the design studies.
pub struct Design {
    /// Table I.
    pub params: PhysicalParams,
    /// `P_T` at Table I's operating point.
    pub p_t: TheoreticalModel,
    /// `P_T` as a state-space model (m/V).
    pub p_t_system: StateSpace,
    /// Its resonance on the grid.
    pub p_t_peak: Resonance,
    /// Table I's derived values recomputed.
    pub derived: Vec<DerivedValue>,
    /// The misprints.
    pub errata: Vec<Erratum>,
    /// Fig. 16's models (α in degrees).
    pub damping: Vec<(f64, TheoreticalModel)>,
    /// Fig. 13's samples.
    pub drag: Vec<fwmav::design::DragSample>,
    /// Fig. 11: `(x, φ, x/L3)` of the nominal, the paper's optimised and our optimised geometry.
    pub transmission: Vec<TransmissionCurve>,
    /// The linearity optimiser's result.
    pub optimum: Option<TransmissionOptimum>,
    /// Figs 17–18.
    pub l3_sweep: Vec<L3Point>,
    /// The velocity-optimal L3.
    pub l3_optimum: L3Point,
    /// The unloaded actuator's resonance (Hz), the asymptote of Fig. 17.
    pub actuator_resonance_hz: f64,
}

/// Everything a run computed.
pub struct Results {
    /// The settings.
    pub settings: Settings,
    /// The headline experiment.
    pub headline: Headline,
    /// The actuator bench.
    pub bench: Bench,
    /// The actuator bench measured by a multisine FRF, and its model.
    pub frf_bench: frf_section::FrfStudy,
    /// `P_I` identified from a periodic multisine FRF of `hmf-2011`.
    pub frf_p_i: frf_section::FrfStudy,
    /// Their numbers against the references.
    pub frf_comparison: frf_section::FrfComparison,
    /// `P_T` and the design studies.
    pub design: Design,
    /// The amplitude study, in amplitude order.
    pub amplitudes: Vec<AmplitudePoint>,
    /// The seed study, in seed order (the headline experiment first).
    pub seeds: Vec<SeedPoint>,
}

/// Stage timing on stderr: one line per finished stage, with the wall clock since the start.
struct Progress {
    start: Instant,
}

impl Progress {
    fn stage<T>(&self, what: impl FnOnce(&T) -> String, f: impl FnOnce() -> CliResult<T>) -> CliResult<T> {
        let t0 = Instant::now();
        let out = f()?;
        eprintln!(
            "[{:6.2} s] {} ({:.2} s)",
            self.start.elapsed().as_secs_f64(),
            what(&out),
            t0.elapsed().as_secs_f64()
        );
        Ok(out)
    }
}

fn load_preset(name: &str) -> CliResult<Preset> {
    Preset::load(name).map_err(|e| CliError::job(format!("preset {name}: {e}")))
}

fn headline(p: &Progress, s: &Settings, preset: &Preset) -> CliResult<Headline> {
    let config = study::noise_config(preset, s.duration_s, s.fs_hz, s.seed, None);
    let run = p.stage(
        |r: &Run| {
            format!(
                "simulate hmf-2011: noise {} V RMS, {} s at {} Hz, seed {} ({} samples)",
                r.config.amplitude_v,
                r.config.duration_s,
                r.config.fs_hz,
                r.config.seed,
                r.log.len()
            )
        },
        || study::simulate(preset, &config),
    )?;
    let identified = p.stage(
        |id: &Identified| {
            format!(
                "identify P_I: {}, order {}, horizon {} ({:?} path)",
                study::P_I_METHOD,
                id.order,
                s.horizon,
                id.path
            )
        },
        || study::identify_log(&run, study::P_I_METHOD, s.order, s.horizon),
    )?;
    let (reduction, reduced_continuous, unstable_count) = p.stage(
        |_| {
            format!(
                "reduce P_I to order {} (balanced truncation) and convert to continuous time (ZOH)",
                s.reduced_order
            )
        },
        || {
            // At order 48 the fit has unstable noise modes where the excitation has little power;
            // balanced truncation keeps unstable poles whole, so the reduction is of the stable part.
            let (stable, dropped) = lti::reduce::stable_part(&identified.system)
                .map_err(|e| CliError::job(format!("stable/unstable split of P_I: {e}")))?;
            let truncate = |order: usize| {
                balanced_truncation(&stable, order, TruncationMethod::SquareRoot)
                    .map_err(|e| CliError::job(format!("reducing P_I to order {order}: {e}")))
            };
            let red = truncate(s.reduced_order)?;
            let c = red.system.d2c(lti::convert::Discretization::Zoh).map_err(|e| {
                CliError::job(format!("converting P_I (order {}) to continuous time: {e}", s.reduced_order))
            })?;
            Ok((red, c, dropped))
        },
    )?;
    let unstable: Vec<ModalPole> = identified
        .system
        .poles()
        .map_err(|e| CliError::job(format!("poles of P_I: {e}")))?
        .into_iter()
        .filter(|p| p.value.norm() >= 1.0 && p.value.im >= 0.0)
        .filter_map(|p| {
            Some(ModalPole { natural_frequency_hz: p.natural_frequency_hz?, damping_ratio: p.damping_ratio? })
        })
        .collect();
    let peak = study::first_resonance(&identified.system, RESONANCE_BAND_HZ)?.ok_or_else(|| {
        CliError::job(format!("P_I (order {}) has no resonant peak in 40-400 Hz", identified.order))
    })?;
    let nyquist = 0.49 * s.fs_hz;
    let reduced_peak = study::first_resonance(&reduction.system, RESONANCE_BAND_HZ)?;
    // The order-48 Jacobian costs N n³(n + m) (10¹¹ here); the reduction carries the resonance
    // (its peak is P_I's within 0.1 Hz) at a thousandth of the cost.
    let peak_std_hz = match &reduced_peak {
        Some(r) => p.stage(
            |sd: &Option<f64>| {
                format!(
                    "the resonance's standard deviation from this experiment: {}",
                    sd.map_or("not found".into(), |v| format!("{v:.3} Hz"))
                )
            },
            || study::resonance_std(&run, &reduction.system, r.freq_hz),
        )?,
        None => None,
    };
    Ok(Headline {
        reduced_peak,
        peak_std_hz,
        reduced_continuous_peak: study::first_resonance(&reduced_continuous, RESONANCE_BAND_HZ)?,
        pole: study::resonance_pole(&identified.system, peak.freq_hz)?,
        unstable,
        unstable_count,
        peaks_hz: study::prominent_peaks(&identified.system, (20.0, nyquist.min(2000.0)), 30.0)?,
        reduced_peaks_hz: study::prominent_peaks(&reduction.system, (20.0, nyquist.min(2000.0)), 30.0)?,
        stroke_pp_deg: run
            .log
            .column("phi_true")
            .map_or(f64::NAN, |v| study::peak_to_peak(v, v.len() / 20).to_degrees()),
        phidot_rms: run.log.column("phidot_true").map_or(f64::NAN, study::rms),
        run,
        identified,
        reduction,
        reduced_continuous,
        peak,
    })
}

fn bench(p: &Progress, s: &Settings) -> CliResult<Bench> {
    let preset = load_preset("actuator-bench")?;
    let fs = preset.simulation.fs_hz;
    let config = study::noise_config(&preset, s.bench_duration_s, fs, preset.simulation.seed, None);
    let run = p.stage(
        |r: &Run| {
            format!(
                "simulate actuator-bench: noise {} V RMS, {} s at {} Hz",
                r.config.amplitude_v, r.config.duration_s, fs
            )
        },
        || study::simulate(&preset, &config),
    )?;
    let (order, horizon) = s.bench_order;
    let identified = p.stage(
        |_| format!("identify the actuator bench: MOESP, order {order}, horizon {horizon}"),
        || study::identify_log(&run, Method::Moesp, order, horizon),
    )?;
    // The exact linear model sampled as the A/D sees it (ZOH, y_k before u_k acts), so that its
    // phase is comparable with the identified discrete model's.
    let truth = flapper::linear_model(&preset)
        .and_then(|c| Ok(c.c2d(1.0 / fs, lti::convert::Discretization::Zoh)?))
        .map_err(|e| CliError::job(format!("actuator-bench linear model: {e}")))?;
    let low = lti::freq::log_space(10.0, 300.0, 200);
    let fr = identified
        .system
        .freq_response(&low)
        .and_then(|f| f.normalized_to_dc(&identified.system))
        .map_err(|e| CliError::job(format!("actuator bench response: {e}")))?;
    let flat_band_dev_db = fr.magnitude_db(0, 0).iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let at100 = identified
        .system
        .freq_response(&[100.0])
        .and_then(|f| f.normalized_to_dc(&identified.system))
        .map_err(|e| CliError::job(format!("actuator bench response: {e}")))?;
    Ok(Bench {
        resonance: study::first_resonance(&identified.system, (300.0, 0.45 * fs))?,
        flat_band_dev_db,
        phase_100hz_deg: at100.phase_deg(0, 0)[0],
        run,
        identified,
        truth,
    })
}

fn frf_job(p: &Progress, settings: frf_section::FrfStudySettings) -> CliResult<frf_section::FrfStudy> {
    p.stage(
        |f: &frf_section::FrfStudy| {
            format!(
                "{}: multisine FRF ({} lines), order {} from it, fit {:.2} % -> {:.2} % refined",
                f.settings.preset,
                f.estimate.frf.len(),
                f.settings.order,
                f.refined.initial_fit_percent(),
                f.refined.final_fit_percent()
            )
        },
        || frf_section::frf_study(settings),
    )
}

fn design(p: &Progress, s: &Settings) -> CliResult<Design> {
    p.stage(
        |d: &Design| {
            format!(
                "P_T from Table I (peak {:.1} Hz) and the design studies (Figs 11, 13, 16-18; optimal L3 {:.1} um)",
                d.p_t_peak.freq_hz,
                d.l3_optimum.l3_m * 1e6
            )
        },
        || {
            let fw = |what: &str, e: fwmav::Error| CliError::job(format!("{what}: {e}"));
            let params = PhysicalParams::hmf_2011();
            let p_t = TheoreticalModel::from_params(&params).map_err(|e| fw("P_T", e))?;
            let p_t_system = p_t.state_space_voltage().map_err(|e| fw("P_T", e))?;
            let p_t_peak = study::first_resonance(&p_t_system, RESONANCE_BAND_HZ)?
                .ok_or_else(|| CliError::job("P_T has no resonant peak in 40-400 Hz"))?;
            let damping = fwmav::design::damping_study(&params).map_err(|e| fw("Fig. 16", e))?;
            let drag = fwmav::design::drag_over_period(&params, StrokeKinematics::default(), None, 400)
                .map_err(|e| fw("Fig. 13", e))?;
            let problem = TransmissionProblem::default();
            let optimum = fwmav::design::optimize_transmission(&fwmav::Fourbar::nominal(), problem).ok();
            let mut geometries = vec![
                ("nominal (paper)".to_string(), fwmav::Fourbar::nominal()),
                ("optimised (paper)".to_string(), fwmav::Fourbar::paper_optimum()),
            ];
            if let Some(o) = &optimum {
                geometries.push(("optimised (here)".to_string(), o.fourbar));
            }
            let mut transmission = Vec::new();
            for (name, fb) in geometries {
                let curve = fwmav::design::transmission_curve(&fb, -problem.half_stroke, problem.half_stroke, 5e-6)
                    .map_err(|e| fw("Fig. 11", e))?;
                transmission.push((name, fb, curve));
            }
            let l3_sweep = fwmav::design::l3_sweep(&params, s.l3_range, s.l3_points).map_err(|e| fw("Fig. 17", e))?;
            let l3_optimum = fwmav::design::optimal_l3(&params, s.l3_range).map_err(|e| fw("Fig. 18", e))?;
            Ok(Design {
                derived: fwmav::theory::derived_values(&params),
                errata: fwmav::theory::errata_for(&params),
                actuator_resonance_hz: fwmav::design::unloaded_actuator_resonance_hz(&params),
                params,
                p_t,
                p_t_system,
                p_t_peak,
                damping,
                drag,
                transmission,
                optimum,
                l3_sweep,
                l3_optimum,
            })
        },
    )
}

fn amplitude_point(p: &Progress, s: &Settings, preset: &Preset, amplitude_v: f64) -> AmplitudePoint {
    let (order, horizon) = s.amplitude_order;
    let outcome = (|| -> CliResult<AmplitudeOutcome> {
        let config = study::noise_config(preset, s.amplitude_duration_s, s.fs_hz, s.seed, Some(amplitude_v));
        let run = study::simulate(preset, &config)?;
        let id = study::identify_log(&run, study::P_I_METHOD, order, horizon)?;
        let peak = study::first_resonance(&id.system, RESONANCE_BAND_HZ)?;
        let pole = match peak {
            Some(r) => study::resonance_pole(&id.system, r.freq_hz)?,
            None => None,
        };
        let phidot = run.log.column("phidot_true").unwrap_or(&[]);
        let phidot_rms = study::rms(phidot);
        let phi = run.log.column("phi_true").unwrap_or(&[]);
        let b = flapper::equivalent_damping(preset, phidot_rms)
            .map_err(|e| CliError::job(format!("statistical linearisation at {amplitude_v} V: {e}")))?;
        let lin = flapper::linear_model_with_damping(preset, b)
            .map_err(|e| CliError::job(format!("linearised flapper at {amplitude_v} V: {e}")))?;
        let linearised_peak = study::first_resonance(&lin, RESONANCE_BAND_HZ)?;
        let linearised_pole = match linearised_peak {
            Some(r) => study::resonance_pole(&lin, r.freq_hz)?,
            None => None,
        };
        Ok(AmplitudeOutcome {
            stroke_pp_deg: study::peak_to_peak(phi, phi.len() / 20).to_degrees(),
            phidot_rms,
            peak,
            pole,
            linearised_peak,
            linearised_pole,
        })
    })()
    .map_err(|e| e.message);
    let t = p.start.elapsed().as_secs_f64();
    match &outcome {
        Ok(o) => eprintln!(
            "[{t:6.2} s] amplitude study {amplitude_v} V RMS: stroke {:.0} deg p-p, P_I resonance {}",
            o.stroke_pp_deg,
            o.peak.map_or("none".into(), |r| format!("{:.1} Hz", r.freq_hz))
        ),
        Err(e) => eprintln!("[{t:6.2} s] amplitude study {amplitude_v} V RMS: not identified: {e}"),
    }
    AmplitudePoint { amplitude_v, outcome }
}

fn seed_point(p: &Progress, s: &Settings, preset: &Preset, seed: u64) -> CliResult<SeedPoint> {
    p.stage(
        |sp: &SeedPoint| {
            format!("seed study: seed {seed}, P_I (order {}) resonance {:.2} Hz", s.order, sp.peak_hz)
        },
        || {
            let config = study::noise_config(preset, s.duration_s, s.fs_hz, seed, None);
            let run = study::simulate(preset, &config)?;
            let id = study::identify_log(&run, study::P_I_METHOD, s.order, s.horizon)?;
            let peak = study::first_resonance(&id.system, RESONANCE_BAND_HZ)?.ok_or_else(|| {
                CliError::job(format!("seed {seed}: P_I has no resonant peak in 40-400 Hz"))
            })?;
            Ok(SeedPoint { seed, peak_hz: peak.freq_hz, system: id.system })
        },
    )
}

enum Job {
    Headline,
    Bench,
    Frf(frf_section::FrfStudySettings),
    Design,
    Seed(u64),
    Amplitude(f64),
}

enum Done {
    Headline(Box<Headline>),
    Bench(Box<Bench>),
    Frf(Box<frf_section::FrfStudy>),
    Design(Box<Design>),
    Seed(Box<SeedPoint>),
    Amplitude(AmplitudePoint),
}

/// Runs every job on up to two threads and assembles the results in a fixed order.
pub fn compute(settings: &Settings) -> CliResult<Results> {
    let progress = Progress { start: Instant::now() };
    compute_with(settings, &progress)
}

fn compute_with(s: &Settings, p: &Progress) -> CliResult<Results> {
    let preset = load_preset("hmf-2011")?;
    // The costliest first, so that two workers finish together.
    let mut jobs = vec![Job::Headline, Job::Frf(frf_section::BENCH), Job::Frf(frf_section::P_I)];
    jobs.extend((1..s.seeds as u64).map(|k| Job::Seed(s.seed + k)));
    // The Fig. 5 amplitude joins the series, so the low order can be checked against order 48.
    let mut amplitudes = s.amplitudes_v.clone();
    let fig5 = study::noise_config(&preset, s.duration_s, s.fs_hz, s.seed, None).amplitude_v;
    if !amplitudes.contains(&fig5) {
        amplitudes.push(fig5);
    }
    amplitudes.sort_by(f64::total_cmp);
    jobs.extend(amplitudes.iter().rev().map(|&a| Job::Amplitude(a)));
    jobs.push(Job::Bench);
    jobs.push(Job::Design);
    let next = AtomicUsize::new(0);
    let done: Mutex<Vec<(usize, CliResult<Done>)>> = Mutex::new(Vec::new());
    let workers = lti::parallel::threads().clamp(1, 2);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(i) else { break };
                    let r = match job {
                        Job::Headline => headline(p, s, &preset).map(|h| Done::Headline(Box::new(h))),
                        Job::Bench => bench(p, s).map(|b| Done::Bench(Box::new(b))),
                        Job::Frf(settings) => frf_job(p, *settings).map(|f| Done::Frf(Box::new(f))),
                        Job::Design => design(p, s).map(|d| Done::Design(Box::new(d))),
                        Job::Seed(seed) => {
                            seed_point(p, s, &preset, *seed).map(|sp| Done::Seed(Box::new(sp)))
                        }
                        Job::Amplitude(a) => Ok(Done::Amplitude(amplitude_point(p, s, &preset, *a))),
                    };
                    let failed = r.is_err();
                    done.lock().unwrap_or_else(|e| e.into_inner()).push((i, r));
                    if failed {
                        // Let the other worker finish its job but start no new one.
                        next.store(jobs.len(), Ordering::SeqCst);
                    }
                }
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_by_key(|(i, _)| *i);
    let (mut head, mut bench, mut design) = (None, None, None);
    let (mut seeds, mut amplitudes, mut frf_studies) = (Vec::new(), Vec::new(), Vec::new());
    for (_, r) in done {
        match r? {
            Done::Headline(h) => head = Some(*h),
            Done::Bench(b) => bench = Some(*b),
            Done::Frf(f) => frf_studies.push(*f),
            Done::Design(d) => design = Some(*d),
            Done::Seed(sp) => seeds.push(*sp),
            Done::Amplitude(a) => amplitudes.push(a),
        }
    }
    let missing = || CliError::job("a reproduction job did not finish");
    let headline = head.ok_or_else(missing)?;
    seeds.insert(
        0,
        SeedPoint {
            seed: s.seed,
            peak_hz: headline.peak.freq_hz,
            system: headline.identified.system.clone(),
        },
    );
    seeds.sort_by_key(|sp| sp.seed);
    amplitudes.sort_by(|a, b| a.amplitude_v.total_cmp(&b.amplitude_v));
    let mut take_frf = |preset: &str| {
        let at = frf_studies.iter().position(|f| f.settings.preset == preset).ok_or_else(missing)?;
        Ok::<_, CliError>(frf_studies.swap_remove(at))
    };
    let frf_p_i = take_frf(frf_section::P_I.preset)?;
    let frf_bench = take_frf(frf_section::BENCH.preset)?;
    let bench = bench.ok_or_else(missing)?;
    let frf_comparison = frf_section::compare(&frf_bench, &bench.truth, &frf_p_i, &headline.peaks_hz)?;
    Ok(Results {
        frf_comparison,
        frf_bench,
        frf_p_i,
        settings: s.clone(),
        headline,
        bench,
        design: design.ok_or_else(missing)?,
        amplitudes,
        seeds,
    })
}

/// Runs `hankel reproduce`.
pub fn run(args: &Args, argv: &[String]) -> CliResult<()> {
    let start = Instant::now();
    let progress = Progress { start };
    let dir = &args.out_dir;
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::input(format!("--out-dir {} exists and is not a folder", dir.display())));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::input(format!("cannot create the output folder {}: {e}", dir.display())))?;
    let settings = if args.quick { Settings::quick() } else { Settings::full() };
    eprintln!(
        "reproducing Finio, Pérez-Arancibia & Wood (2011){} into {}",
        if settings.quick { " (quick variant)" } else { "" },
        dir.display()
    );
    let results = compute_with(&settings, &progress)?;
    let (files, summary) = progress.stage(
        |(f, _): &(Vec<content::OutputFile>, serde_json::Value)| {
            format!("figures, models, report and summary ({} files)", f.len())
        },
        || content::build(&results, argv),
    )?;
    progress.stage(
        |n: &usize| format!("write {n} files (atomically) to {}", dir.display()),
        || write_outputs(dir, &results, files),
    )?;
    eprintln!(
        "P_T resonance {:.1} Hz, P_I resonance {:.1} Hz: error {:+.1} % (paper: 133 vs 127 Hz, about 5 %)",
        results.design.p_t_peak.freq_hz,
        results.headline.peak.freq_hz,
        study::error_percent(results.design.p_t_peak.freq_hz, results.headline.peak.freq_hz)
    );
    eprintln!("total {:.2} s", start.elapsed().as_secs_f64());
    if args.json {
        print_json(&summary);
    }
    Ok(())
}

/// Stages every file (the in-memory ones and the two simulation logs) and renames them into place
/// only when all were written.
fn write_outputs(dir: &Path, results: &Results, files: Vec<content::OutputFile>) -> CliResult<usize> {
    let mut staged: Vec<Staged> = Vec::new();
    for (name, bytes) in &files {
        staged.push(stage_with(&dir.join(name), |w| w.write_all(bytes))?);
    }
    for run in [&results.headline.run, &results.bench.run] {
        let csv = dir.join(log_file(&run.preset));
        let (log, digest) = stage_with_digest(&csv, |mut w| run.log.to_csv(&mut w))?;
        staged.push(log);
        // The sidecar names its log by length and SHA-256, as `hankel simulate`'s does.
        let mut metadata = run.log.metadata.clone();
        if let Some(obj) = metadata.as_object_mut() {
            obj.insert("csv_bytes".into(), serde_json::json!(digest.bytes));
            obj.insert("csv_sha256".into(), serde_json::json!(digest.sha256));
        }
        let meta = format!("{}\n", flapper::log::sidecar_json(&metadata));
        staged.push(stage_with(&dir.join(format!("{}.json", log_file(&run.preset))), |w| {
            w.write_all(meta.as_bytes())
        })?);
    }
    let n = staged.len();
    commit_all(staged)?;
    Ok(n)
}
