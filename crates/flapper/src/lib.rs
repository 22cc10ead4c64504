//! # flapper — the virtual flapper
//!
//! A time-domain simulation of the Harvard Microrobotic Fly's single-wing flapper (Finio,
//! Pérez-Arancibia & Wood 2011, Fig. 3): a high-voltage amplifier drives a piezoelectric
//! actuator, whose tip drives the fourbar transmission and the wing; the wing pitches passively
//! and meets quadratic quasi-steady drag; the airframe is a compliant mount; a laser measures the
//! actuator tip and a double-cantilever beam the lift. It produces the input/output logs from
//! which `P_I` is identified, without a robot.
//!
//! - [`plant`]: the equations of motion (derived in its module docs) and their right-hand side;
//! - [`excitation`]: chirp, Schroeder multisine, PRBS, band-limited noise, sine;
//! - [`integrator`]: fixed-step RK4 with zero-order-hold input;
//! - [`preset`]: parameter sets (`hmf-2011`, `linear`, `actuator-bench`) with sources;
//! - [`simulate()`]: one run, returning a [`Log`] (CSV + JSON sidecar); [`simulate_to()`]: the
//!   same rows streamed block by block to a [`RowSink`] (e.g. [`CsvRows`]), for runs of any length;
//!   [`simulate_reference()`]: the definition of a run, one plain loop, giving the same bits;
//! - [`linear`]: the exact linear model of a preset ([`linear_model`]) for tests and comparison.
//!
//! ```
//! let preset = flapper::Preset::load("hmf-2011")?;
//! let mut config = flapper::SimulationConfig::from_preset(&preset);
//! config.duration_s = 0.1; // a short run: 1000 samples at the preset's 10 kHz
//! let log = flapper::simulate(&preset, &config, &mut |_| {})?;
//! log.to_csv(&mut std::io::stdout()).unwrap();
//! // The same bytes without holding the log:
//! let mut csv = flapper::CsvRows::new(std::io::stdout().lock(), &flapper::COLUMNS).unwrap();
//! let sidecar = flapper::simulate_to(&preset, &config, &mut csv, &mut |_| {})?;
//! # Ok::<(), flapper::Error>(())
//! ```

// `unsafe` only where a measured gain needs it, each site allowed where it stands: calling the
// loops compiled with fused multiply-add (see `simulate`'s engine and `excitation`).
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod error;
pub mod excitation;
pub mod integrator;
pub mod linear;
pub mod log;
pub mod plant;
pub mod preset;
pub mod simulate;

/// Which compiled copy of the hot loops runs. The loops are compiled twice, with and without
/// fused multiply-add instructions (and SSE4.1's rounding), and the one the CPU allows is chosen
/// at run time; the arithmetic is written so that both give the same bits (`mul_add` is correctly
/// rounded either way). `Baseline` forces the copy for any x86-64, so tests can check that claim
/// on a CPU that has FMA.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Compiled {
    /// FMA where the CPU has it.
    Detected,
    /// The baseline x86-64 instructions only.
    #[cfg_attr(not(test), allow(dead_code))]
    Baseline,
}

impl Compiled {
    /// Whether the FMA copy runs.
    #[inline]
    pub(crate) fn fma(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            self == Compiled::Detected && std::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }
}

pub use error::{Error, Result};
pub use excitation::{Excitation, ExcitationKind, Sweep};
pub use linear::{equivalent_damping, linear_model, linear_model_with_damping};
pub use log::{CsvRows, Log};
/// The linear-algebra crate of the matrices of [`linear_model`]'s state-space model (the version
/// `lti` builds on), so a caller needs no matching `faer` dependency of its own.
pub use lti::faer;
pub use preset::Preset;
pub use simulate::{
    AccuracyReport, COLUMNS, RowSink, SimulationConfig, simulate, simulate_reference, simulate_to,
    step_halving_check,
};
