//! Subspace identification (MOESP, PI-MOESP, N4SID, CVA) of a discrete-time model
//! `x[k+1] = A x[k] + B u[k] + K e[k]`, `y[k] = C x[k] + D u[k] + e[k]` from input/output data.
//!
//! # The data equation
//!
//! Stack `f` future samples of the outputs and inputs, starting at every time `k`, as the columns
//! of block Hankel matrices: `Y_f` (`l f × J`), `U_f` (`m f × J`), and `p` past samples as `Y_p`,
//! `U_p`, `W_p = [U_p; Y_p]` (`(m+l) p × J`), with `J = N − p − f + 1` columns per experiment.
//! Iterating the state equation `f` times gives the **data equation**
//!
//! ```text
//!   Y_f = Γ_f X_f + H_f U_f + (noise terms),
//!   Γ_f = [C; CA; …; CA^{f−1}]          (l f × n, the extended observability matrix)
//!   H_f = lower block-Toeplitz of D, CB, CAB, … (l f × m f)
//!   X_f = [x_p, x_{p+1}, …]              (n × J, the state sequence)
//! ```
//!
//! # Step 1: compress the data (the R factor)
//!
//! All that is needed of the `2(m+l)s × J` data matrix `H = [U_f; U_p; Y_p; Y_f]` (`s = p = f`) is
//! its triangular factor `H = L Qᵀ` (`L = Rᵀ`, `2(m+l)s` square, `Q` orthonormal): every product
//! of the data matrices the later steps need is a product of blocks of `L`, because `QᵀQ = I`. It
//! is obtained from the Gram matrix `HHᵀ = LLᵀ` (Cholesky), or by a QR factorisation of `Hᵀ` when
//! that is ill-conditioned (`cond(HHᵀ) > 1e14`). `L` is block lower triangular:
//!
//! ```text
//!   U_f = L11 Q1ᵀ,   W_p = L21 Q1ᵀ + L22 Q2ᵀ,   Y_f = L31 Q1ᵀ + L32 Q2ᵀ + L33 Q3ᵀ.
//! ```
//!
//! The Gram matrix needs no Hankel matrix ([`CorrelationAccumulator`]): with `w_t = [u_t; y_t]` and
//! the window `W = p + f`, its `(m+l) × (m+l)` blocks `G(t1, t2) = Σ_k w_{k+t1} w_{k+t2}ᵀ` depend
//! only on the lag `t2 − t1` but for the record's ends, so `W` lagged sums updated once a sample
//! (`W (m+l)²` multiply-adds) and the first and last `W − 1` samples give it exactly, in one pass
//! over data that may be streamed. Each experiment adds its own columns.
//!
//! # Step 2: project out the future inputs, weight, and take the SVD
//!
//! `H_f U_f` is removed by projecting onto the orthogonal complement of the row space of `U_f`
//! (`Π_{U_f⊥}`); the noise is removed by keeping only what the past `W_p` explains (the past is
//! uncorrelated with future noise). What remains is `Γ_f` times a state sequence: the oblique
//! projection `O = Y_f /_{U_f} W_p = Γ_f X̂_f`. The methods differ in the weights of `W1 O W2`:
//! MOESP decomposes `L32` (SLICOT's choice, whose singular values this module
//! reproduces), N4SID `O` itself, CVA the canonical correlations `(Y_f Π⊥ Y_fᵀ)^{−1/2} L32`.
//! PI-MOESP keeps only the past *inputs* as instruments (the `U_p` columns of `L32`): coloured
//! output noise, which the past outputs carry, then adds no states.
//!
//! Why `L32`: `Q1ᵀ` spans the future inputs' rows, so projecting them out (`Π_{U_f⊥}`) deletes
//! every `Q1ᵀ` term; of what remains of `Y_f`, `L32 Q2ᵀ` is the part the past explains and
//! `L33 Q3ᵀ` the rest. `O = L32 L22⁺ W_p`, and since `Q` is orthonormal a matrix times `Qᵀ` has the
//! singular values of the matrix. So each method decomposes a small block of `L`:
//!
//! | method | `W1` | `W2` | matrix decomposed |
//! |---|---|---|---|
//! | MOESP (SLICOT METH='M') | `I` | `Π_{U_f⊥}` | `L32` (`l f × (m+l) p`) |
//! | PI-MOESP | `I` | `Π_{U_f⊥}`, instruments `U_p` only | the first `m p` columns of `L32` |
//! | N4SID | `I` | `I` | `[L32 L22⁺ L21, L32 L22⁺ L22]` |
//! | CVA | `(Y_f Π_{U_f⊥} Y_fᵀ)^{−1/2}` | `Π_{U_f⊥}` | `W1 L32`, with `W1⁻² = L32 L32ᵀ + L33 L33ᵀ` |
//!
//! # Step 3: the order
//!
//! `W1 Γ_f X̂_f W2` has rank `n`: `n` singular values stand above the noise floor, the others are
//! zero without noise. [`Order::LargestGap`] takes the largest drop on a log scale (SLICOT's TOL < 0 rule);
//! [`Order::Auto`] validates the candidates on held-out data (see [`order`]).
//! The SVD `W1 O W2 = U₁ S₁ V₁ᵀ + U₂ S₂ V₂ᵀ` then gives `Γ_f = W1⁻¹ U₁ S₁^{1/2}` (`l f × n`), in
//! some state basis (any other differs by a similarity `T`).
//!
//! # Step 4: A and C from the shift invariance
//!
//! `C` is the first block row of `Γ_f`. Deleting the last block row (`Γ_↑`, `l(f−1) × n`) or the
//! first (`Γ_↓`) gives `Γ_↑ A = Γ_↓`, solved by least squares, `A = Γ_↑⁺ Γ_↓` (needs
//! `n ≤ l(f−1)`; the condition number of `Γ_↑` is reported).
//!
//! Nothing in the least squares keeps `A`'s eigenvalues inside the unit circle: with noise, or an
//! order above what the data show, some come out with `|z| ≥ 1`, and such a model's simulation
//! diverges. With `stable(true)` (the CLI's default) an unstable `A` is mended, and a warning says
//! which poles moved:
//! - with the data in memory, only the unstable poles are reflected, `z → 1/z̄`
//!   (`system::reflect_unstable_poles`: the Schur form reordered
//!   stable-first, the small unstable block `V Λ V⁻¹` replaced by `V Λ̄⁻¹ V⁻¹`). A reflected pole
//!   keeps its frequency and damping magnitude, so the resonances stay where the data put them.
//!   `B, D` and `x0` are then fitted by simulation error (step 5): the state regression of step 5
//!   belongs to the unreflected `A`;
//! - for a streamed record (only its correlations are at hand), or when the unstable block's
//!   eigenvectors are too ill-conditioned to reflect, `A` solves `Γ_f A = [Γ_↓; 0]` instead
//!   (Maciejowski's stable shift equation): padding the shifted matrix with a zero block row makes
//!   the least-squares `A` a contraction in the norm `Γ_fᵀ Γ_f`, so it is always stable, at the
//!   price of moving every pole a little.
//!
//! # Step 5: B, D, the noise covariances, x0
//!
//! The state sequences `X_i = Γ_f⁺ Z_i` and `X_{i+1} = Γ_{f−1}⁺ Z_{i+1}` (orthogonal projections of
//! the future outputs on past and future data, now and one step later) satisfy
//! `[X_{i+1}; Y_{i|i}] = [A; C] X_i + 𝒦(B, D) U_f + ρ`, linear in `B, D` (`(n+l) m f` equations,
//! `(n+l) m` unknowns); the residual `ρ` gives `[Q S; Sᵀ R] = ρρᵀ / N` (`N` all samples, SLICOT's convention) and the Kalman gain.
//! Alternatively ([`BdMethod::SimulationError`], SLICOT IB01CD) `B, D` and every experiment's
//! `x0` minimise the simulation error `Σ_k ‖y_k − C A^k x0 − Σ_{j<k} C A^{k−1−j} B u_j − D u_k‖²`.
//! Otherwise each `x0` is fitted afterwards by least squares on `y_k − ŷ_k(0) = C A^k x0`.
//!
//! # Reading the code
//!
//! Step 1 is `hankel.rs` (the accumulator, then the `R` factor by Cholesky or QR), step 2
//! `weights.rs`, step 3 [`order`], steps 4 and 5 `system.rs`, each with its derivation in its
//! module documentation. `steps.rs` runs steps 2–5 on one `R` factor, a function a step, and
//! [`Identification::run`] around them detrends, chooses the horizons, and (when asked) the
//! weighting and the order by held-out data.
//!
//! # Use
//!
//! ```
//! use lti::random::{InputSignal, input_signal};
//! use lti::{StateSpace, mat};
//! use subspace::data::Experiment;
//! use subspace::identify::{Identification, Method, Order};
//!
//! // A record of a known second-order model (poles 0.75 ± 0.58j) driven by white noise.
//! let truth = StateSpace::discrete(
//!     mat(&[&[1.5, -0.9], &[1.0, 0.0]]),
//!     mat(&[&[1.0], &[0.0]]),
//!     mat(&[&[0.2, 0.1]]),
//!     mat(&[&[0.5]]),
//!     0.08,
//! )?;
//! let u = input_signal(InputSignal::White, 1000, 1, 7);
//! let y = truth.simulate(u.as_ref(), None)?;
//! let experiments = [Experiment::new(u, y, "record")];
//!
//! let id = Identification::builder()
//!     .method(Method::Moesp)
//!     .horizon(15)
//!     .order(Order::Auto { max: None })
//!     .feedthrough(true)
//!     .build()?
//!     .run(&experiments, 0.08)?;
//! println!("{}", id.explanation);
//! assert_eq!(id.system.order(), 2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub(crate) mod hankel;
mod kron_lstsq;
mod linalg;
pub mod order;
mod steps;
mod stream;
pub(crate) mod system;
pub(crate) mod weights;

