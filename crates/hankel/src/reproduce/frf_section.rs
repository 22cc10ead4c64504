//! The frequency-domain section of `hankel reproduce`: models identified from measured FRFs.
//!
//! Each study drives a virtual experiment with its preset's Schroeder multisine (1 Hz lines,
//! period 1 s) for [`PERIODS`] periods, drops the first as the transient, and estimates the FRF by
//! the periodic method ([`subspace::frequency::periodic`]: the average over the periods, the noise
//! variance of each line from their scatter). A model is identified from the FRF by
//! frequency-domain subspace identification (McKelvey et al. 1996, variance-weighted, without
//! feedthrough as for the time data) and refined by Levenberg–Marquardt on the variance-weighted
//! fit ([`subspace::frequency::refine`]).
//!
//! - **The actuator bench (Fig. 9)**: `actuator-bench`, 20–4000 Hz, order 3 (the clamped
//!   actuator's mode and the real pole of the sensor chain); its mode is compared with the
//!   preset's exact linearisation.
//! - **`P_I` from an FRF**: `hmf-2011`, 20–2000 Hz, order 4 (the two modes the paper's `P_I`
//!   shows below 2 kHz); its prominent peaks are compared with the time-domain `P_I`'s
//!   (the tolerance is [`PEAK_TOLERANCE_PERCENT`]).

use super::study::{self, Run};
use crate::error::{CliError, CliResult};
use flapper::{ExcitationKind, Preset, SimulationConfig};
use subspace::frequency::mckelvey::{Domain, FrfIdentified, FrfOptions, FrfOrder, identify_frf};
use subspace::frequency::refine::{FrfRefineOptions, FrfRefined, refine_frf};
use subspace::frequency::{PeriodicEstimate, PeriodicOptions, periodic};

/// Periods of the multisine in each record (the first is dropped as the transient).
pub const PERIODS: usize = 5;
/// How far (%) a peak of `P_I` from the FRF may lie from the time-domain `P_I`'s.
pub const PEAK_TOLERANCE_PERCENT: f64 = 2.0;
/// Prominent peaks are those within this many dB of the largest (as for the time-domain `P_I`).
pub const PEAK_DEPTH_DB: f64 = 30.0;

/// How one FRF study is set up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrfStudySettings {
    /// The preset.
    pub preset: &'static str,
    /// The FRF's band (Hz).
    pub band_hz: (f64, f64),
    /// The model order.
    pub order: usize,
}

/// The actuator bench's study.
pub const BENCH: FrfStudySettings =
    FrfStudySettings { preset: "actuator-bench", band_hz: (20.0, 4000.0), order: 3 };
/// `P_I`'s study.
pub const P_I: FrfStudySettings = FrfStudySettings { preset: "hmf-2011", band_hz: (20.0, 2000.0), order: 4 };

/// One FRF study's outcome.
pub struct FrfStudy {
    /// Its settings.
    pub settings: FrfStudySettings,
    /// The simulated multisine experiment.
    pub run: Run,
    /// The periodic FRF estimate (restricted to the band), with the noise variance per line.
    pub estimate: PeriodicEstimate,
    /// The subspace model.
    pub subspace: FrfIdentified,
    /// The refined model.
    pub refined: FrfRefined,
    /// The refined model's prominent peaks in the band (Hz).
    pub peaks_hz: Vec<f64>,
}

