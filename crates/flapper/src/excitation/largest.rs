//! The largest amplitude of an experiment's drive that keeps the actuator tip inside the
//! fourbar's range.
//!
//! The fourbar assembles only for tip deflections `x ∈ [x_lo, x_hi]` (`x_lo < 0 < x_hi`; at the
//! ends `g'(x)` grows without bound), and a run stops at the first sample outside
//! ([`Error::OutOfRange`]). For an experiment — the excitation, duration, sampling, seed and
//! substeps all fixed — the drive is `A·s_k` with one shape `s_k` (peak 1, or RMS 1 for noise),
//! so the question is one of a single number: the largest `A*` whose run stays inside. Its
//! stroke is measured by the fraction of the range used,
//!
//! ```text
//! p(A) = max_k max(x_k / x_hi, x_k / x_lo)        (the run fits iff p ≤ 1)
//! ```
//!
//! which grows with `A`, nearly in proportion (a linear plant gives `p ∝ A`; quadratic drag makes
//! it grow more slowly). The search therefore extrapolates: from an amplitude `a` that fits with
//! fraction `p(a)`, the next trial is `a/p(a)` (just inside), kept strictly inside the bracket
//! `(largest that fits, smallest that does not)`, with a geometric bisection every third trial so
//! the bracket shrinks whatever the curvature. Trials are rounded down to three significant
//! figures, and the search ends when the next such number above the largest fitting one is known
//! not to fit: the answer is a value that was itself run and stayed inside, and (for a monotone
//! `p`) the next three-figure value above it leaves the range (within 1 % of `A*`).
//!
//! Each trial is a whole run of the same experiment (the rows are only scanned for `x`, not kept);
//! a trial that leaves the range stops at its first sample outside, so the cost is a few runs
//! (at most 24).

use crate::error::{Error, Result};
use crate::plant::Plant;
use crate::preset::Preset;
use crate::simulate::{COLUMNS, RowSink, SimulationConfig, simulate_to};

/// The most trials one search runs.
const MAX_TRIALS: usize = 24;
/// Below this amplitude (V) the search gives up: the plant leaves its range at rest.
const SMALLEST_AMPLITUDE_V: f64 = 1e-6;

/// The result of [`largest_amplitude_in_range`].
#[derive(Debug, Clone, PartialEq)]
pub struct AmplitudeLimit {
    /// The largest amplitude found to keep the run inside the range (V; peak, RMS for noise),
    /// three significant figures; 0 if none does.
    pub largest_v: f64,
    /// The fraction `p` of the range that run used (≤ 1).
    pub range_fraction: f64,
    /// The range of `x` (m).
    pub range_m: (f64, f64),
    /// Runs made.
    pub trials: usize,
}

/// An amplitude `m·10^e` with a three-digit mantissa `100 ≤ m ≤ 999`: the grid trials lie on.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ThreeFigures {
    mantissa: u32,
    exponent: i32,
}

impl ThreeFigures {
    /// The largest grid value at or below `a > 0`.
    fn at_or_below(a: f64) -> ThreeFigures {
        let mut exponent = a.log10().floor() as i32 - 2;
        let mut mantissa = (a / 10f64.powi(exponent) * (1.0 + 1e-12)).floor() as u32;
        if mantissa >= 1000 {
            mantissa /= 10;
            exponent += 1;
        } else if mantissa < 100 {
            mantissa = (a / 10f64.powi(exponent - 1) * (1.0 + 1e-12)).floor() as u32;
            exponent -= 1;
        }
        ThreeFigures { mantissa, exponent }
    }

    /// The next grid value above.
    fn next_up(self) -> ThreeFigures {
        if self.mantissa == 999 {
            ThreeFigures { mantissa: 100, exponent: self.exponent + 1 }
        } else {
            ThreeFigures { mantissa: self.mantissa + 1, ..self }
        }
    }

    fn value(self) -> f64 {
        // Exact decimal rounding: `m·10^e` as the nearest f64 (not a product of two roundings).
        format!("{}e{}", self.mantissa, self.exponent).parse().expect("a decimal number")
    }
}

/// Scans the rows of a trial run for the extremes of `x`.
struct Extremes {
    x_column: usize,
    min: f64,
    max: f64,
}

impl RowSink for Extremes {
    fn write_rows(&mut self, _first: usize, columns: &[&[f64]]) -> std::io::Result<()> {
        for &x in columns[self.x_column] {
            self.min = self.min.min(x);
            self.max = self.max.max(x);
        }
        Ok(())
    }
}