#[cfg(test)]
mod tests;

use crate::data::{Detrend, Experiment, Trend, detrend};
use faer::Mat;
use hankel::RFactor;
pub use hankel::{CorrelationAccumulator, ExperimentSummary, RFactorPath};
use lti::{Model, NoiseCovariance, Offsets, StateSpace};
pub use order::OrderCandidate;
use std::fmt;
use steps::Dims;
pub use stream::{ReadPath, StreamError, Streamed, X0_MAX_SAMPLES};
use system::BdProblem;
use thiserror::Error;
use weights::Blocks;

/// What can go wrong in identification. Each message says what the data or settings cannot support.
// The variants' fields are what their `#[error]` messages name; a doc line each would repeat them.
#[allow(missing_docs)]
#[derive(Debug, Error, Clone, PartialEq)]
pub enum IdentifyError {
    /// An experiment shorter than the horizon allows.
    #[error("{experiment}: {have} samples, but at least {need} are needed for these horizons")]
    TooFewSamples { experiment: String, have: usize, need: usize },
    /// The input does not excite the system enough for the requested horizon/order.
    #[error("the data are not persistently exciting: {0}")]
    NotPersistentlyExciting(String),
    /// An order that the horizon or the data cannot support.
    #[error("invalid order: {0}")]
    InvalidOrder(String),
    /// A horizon out of range.
    #[error("invalid horizon: {0}")]
    InvalidHorizon(String),
    /// Data of the wrong shape, or non-finite values.
    #[error("invalid data: {0}")]
    InvalidData(String),
    /// A numerical method failed.
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// The Cholesky factor of accumulated correlations is unusable; the QR path needs the data.
    #[error(
        "the correlation matrix is too ill-conditioned for its Cholesky factor (diagonal ratio {diagonal_ratio:.1e}); \
         the QR path needs the data themselves, not only their correlations"
    )]
    CholeskyUnusable {
        /// Smallest over largest diagonal entry of the attempted factor (0 when it failed outright).
        diagonal_ratio: f64,
    },
    /// An output that is zero in every sample: there is no response to identify.
    #[error(
        "output column `{output}` is zero in every sample{}: there is no response to identify a model from",
        if *after_detrending { " after detrending" } else { "" }
    )]
    ZeroOutput {
        /// The output's name.
        output: String,
        /// Whether it became zero by detrending (a constant output).
        after_detrending: bool,
    },
}