/// Runs one study (see the module docs).
pub fn frf_study(settings: FrfStudySettings) -> CliResult<FrfStudy> {
    let preset = Preset::load(settings.preset)
        .map_err(|e| CliError::job(format!("preset {}: {e}", settings.preset)))?;
    let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Multisine);
    let flapper::Excitation::Multisine { period_s, .. } = config.excitation else {
        return Err(CliError::job(format!("preset {}: its multisine is not a multisine", settings.preset)));
    };
    config.duration_s = PERIODS as f64 * period_s;
    let run = study::simulate(&preset, &config)?;
    let experiment = study::experiment_of(&run)?;
    let job = |what: &str, e: subspace::frequency::FrequencyError| {
        CliError::job(format!("{} FRF study, {what}: {e}", settings.preset))
    };
    let dt = 1.0 / config.fs_hz;
    let mut estimate = periodic(
        std::slice::from_ref(&experiment),
        dt,
        &PeriodicOptions { periods: PERIODS, discard: 1 },
        &["y".to_string()],
        &["u".to_string()],
    )
    .map_err(|e| job("periodic FRF", e))?;
    estimate.frf = estimate.frf.band(Some(settings.band_hz.0), Some(settings.band_hz.1));
    let opts = FrfOptions {
        domain: Domain::Discrete { dt },
        order: FrfOrder::Fixed(settings.order),
        horizon: None,
        weight_by_variance: true,
        feedthrough: false,
    };
    let subspace = identify_frf(&estimate.frf, &opts).map_err(|e| job("subspace identification", e))?;
    let refine_opts =
        FrfRefineOptions { weight_by_variance: true, feedthrough: false, ..FrfRefineOptions::default() };
    let refined =
        refine_frf(&subspace.system, &estimate.frf, &refine_opts).map_err(|e| job("refinement", e))?;
    let peaks_hz = study::prominent_peaks(&refined.system, settings.band_hz, PEAK_DEPTH_DB)?;
    Ok(FrfStudy { settings, run, estimate, subspace, refined, peaks_hz })
}

/// For each reference peak, the nearest peak of `found` and its error `100 (found − ref)/ref` %.
pub fn matched_peaks(found: &[f64], reference: &[f64]) -> Vec<(f64, Option<f64>, Option<f64>)> {
    reference
        .iter()
        .map(|&r| {
            let nearest = found.iter().copied().min_by(|a, b| (a - r).abs().total_cmp(&(b - r).abs()));
            (r, nearest, nearest.map(|f| study::error_percent(f, r)))
        })
        .collect()
}

/// The section's numbers against their references.
#[derive(Clone, Debug, PartialEq)]
pub struct FrfComparison {
    /// The bench's first resonance above 300 Hz: of the exact linearisation (ZOH), of the
    /// subspace model and of the refined model from the FRF (Hz).
    pub bench_resonance_hz: (Option<f64>, Option<f64>, Option<f64>),
    /// Per prominent peak of the time-domain `P_I`: its frequency, the nearest peak of `P_I` from
    /// the FRF, and the error (%).
    pub p_i_peaks: Vec<(f64, Option<f64>, Option<f64>)>,
}

impl FrfComparison {
    /// Whether every time-domain peak has an FRF peak within [`PEAK_TOLERANCE_PERCENT`].
    pub fn p_i_peaks_agree(&self) -> bool {
        !self.p_i_peaks.is_empty()
            && self.p_i_peaks.iter().all(|(_, _, e)| e.is_some_and(|e| e.abs() <= PEAK_TOLERANCE_PERCENT))
    }
}

/// Compares the bench's FRF model with `bench_truth` and `P_I` from the FRF with the time-domain
/// `P_I`'s prominent peaks `time_domain_peaks_hz`.
pub fn compare(
    bench: &FrfStudy,
    bench_truth: &lti::StateSpace,
    p_i: &FrfStudy,
    time_domain_peaks_hz: &[f64],
) -> CliResult<FrfComparison> {
    let fs = bench.run.config.fs_hz;
    let band = (300.0, 0.45 * fs);
    let first =
        |sys: &lti::StateSpace| Ok::<_, CliError>(study::first_resonance(sys, band)?.map(|r| r.freq_hz));
    Ok(FrfComparison {
        bench_resonance_hz: (
            first(bench_truth)?,
            first(&bench.subspace.system)?,
            first(&bench.refined.system)?,
        ),
        p_i_peaks: matched_peaks(&p_i.peaks_hz, time_domain_peaks_hz),
    })
}