/// The largest amplitude at which the experiment `config` (its amplitude ignored, except as a
/// first upper bracket when it leaves the range) keeps the actuator tip inside the fourbar's
/// range; `None` when the preset's transmission has no range (linear, or a force-sensor load).
/// See the module docs for the search.
pub fn largest_amplitude_in_range(
    preset: &Preset,
    config: &SimulationConfig,
) -> Result<Option<AmplitudeLimit>> {
    let range_m = Plant::new(preset)?.x_range();
    let (lo, hi) = range_m;
    if !(lo.is_finite() && hi.is_finite()) {
        return Ok(None);
    }
    let x_column = COLUMNS.iter().position(|&c| c == "x_true").expect("an x_true column");
    let mut trials = 0;
    // Runs at amplitude `a`: the fraction of the range used, or None when the run left it.
    let mut trial = |a: f64| -> Result<Option<f64>> {
        trials += 1;
        let mut probe = config.clone();
        probe.amplitude_v = a;
        let mut extremes = Extremes { x_column, min: 0.0, max: 0.0 };
        match simulate_to(preset, &probe, &mut extremes, &mut |_| {}) {
            Ok(_) => Ok(Some((extremes.max / hi).max(extremes.min / lo))),
            Err(Error::OutOfRange { .. } | Error::Diverged { .. }) => Ok(None),
            Err(e) => Err(e),
        }
    };
    // The bracket: the largest grid value known to fit (with its fraction) and the smallest
    // amplitude known not to.
    let mut fits: Option<(ThreeFigures, f64)> = None;
    let mut leaves: Option<f64> = None;
    let start = config.amplitude_v.max(SMALLEST_AMPLITUDE_V);
    let mut next = ThreeFigures::at_or_below(start);
    for round in 0..MAX_TRIALS {
        let a = next.value();
        match trial(a)? {
            Some(fraction) if fraction <= 1.0 => fits = Some((next, fraction)),
            _ => leaves = Some(leaves.map_or(a, |l: f64| l.min(a))),
        }
        let candidate = match (fits, leaves) {
            (None, Some(l)) => {
                if l <= SMALLEST_AMPLITUDE_V {
                    break;
                }
                0.5 * l
            }
            (Some((f, fraction)), leaves) => {
                let f_v = f.value();
                let extrapolated = f_v / fraction.max(1e-12) * (1.0 - 2e-3);
                match leaves {
                    None => extrapolated.max(1.1 * f_v).min(10.0 * f_v),
                    Some(l) if round % 3 == 2 || !(extrapolated > f_v && extrapolated < l) => {
                        (f_v * l).sqrt()
                    }
                    Some(_) => extrapolated,
                }
            }
            (None, None) => unreachable!("every trial either fits or leaves"),
        };
        let mut snapped = ThreeFigures::at_or_below(candidate);
        if let Some((f, _)) = fits {
            if snapped.value() <= f.value() {
                snapped = f.next_up();
            }
            if leaves.is_some_and(|l| snapped.value() >= l) {
                break; // adjacent: the largest grid value that fits is found
            }
        }
        next = snapped;
    }
    Ok(Some(match fits {
        Some((f, range_fraction)) => AmplitudeLimit { largest_v: f.value(), range_fraction, range_m, trials },
        None => AmplitudeLimit { largest_v: 0.0, range_fraction: 0.0, range_m, trials },
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::excitation::ExcitationKind;

    #[test]
    fn three_figures_round_down_and_step_up() {
        let t = ThreeFigures::at_or_below(2.1349);
        assert_eq!(t.value(), 2.13);
        assert_eq!(t.next_up().value(), 2.14);
        assert_eq!(ThreeFigures::at_or_below(9.999).next_up().value(), 10.0);
        assert_eq!(ThreeFigures::at_or_below(0.05).value(), 0.05);
        assert_eq!(ThreeFigures::at_or_below(300.0).value(), 300.0);
    }

    /// The amplitude found fits, and the next three-figure value above it does not.
    #[test]
    fn the_largest_amplitude_fits_and_the_next_does_not() {
        let preset = Preset::builtin("hmf-2011").unwrap();
        let mut config = SimulationConfig::for_kind(&preset, ExcitationKind::Sine);
        config.duration_s = 0.1;
        config.amplitude_v = 8.0;
        let limit = largest_amplitude_in_range(&preset, &config).unwrap().expect("a fourbar has a range");
        assert!(limit.largest_v > 0.5 && limit.largest_v < 8.0, "{limit:?}");
        let run = |a: f64| {
            let mut c = config.clone();
            c.amplitude_v = a;
            crate::simulate(&preset, &c, &mut |_| {})
        };
        assert!(run(limit.largest_v).is_ok(), "{limit:?}");
        let above = ThreeFigures::at_or_below(limit.largest_v).next_up().value();
        assert!(matches!(run(above), Err(Error::OutOfRange { .. })), "{above} V should leave the range");
        // A linear transmission has no range.
        let linear = Preset::builtin("linear").unwrap();
        assert_eq!(
            largest_amplitude_in_range(&linear, &SimulationConfig::from_preset(&linear)).unwrap(),
            None
        );
    }
}