/// What the user should know about an identification that succeeded. The library never prints:
/// callers render these (`Display` gives one line each).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Warning {
    /// The maximum order asked for exceeds what the future horizon allows.
    MaxOrderReduced {
        /// The maximum asked for.
        asked: usize,
        /// The most the horizon allows.
        allowed: usize,
        /// The future horizon.
        future: usize,
    },
    /// Every order up to the maximum gave an unstable model; the largest singular-value gap was taken.
    EveryOrderUnstable {
        /// The largest order tried.
        max: usize,
    },
    /// The chosen order's singular value is at the rounding level of the largest.
    OrderAtRoundingLevel {
        /// The order.
        order: usize,
        /// `σ_n`.
        sigma_n: f64,
        /// `σ_1`.
        sigma_1: f64,
    },
    /// The unstable poles of `A` were reflected into the unit circle, and `B, D, x0` refitted.
    UnstablePolesReflected {
        /// The poles that moved, `z (|z|) → z' (|z'|)`.
        moved: String,
    },
    /// `A` was made stable by the stable shift equation, which moves every pole.
    UnstablePolesShifted {
        /// The poles that moved.
        moved: String,
    },
    /// The Riccati equation gave no Kalman gain.
    NoKalmanGain {
        /// Why.
        reason: String,
    },
    /// `x0` of a streamed record was estimated from its first samples only.
    InitialStateWindowCapped {
        /// How many.
        samples: usize,
    },
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::MaxOrderReduced { asked, allowed, future } => write!(
                f,
                "the maximum order {asked} was reduced to {allowed}, the most that the horizon f = {future} allows"
            ),
            Warning::EveryOrderUnstable { max } => {
                write!(f, "every order in 1..={max} gives an unstable model; the largest gap was taken")
            }
            Warning::OrderAtRoundingLevel { order, sigma_n, sigma_1 } => write!(
                f,
                "σ{order} = {sigma_n:.3e} is at the rounding level of σ1 = {sigma_1:.3e}: the data do not show {order} states"
            ),
            Warning::UnstablePolesReflected { moved } => write!(
                f,
                "A was unstable; its unstable poles were reflected into the unit circle (z → 1/z̄), the others kept: {moved}; \
                 B, D and x0 were then estimated by simulation-error least squares"
            ),
            Warning::UnstablePolesShifted { moved } => {
                write!(f, "A was unstable; the stable solution of Γ_f A = [Γ_↓; 0] moved the poles: {moved}")
            }
            Warning::NoKalmanGain { reason } => write!(f, "no Kalman gain: {reason}"),
            Warning::InitialStateWindowCapped { samples } => write!(
                f,
                "x0 was estimated from the first {samples} samples of each file (C Aᵗ decays slowly)"
            ),
        }
    }
}

impl serde::Serialize for Warning {
    /// As its one-line message (model provenance and `--json` summaries are read by people).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// The default horizon (see [`IdentificationBuilder::horizon`]).
fn default_horizon(order: &Order, m: usize, l: usize, shortest: Option<usize>) -> usize {
    let l = l.max(1);
    let least = |n: usize| n.div_ceil(l) + 1;
    let (s, need) = match order {
        Order::Fixed(n) | Order::Auto { max: Some(n) } | Order::LargestGap { max: Some(n) } => {
            ((n.div_ceil(l) + 2).max(10), least(*n).max(2))
        }
        Order::Auto { max: None } | Order::LargestGap { max: None } => (10, 2),
    };
    match shortest {
        Some(n_samples) => {
            let supported = (n_samples + 1) / (2 * (m + l + 1));
            s.min(supported.max(need))
        }
        None => s,
    }
}

/// An output that is zero in every sample of every experiment carries no information about the
/// system: [`IdentifyError::ZeroOutput`] naming it (`peaks`: the largest |sample| of each output,
/// after detrending `how`).
pub fn check_outputs_not_zero(names: &[String], peaks: &[f64], how: Detrend) -> Result<(), IdentifyError> {
    match names.iter().zip(peaks).find(|(_, p)| **p == 0.0) {
        Some((name, _)) => {
            Err(IdentifyError::ZeroOutput { output: name.clone(), after_detrending: how != Detrend::None })
        }
        None => Ok(()),
    }
}

/// [`check_outputs_not_zero`] of experiments in memory (already detrended by `how`).
pub fn check_experiment_outputs_not_zero(
    names: &[String],
    experiments: &[Experiment],
    how: Detrend,
) -> Result<(), IdentifyError> {
    let outputs = experiments.first().map_or(0, Experiment::n_outputs);
    let peaks: Vec<f64> = (0..outputs)
        .map(|j| experiments.iter().flat_map(|e| e.y.col_as_slice(j)).fold(0.0f64, |a, x| a.max(x.abs())))
        .collect();
    check_outputs_not_zero(names, &peaks, how)
}

/// The weighting of the projection (step 2 of the [module docs](crate::identify)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// MOESP with past inputs and outputs as instruments (SLICOT METH='M').
    Moesp,
    /// MOESP with past inputs only as instruments (Verhaegen's PI-MOESP): an output-error
    /// estimator whose `A` carries no noise dynamics.
    PiMoesp,
    /// N4SID: the unweighted oblique projection.
    N4sid,
    /// Canonical variate analysis.
    Cva,
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Method::Moesp => "MOESP",
            Method::PiMoesp => "PI-MOESP",
            Method::N4sid => "N4SID",
            Method::Cva => "CVA",
        })
    }
}

/// How the order is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// This order.
    Fixed(usize),
    /// By held-out validation when the data are at hand (see [`order`]), else the largest
    /// logarithmic gap among orders whose model is stable; at most `max` (default `l(f−1)`).
    Auto {
        /// The largest order considered.
        max: Option<usize>,
    },
    /// The largest logarithmic gap of the singular values (SLICOT's rule for `TOL < 0`), among
    /// orders whose model is stable; at most `max` (default `l(f−1)`).
    LargestGap {
        /// The largest order considered.
        max: Option<usize>,
    },
}

/// How `B` and `D` are estimated once `A` and `C` are known.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BdMethod {
    /// From the state sequences on the `R` factor (N4SID's least squares, SLICOT IB01PD METH='N');
    /// no pass over the data. `x0` is fitted afterwards.
    States,
    /// Simulation-error least squares jointly with each `x0` (SLICOT IB01CD); one pass over the
    /// data, `O(N m n³)`.
    SimulationError,
    /// B, D by SLICOT IB01BD METH='C' / IB01PD's N4SID least squares: the states in an orthonormal
    /// basis of `Γ`, the `N_i` blocks built from the estimated `Γ` itself, and `Q, Ry, S` from the
    /// residual of the unconstrained regression. No pass over the data;
    /// `x0` is fitted afterwards.
    N4sid,
}

/// Settings, validated by [`IdentificationBuilder::build`].
#[derive(Clone, Debug, PartialEq)]
pub struct Identification {
    method: Method,
    /// Whether the weighting is chosen from the data (see [`IdentificationBuilder::auto_method`]).
    auto_method: bool,
    horizons: Option<(usize, usize)>,
    order: Order,
    feedthrough: bool,
    stable: bool,
    bd_method: BdMethod,
    detrend: Detrend,
    initial_state: bool,
}

/// Builder for [`Identification`].
#[derive(Clone, Debug)]
pub struct IdentificationBuilder {
    settings: Identification,
}

impl Identification {
    /// Defaults: MOESP, horizon chosen from the order (see [`IdentificationBuilder::horizon`]),
    /// automatic order, with feedthrough, no stability constraint, `B, D` from the states.
    pub fn builder() -> IdentificationBuilder {
        IdentificationBuilder {
            settings: Identification {
                method: Method::Moesp,
                auto_method: false,
                horizons: None,
                order: Order::Auto { max: None },
                feedthrough: true,
                stable: false,
                bd_method: BdMethod::States,
                detrend: Detrend::None,
                initial_state: true,
            },
        }
    }
}

impl IdentificationBuilder {
    /// The weighting.
    pub fn method(mut self, method: Method) -> Self {
        self.settings.method = method;
        self.settings.auto_method = false;
        self
    }
    /// Chooses the weighting from the data: MOESP and PI-MOESP are each identified on the first
    /// two thirds of every experiment (with the order rule and stabilisation as set), and the one
    /// whose simulation fits the last third better is identified from all the data. PO-MOESP's past
    /// outputs make it the more efficient estimator when the noise is white; PI-MOESP's input-only
    /// instruments keep noise with dynamics of its own (a nonlinear plant's distortion, a resonant
    /// sensor) out of the states. Which one the data favour is a question for held-out data.
    /// Records too short to split use MOESP. [`Identified::method_reason`] says what was chosen.
    pub fn auto_method(mut self) -> Self {
        self.settings.auto_method = true;
        self
    }
    /// Equal past and future horizons `s` (SLICOT's NOBR). Without it, from the order and the
    /// channels: `max(10, ⌈n/l⌉ + 2)` for a fixed order `n` (or an automatic order with maximum
    /// `n`), else 10; `A` from the shift of `Γ_f` needs `n ≤ l(f − 1)`, so `l` outputs need only
    /// `⌈n/l⌉ + 1` block rows, and the correlation matrix has `2(m+l)s` rows, so a horizon sized
    /// for one output would cost a wide MIMO record `(m+l)²` times the memory for nothing. When
    /// the shortest record is known and too short for that `s`, the largest `s` it supports
    /// (`N ≥ 2s(m+l+1) − 1`) is used instead, down to the least the order needs.
    pub fn horizon(mut self, s: usize) -> Self {
        self.settings.horizons = Some((s, s));
        self
    }
    /// Separate past and future horizons.
    pub fn horizons(mut self, past: usize, future: usize) -> Self {
        self.settings.horizons = Some((past, future));
        self
    }
    /// The order, fixed or automatic.
    pub fn order(mut self, order: Order) -> Self {
        self.settings.order = order;
        self
    }
    /// Whether `D` is estimated (`false`: `D = 0`).
    pub fn feedthrough(mut self, on: bool) -> Self {
        self.settings.feedthrough = on;
        self
    }
    /// Whether an unstable `A` is replaced by a stable one (with a warning).
    pub fn stable(mut self, on: bool) -> Self {
        self.settings.stable = on;
        self
    }
    /// How `B, D` are estimated.
    pub fn bd_method(mut self, bd: BdMethod) -> Self {
        self.settings.bd_method = bd;
        self
    }
    /// Detrending of every channel of every experiment before identification (default: none).
    /// What was removed is kept as the model's operating point, [`Identified::offsets`], so that
    /// the model meets logged data again (see [`lti::offsets`]).
    pub fn detrend(mut self, how: Detrend) -> Self {
        self.settings.detrend = how;
        self
    }
    /// Whether each experiment's initial state `x0` is estimated (default: yes). Without it
    /// [`Identified::x0`] is empty, which saves a pass over the data when only the model's
    /// dynamics are wanted (simulation-error `B, D` estimate `x0` jointly all the same).
    pub fn initial_state(mut self, on: bool) -> Self {
        self.settings.initial_state = on;
        self
    }
    /// Checks the settings that do not depend on the data.
    pub fn build(self) -> Result<Identification, IdentifyError> {
        let s = &self.settings;
        match s.order {
            Order::Fixed(0) => {
                return Err(IdentifyError::InvalidOrder(
                    "order 0 has no dynamics to identify; ask for at least 1 state".into(),
                ));
            }
            Order::Auto { max: Some(0) } | Order::LargestGap { max: Some(0) } => {
                return Err(IdentifyError::InvalidOrder("the maximum order must be at least 1".into()));
            }
            _ => {}
        }
        if let Some((p, f)) = s.horizons
            && (p == 0 || f < 2)
        {
            return Err(IdentifyError::InvalidHorizon(format!(
                "the past horizon must be at least 1 and the future horizon at least 2 \
                 (Γ needs two block rows for the shift), got past {p}, future {f}"
            )));
        }
        Ok(self.settings)
    }
}

/// The identified model and everything learnt on the way.
#[derive(Clone, Debug)]
pub struct Identified {
    /// The model (discrete time, sample time `dt`).
    pub system: StateSpace,
    /// Kalman gain `K` (n × l) of the innovation form, when the noise covariances allow it.
    pub kalman_gain: Option<Mat<f64>>,
    /// Noise covariances `Q, R, S` from the residuals.
    pub noise_covariance: Option<NoiseCovariance>,
    /// Initial state per experiment (empty when identified from a stream).
    pub x0: Vec<Vec<f64>>,
    /// All singular values of the weighted projection.
    pub singular_values: Vec<f64>,
    /// The order used.
    pub order: usize,
    /// Why that order: a sentence that begins `order N:`.
    pub order_reason: String,
    /// Which factorisation produced the `R` factor.
    pub path: RFactorPath,
    /// Things the user should know (poles moved, tiny singular values, …).
    pub warnings: Vec<Warning>,
    /// The weighting that ran.
    pub method: Method,
    /// Why that weighting, when it was chosen from the data.
    pub method_reason: Option<String>,
    /// The teaching trace.
    pub explanation: Explanation,
    /// The operating point detrending removed (`None` without detrending).
    pub offsets: Option<Offsets>,
}

impl Identified {
    /// An [`lti::Model`] with `K`, the noise covariances and the first experiment's `x0`
    /// (names are defaults, `u1…`, `y1…`).
    pub fn model(&self) -> Model {
        let mut model = Model::new(self.system.clone());
        model.kalman_gain = self.kalman_gain.clone();
        model.noise_covariance = self.noise_covariance.clone();
        model.x0 = self.x0.first().cloned();
        model.offsets = self.offsets.clone();
        model
    }
}

/// The teaching trace of one identification; `Display` prints it step by step (the step numbers
/// of the fields' docs are the printed ones).
#[derive(Clone, Debug, PartialEq)]
pub struct Explanation {
    /// The weighting that ran.
    pub method: Method,
    /// Why that weighting, when it was chosen from the data.
    pub method_reason: Option<String>,
    /// Number of inputs `m`.
    pub inputs: usize,
    /// Number of outputs `l`.
    pub outputs: usize,
    /// Past horizon `p`: block rows of `U_p` and `Y_p`.
    pub past: usize,
    /// Future horizon `f`: block rows of `U_f` and `Y_f` (and of `Γ_f`).
    pub future: usize,
    /// Each experiment's name, samples `N` and Hankel columns `J = N − p − f + 1`.
    pub experiments: Vec<ExperimentSummary>,
    /// Hankel columns of all experiments together.
    pub columns: usize,
    /// Which factorisation produced the `R` factor (step 2).
    pub path: RFactorPath,
    /// Smallest over largest diagonal entry of the Cholesky factor (below 1e-7 the QR path ran).
    pub cholesky_diagonal_ratio: f64,
    /// Condition number of the input block `[U_f; U_p]` of `L`: persistence of excitation.
    pub input_condition: f64,
    /// The weighted matrix that was decomposed, in words (step 3).
    pub weighting: String,
    /// Rows × columns of that matrix.
    pub svd_matrix: (usize, usize),
    /// All its singular values, largest first.
    pub singular_values: Vec<f64>,
    /// The order `n` used.
    pub order: usize,
    /// Why that order (step 4).
    pub order_reason: String,
    /// The candidates of an automatic order chosen by held-out validation (empty otherwise).
    pub order_candidates: Vec<OrderCandidate>,
    /// Condition number of `Γ_↑` in the shift equation `Γ_↑ A = Γ_↓` (step 5).
    pub ac_condition: f64,
    /// Whether an unstable `A` was replaced by a stable one.
    pub stable_enforced: bool,
    /// How `B, D` were estimated (step 6): simulation error when reflected poles called for it.
    pub bd_method: BdMethod,
    /// Condition number of the `B, D` least-squares problem.
    pub bd_condition: f64,
    /// Condition number of each experiment's `x0` least squares (empty when none was fitted
    /// separately).
    pub x0_conditions: Vec<f64>,
    /// The noise covariances and Kalman gain, in words (step 8).
    pub kalman: String,
    /// Things the user should know, as in [`Identified::warnings`].
    pub warnings: Vec<Warning>,
}

impl fmt::Display for Explanation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (m, l, p, fu) = (self.inputs, self.outputs, self.past, self.future);
        let k = (m + l) * (p + fu);
        writeln!(f, "Subspace identification, {} weighting", self.method)?;
        if let Some(why) = &self.method_reason {
            writeln!(f, "   Weighting chosen: {why}")?;
        }
        writeln!(
            f,
            "1. Data: {} experiment(s), m = {m} input(s), l = {l} output(s).",
            self.experiments.len()
        )?;
        for (i, e) in self.experiments.iter().enumerate() {
            writeln!(
                f,
                "   experiment {}: {} — N = {} samples → J = N − p − f + 1 = {} Hankel columns",
                i + 1,
                e.source,
                e.samples,
                e.columns
            )?;
        }
        writeln!(
            f,
            "   Horizons: past p = {p}, future f = {fu} block rows. Block Hankel matrices (rows × columns):"
        )?;
        writeln!(
            f,
            "   U_p {}×J, U_f {}×J, Y_p {}×J, Y_f {}×J; stacked H = [U_f; U_p; Y_p; Y_f] is {k}×J with J = {} in all.",
            m * p,
            m * fu,
            l * p,
            l * fu,
            self.columns
        )?;
        writeln!(
            f,
            "   Data equation: Y_f = Γ_f X_f + H_f U_f + noise, Γ_f = [C; CA; …; CA^(f−1)] ({}×n).",
            l * fu
        )?;
        writeln!(
            f,
            "2. Compression: H = L Qᵀ with L = Rᵀ ({k}×{k}), from the {k}×{k} correlation matrix H Hᵀ"
        )?;
        writeln!(
            f,
            "   accumulated in one pass (W(m+l)² multiply-adds per sample, W = p + f = {}).",
            p + fu
        )?;
        match self.path {
            RFactorPath::Cholesky => writeln!(
                f,
                "   Path: Cholesky (smallest/largest diagonal of R = {:.2e}, well conditioned).",
                self.cholesky_diagonal_ratio
            )?,
            RFactorPath::Qr => writeln!(
                f,
                "   Path: QR of the data matrix, because the Cholesky factor was unusable (diagonal ratio {:.2e} < 1e-7).",
                self.cholesky_diagonal_ratio
            )?,
        }
        writeln!(
            f,
            "   Persistence of excitation: the {}×{} input block [U_f; U_p] of L has condition number {:.3e}.",
            m * (p + fu),
            m * (p + fu),
            self.input_condition
        )?;
        writeln!(f, "3. Projection: {}.", self.weighting)?;
        writeln!(f, "   SVD of a {}×{} matrix; singular values:", self.svd_matrix.0, self.svd_matrix.1)?;
        for (i, chunk) in self.singular_values.chunks(8).enumerate() {
            let line: Vec<String> = chunk.iter().map(|s| format!("{s:.4e}")).collect();
            writeln!(f, "   σ{}…: {}", i * 8 + 1, line.join("  "))?;
        }
        writeln!(f, "4. Order: {}", self.order_reason)?;
        for c in &self.order_candidates {
            writeln!(f, "   order {:>3}: {}", c.order, c.verdict)?;
        }
        let n = self.order;
        writeln!(f, "   Γ_f = W1⁻¹ U₁ S₁^(1/2) is {}×{n}; C = its first {l} row(s) ({l}×{n}).", l * fu)?;
        writeln!(
            f,
            "5. A ({n}×{n}) from the shift invariance Γ_↑ A = Γ_↓ ({}×{n} least squares), condition number of Γ_↑ = {:.3e}{}.",
            l * (fu - 1),
            self.ac_condition,
            if self.stable_enforced {
                "; A was replaced by the stable solution of Γ_f A = [Γ_↓; 0]"
            } else {
                ""
            }
        )?;
        match self.bd_method {
            BdMethod::States => writeln!(
                f,
                "6. B ({n}×{m}) and D ({l}×{m}) by least squares on the state sequences ({} equations), condition number {:.3e}.",
                (n + l) * m * fu,
                self.bd_condition
            )?,
            BdMethod::SimulationError => writeln!(
                f,
                "6. B ({n}×{m}), D ({l}×{m}) and x0 by simulation-error least squares over all samples, condition number {:.3e}.",
                self.bd_condition
            )?,
            BdMethod::N4sid => writeln!(
                f,
                "6. B ({n}×{m}) and D ({l}×{m}) by SLICOT IB01PD's N4SID least squares on the state sequences in an orthonormal basis ({} equations), condition number {:.3e}.",
                (n + l) * m * fu,
                self.bd_condition
            )?,
        }
        if !self.x0_conditions.is_empty() {
            let c: Vec<String> = self.x0_conditions.iter().map(|c| format!("{c:.3e}")).collect();
            writeln!(
                f,
                "7. x0 per experiment by least squares on y − ŷ(x0 = 0) = C A^k x0; condition numbers: {}.",
                c.join(", ")
            )?;
        }
        writeln!(f, "8. Noise: {}", self.kalman)?;
        for w in &self.warnings {
            writeln!(f, "   warning: {w}")?;
        }
        Ok(())
    }
}

impl Identification {
    /// `B, D` (and the state-equation residuals) by the settings' method from the R factor; the
    /// simulation-error estimate starts from these too.
    fn b_d(&self, problem: &BdProblem<'_>) -> Result<system::BdEstimate, IdentifyError> {
        match self.bd_method {
            BdMethod::N4sid => system::b_d_n4sid(problem),
            BdMethod::States | BdMethod::SimulationError => system::b_d_from_states(problem),
        }
    }

    /// The past and future horizons these settings use: as set, or the default rule of
    /// [`IdentificationBuilder::horizon`] for `m` inputs, `l` outputs and (when known) the shortest
    /// record of `shortest` samples. Callers that size memory before running use it.
    pub fn horizons_for(&self, m: usize, l: usize, shortest: Option<usize>) -> (usize, usize) {
        if let Some(h) = self.horizons {
            return h;
        }
        let s = default_horizon(&self.order, m, l, shortest);
        (s, s)
    }

    /// Identifies a model from one or several experiments of the same system, sampled every `dt` s.
    /// With [`IdentificationBuilder::detrend`], the experiments are detrended (on a copy) first.
    pub fn run(&self, experiments: &[Experiment], dt: f64) -> Result<Identified, IdentifyError> {
        if self.detrend == Detrend::None {
            return self.run_detrended(experiments, dt);
        }
        let mut copies = experiments.to_vec();
        let trends: Vec<Trend> = copies.iter_mut().map(|e| detrend(e, self.detrend)).collect();
        let mut id = self.run_detrended(&copies, dt)?;
        id.offsets = Trend::pooled_offsets(&trends, dt);
        Ok(id)
    }

    fn run_detrended(&self, experiments: &[Experiment], dt: f64) -> Result<Identified, IdentifyError> {
        if self.auto_method {
            return self.run_with_chosen_method(experiments, dt);
        }
        self.run_weighted(experiments, dt)
    }

    /// [`Self::run`] with the weighting chosen by held-out simulation fit.
    fn run_with_chosen_method(
        &self,
        experiments: &[Experiment],
        dt: f64,
    ) -> Result<Identified, IdentifyError> {
        let fixed = |method: Method| Identification { method, auto_method: false, ..self.clone() };
        let split = split_held_out(experiments, 0);
        let mut scores: Vec<(Method, Result<f64, String>)> = Vec::new();
        if let Some((estimation, held_out)) = &split {
            for method in [Method::Moesp, Method::PiMoesp] {
                let score = fixed(method)
                    .run_weighted(estimation, dt)
                    .map_err(|e| e.to_string())
                    .and_then(|id| held_out_fit(&id.system, held_out).map_err(|e| e.to_string()));
                scores.push((method, score));
            }
        }
        let fits: Vec<(Method, f64)> =
            scores.iter().filter_map(|(m, s)| s.as_ref().ok().map(|f| (*m, *f))).collect();
        let describe = |m: Method, s: &Result<f64, String>| match s {
            Ok(f) => format!("{m} {f:.2} %"),
            Err(e) => format!("{m} failed ({e})"),
        };
        let (chosen, reason) = match fits.iter().copied().fold(None, |best: Option<(Method, f64)>, c| {
            match best {
                Some(b) if b.1 >= c.1 => Some(b),
                _ => Some(c),
            }
        }) {
            Some((m, _)) => (
                m,
                format!(
                    "{m}, the better held-out simulation fit (identified on the first two thirds of each experiment, \
                     simulated on the last third): {}",
                    scores.iter().map(|(m, s)| describe(*m, s)).collect::<Vec<_>>().join(", ")
                ),
            ),
            None if split.is_none() => (
                Method::Moesp,
                "MOESP: the records are too short to hold out a third for choosing".to_string(),
            ),
            None => (
                Method::Moesp,
                format!(
                    "MOESP: neither weighting could be scored on held-out data ({})",
                    scores.iter().map(|(m, s)| describe(*m, s)).collect::<Vec<_>>().join(", ")
                ),
            ),
        };
        let other = if chosen == Method::Moesp { Method::PiMoesp } else { Method::Moesp };
        let (mut id, reason) = match fixed(chosen).run_weighted(experiments, dt) {
            Ok(id) => (id, reason),
            // What worked on two thirds can fail on the whole (a rank lost to rounding): the
            // other weighting then, said so.
            Err(first) => match fixed(other).run_weighted(experiments, dt) {
                Ok(id) => (
                    id,
                    format!("{other}: {chosen} was preferred ({reason}) but failed on all the data: {first}"),
                ),
                Err(_) => return Err(first),
            },
        };
        id.explanation.method_reason = Some(reason.clone());
        id.method_reason = Some(reason);
        Ok(id)
    }

    /// [`Self::run`] with the weighting as set.
    fn run_weighted(&self, experiments: &[Experiment], dt: f64) -> Result<Identified, IdentifyError> {
        let first = experiments
            .first()
            .ok_or_else(|| IdentifyError::InvalidData("no experiments were given".into()))?;
        let (m, l) = (first.u.ncols(), first.y.ncols());
        if m == 0 {
            return Err(IdentifyError::InvalidData(
                "no input columns: identification of purely stochastic (output-only) models is not supported"
                    .into(),
            ));
        }
        if l == 0 {
            return Err(IdentifyError::InvalidData("no output columns".into()));
        }
        check_dt(dt)?;
        let shortest = experiments.iter().map(|e| e.u.nrows()).min();
        let (past, future) = self.horizons_for(m, l, shortest);
        let need = (m + l + 1) * (past + future) - 1;
        for (i, e) in experiments.iter().enumerate() {
            hankel::check_experiment(e, m, l, i)?;
            if e.u.nrows() < need {
                return Err(IdentifyError::TooFewSamples {
                    experiment: format!("{} (experiment {})", e.source, i + 1),
                    have: e.u.nrows(),
                    need,
                });
            }
        }
        let dims = Dims { m, l, past, future };
        if let Order::Auto { max } = self.order {
            match self.validated_order(experiments, dt, max, past, future) {
                Ok(choice) => {
                    let fixed = Identification {
                        order: Order::Fixed(choice.order),
                        horizons: Some((past, future)),
                        ..self.clone()
                    };
                    let mut id = fixed.identify_all(experiments, dims, dt)?;
                    id.order_reason = choice.reason.clone();
                    id.explanation.order_reason = choice.reason;
                    id.explanation.order_candidates = choice.candidates;
                    return Ok(id);
                }
                Err(why) => {
                    let mut id = self.identify_all(experiments, dims, dt)?;
                    id.explanation.order_reason = format!("{} ({why})", id.explanation.order_reason);
                    id.order_reason = id.explanation.order_reason.clone();
                    return Ok(id);
                }
            }
        }
        self.identify_all(experiments, dims, dt)
    }

    /// One R factor of all the experiments, then [`Self::finish`].
    fn identify_all(
        &self,
        experiments: &[Experiment],
        dims: Dims,
        dt: f64,
    ) -> Result<Identified, IdentifyError> {
        let Dims { m, l, past, future } = dims;
        let mut acc = CorrelationAccumulator::new(m, l, past, future)?;
        for e in experiments {
            acc.push_experiment(e)?;
        }
        let rf = match RFactor::from_accumulator(&acc) {
            Ok(rf) => rf,
            Err((_, ratio)) => RFactor::from_qr(experiments, m, l, past, future, ratio)?,
        };
        self.finish(&rf, acc.experiments().to_vec(), dims, dt, Some(experiments))
    }

    /// The automatic order by held-out validation (see [`order`]): identified on the first two
    /// thirds of every experiment, each order `1..=max` scored by its simulation fit on the last
    /// third. `Err` says why the data could not be split or scored.
    fn validated_order(
        &self,
        experiments: &[Experiment],
        dt: f64,
        max: Option<usize>,
        past: usize,
        future: usize,
    ) -> Result<OrderChoice, String> {
        let (m, l) = (experiments[0].u.ncols(), experiments[0].y.ncols());
        let need = (m + l + 1) * (past + future) - 1;
        let (estimation, held_out) = split_held_out(experiments, need).ok_or_else(|| {
            format!(
                "the records are too short to hold out a third for validation (two thirds must have {need} samples \
                 for these horizons, one third at least {}); the largest gap among stable orders was taken",
                order::MIN_HELD_OUT
            )
        })?;
        let scored = (|| -> Result<(Vec<OrderCandidate>, usize), IdentifyError> {
            let mut acc = CorrelationAccumulator::new(m, l, past, future)?;
            for e in &estimation {
                acc.push_experiment(e)?;
            }
            let rf = match RFactor::from_accumulator(&acc) {
                Ok(rf) => rf,
                Err((_, ratio)) => RFactor::from_qr(&estimation, m, l, past, future, ratio)?,
            };
            let blocks = Blocks::new(m, l, past, future);
            let proj = weights::weighted_projection(&rf, blocks, self.method)?;
            let n_limit = (l * (future - 1)).min(proj.singular_values.len());
            let cap = max.unwrap_or(n_limit).min(n_limit);
            let samples: usize = estimation.iter().map(|e| e.n_samples()).sum();
            let score = |n| self.score_candidate(&rf, blocks, &proj, n, samples, dt, &estimation, &held_out);
            let candidates = match max {
                Some(_) => (1..=cap).map(score).collect(),
                None => order::scan_until_settled(cap, score, |c| c.held_out_fit_percent),
            };
            Ok((candidates, cap))
        })();
        let (mut candidates, cap) = scored.map_err(|e| {
            format!(
                "held-out validation was not possible: {e}; the largest gap among stable orders was taken"
            )
        })?;
        let best = candidates.iter().filter_map(|c| c.held_out_fit_percent.map(|f| (c.order, f))).fold(
            None,
            |acc: Option<(usize, f64)>, (n, f)| match acc {
                Some((_, b)) if b >= f => acc,
                _ => Some((n, f)),
            },
        );
        let Some((best_order, best_fit)) = best else {
            return Err(format!(
                "no order in 1..={cap} gave a stable model on the first two thirds of the data; \
                 the largest gap among stable orders was taken"
            ));
        };
        let tol = order::FIT_TOLERANCE_POINTS;
        // Candidate k is order k + 1: the rule the scan stopped by chooses here too.
        let fits: Vec<Option<f64>> = candidates.iter().map(|c| c.held_out_fit_percent).collect();
        let chosen = order::smallest_within_tolerance(&fits).unwrap_or(best_order);
        for c in &mut candidates {
            let mended = match c.largest_pole_modulus {
                Some(r) if r >= 1.0 => format!("unstable (largest |z| = {r:.4}), its poles reflected; "),
                _ => String::new(),
            };
            c.verdict = match (c.largest_pole_modulus, c.held_out_fit_percent) {
                (None, _) => std::mem::take(&mut c.verdict),
                (Some(r), None) => format!("rejected: unstable (largest |z| = {r:.4})"),
                (Some(_), Some(f)) if c.order == chosen => {
                    format!(
                        "chosen: {mended}held-out fit {f:.2} %, the smallest order within {tol} point of the best"
                    )
                }
                (Some(_), Some(f)) if f < best_fit - tol => format!(
                    "rejected: {mended}held-out fit {f:.2} % is more than {tol} point below the best, {best_fit:.2} % (order {best_order})"
                ),
                (Some(_), Some(f)) => format!(
                    "not needed: {mended}held-out fit {f:.2} % is within {tol} point of the best, but order {chosen} is smaller"
                ),
            };
        }
        let chosen_fit = candidates[chosen - 1].held_out_fit_percent.unwrap_or(best_fit);
        let scored_orders = candidates.len();
        let stopped = if scored_orders < cap {
            format!(
                "; orders {}..={cap} were not scored: the scan stops at twice the order it would choose, and at least \
                 {} orders beyond it, once the choice has not changed (--order-max N scores every order up to N)",
                scored_orders + 1,
                order::PLATEAU_ORDERS
            )
        } else {
            String::new()
        };
        let reason = format!(
            "order {chosen}: by held-out validation among orders 1..={scored_orders} (identified on the first two thirds of each \
             experiment, simulated on the last third): the smallest stable order whose fit ({chosen_fit:.2} %) is within \
             {tol} point of the best ({best_fit:.2} %, order {best_order}); the model was then identified from all the \
             data{stopped}"
        );
        Ok(OrderChoice { order: chosen, reason, candidates })
    }

    /// A candidate order's model from the estimation part, and its fit on the held-out part.
    #[allow(clippy::too_many_arguments)]
    fn score_candidate(
        &self,
        rf: &RFactor,
        blocks: Blocks,
        proj: &weights::WeightedProjection,
        n: usize,
        samples: usize,
        dt: f64,
        estimation: &[Experiment],
        held_out: &[Experiment],
    ) -> OrderCandidate {
        let l = held_out[0].y.ncols();
        let m = held_out[0].u.ncols();
        let attempt = || -> Result<(f64, Option<f64>), IdentifyError> {
            let gamma = proj.observability(n);
            let ac = system::a_c_from_observability(gamma.as_ref(), l, false)?;
            let rho = system::eigenvalues(&ac.a)?.iter().map(|z| z.norm()).fold(0.0, f64::max);
            if rho >= 1.0 {
                // Scored as it would be returned: mended like the final model (reflected poles,
                // B, D by simulation error on the estimation part), or rejected.
                let mended = if self.stable { system::reflect_unstable_poles(&ac.a)? } else { None };
                let Some(a) = mended else { return Ok((rho, None)) };
                let fit = system::simulation_least_squares(estimation, &a, &ac.c, m, self.feedthrough)?;
                let sys = StateSpace::discrete(a, fit.b, ac.c, fit.d, dt)
                    .map_err(|e| IdentifyError::Numerical(e.to_string()))?;
                return Ok((rho, Some(held_out_fit(&sys, held_out)?)));
            }
            let bd = self.b_d(&BdProblem {
                rf,
                blocks,
                gamma: gamma.as_ref(),
                a: &ac.a,
                c: &ac.c,
                m,
                feedthrough: self.feedthrough,
                samples,
            })?;
            let sys = StateSpace::discrete(ac.a, bd.b, ac.c, bd.d, dt)
                .map_err(|e| IdentifyError::Numerical(e.to_string()))?;
            Ok((rho, Some(held_out_fit(&sys, held_out)?)))
        };
        match attempt() {
            Ok((rho, fit)) => OrderCandidate {
                order: n,
                largest_pole_modulus: Some(rho),
                held_out_fit_percent: fit,
                verdict: String::new(),
            },
            Err(e) => OrderCandidate {
                order: n,
                largest_pole_modulus: None,
                held_out_fit_percent: None,
                verdict: format!("rejected: its model could not be computed ({e})"),
            },
        }
    }

    /// The singular values of the weighted projection (step 3) of a finished accumulator, the
    /// order's evidence, without identifying a model: for reading the order off (a scree plot)
    /// before choosing it. The weighting is the one set ([`IdentificationBuilder::auto_method`]
    /// chooses only when identifying, so MOESP here). Needs a usable Cholesky factor, as
    /// [`Self::run_accumulated`].
    pub fn singular_values(&self, acc: &CorrelationAccumulator) -> Result<Vec<f64>, IdentifyError> {
        let (m, l, past, future) = acc.dims();
        let rf = RFactor::from_accumulator(acc).map_err(|(e, _)| e)?;
        let projection = weights::weighted_projection(&rf, Blocks::new(m, l, past, future), self.method)?;
        Ok(projection.singular_values)
    }

    /// Identifies from a finished accumulator (a streamed record). Needs a usable Cholesky factor
    /// (the QR fallback needs the data); no `x0` is estimated and [`BdMethod::SimulationError`] is
    /// not available.
    pub fn run_accumulated(
        &self,
        acc: &CorrelationAccumulator,
        dt: f64,
    ) -> Result<Identified, IdentifyError> {
        let (m, l, past, future) = acc.dims();
        if m == 0 {
            return Err(IdentifyError::InvalidData("no input columns".into()));
        }
        check_dt(dt)?;
        if self.bd_method == BdMethod::SimulationError {
            return Err(IdentifyError::InvalidData(
                "simulation-error estimation of B and D needs the data, not only their correlations".into(),
            ));
        }
        let need = (m + l) * (past + future);
        if acc.columns() < need {
            return Err(IdentifyError::TooFewSamples {
                experiment: "the accumulated stream".into(),
                have: acc.columns(),
                need,
            });
        }
        let rf = RFactor::from_accumulator(acc).map_err(|(e, _)| e)?;
        self.finish(&rf, acc.experiments().to_vec(), Dims { m, l, past, future }, dt, None)
    }
}

fn check_dt(dt: f64) -> Result<(), IdentifyError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(IdentifyError::InvalidData(format!(
            "the sample time must be a positive number of seconds, got {dt}"
        )))
    }
}

/// The result of [`Identification::validated_order`].
struct OrderChoice {
    order: usize,
    reason: String,
    candidates: Vec<OrderCandidate>,
}

/// The first two thirds and the last third of every experiment, or `None` when a first part
/// would have fewer than `need` samples or a last part fewer than [`order::MIN_HELD_OUT`].
fn split_held_out(experiments: &[Experiment], need: usize) -> Option<(Vec<Experiment>, Vec<Experiment>)> {
    experiments
        .iter()
        .map(|e| {
            let n = e.n_samples();
            let cut = (2 * n).div_ceil(3);
            (cut >= need && n - cut >= order::MIN_HELD_OUT).then(|| (rows_of(e, 0, cut), rows_of(e, cut, n)))
        })
        .collect::<Option<Vec<_>>>()
        .map(|pairs| pairs.into_iter().unzip())
}

/// Samples `first..last` of an experiment.
fn rows_of(e: &Experiment, first: usize, last: usize) -> Experiment {
    Experiment {
        u: e.u.as_ref().subrows(first, last - first).to_owned(),
        y: e.y.as_ref().subrows(first, last - first).to_owned(),
        source: format!("{} (samples {}..={})", e.source, first + 1, last),
    }
}

/// The simulation fit (mean over outputs and experiments, %) of `sys` on `held_out`, each
/// experiment's initial state fitted by least squares; an unstable model scores an error.
fn held_out_fit(sys: &StateSpace, held_out: &[Experiment]) -> Result<f64, IdentifyError> {
    let numerical = |e: &dyn fmt::Display| IdentifyError::Numerical(e.to_string());
    if !sys.is_stable().map_err(|e| numerical(&e))? {
        return Err(IdentifyError::Numerical("the model is unstable".into()));
    }
    let (mut sum, mut count) = (0.0, 0usize);
    for v in held_out {
        let x0 = crate::validate::estimate_initial_state(sys, v).map_err(|e| numerical(&e))?;
        let simulated = sys.simulate(v.u.as_ref(), Some(&x0)).map_err(|e| numerical(&e))?;
        for i in 0..v.y.ncols() {
            let fit = lti::metrics::fit_percent(v.y.col_as_slice(i), simulated.col_as_slice(i))
                .map_err(|e| numerical(&e))?;
            sum += fit.max(-1e6);
            count += 1;
        }
    }
    Ok(sum / count.max(1) as f64)
}
