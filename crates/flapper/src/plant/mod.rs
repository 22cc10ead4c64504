//! The nonlinear plant: actuator, fourbar transmission, wing, compliant mount and sensors.
//!
//! ## Equation of motion (one mechanical coordinate, plus the mount)
//!
//! `x` is the actuator tip's deflection relative to the airframe (the transmission's input) and
//! `φ = g(x)` the flapping angle, `φ̇ = g'(x) ẋ`. Without a mount the kinetic and potential
//! energies are
//!
//! ```text
//! K = ½ m_a ẋ² + ½ J_φ g'(x)² ẋ²,        U = ½ k_a x² + ½ k_t g(x)²
//! ```
//!
//! and Lagrange's equation `d/dt ∂K/∂ẋ − ∂K/∂x + ∂U/∂x = Q` gives, with
//! `d/dt (J g'² ẋ) = J g'² ẍ + 2 J g' g'' ẋ²` and `∂K/∂x = J g' g'' ẋ²`,
//!
//! ```text
//! (m_a + J_φ g'²) ẍ + J_φ g' g'' ẋ² + k_a x + k_t g g' + g' r_cp F_D(φ̇, α) = F_a(t)
//! ```
//!
//! The generalised drag force is `g' r_cp F_D`: the drag `F_D` acts at `r_cp`, its moment about
//! the flapping axis is `r_cp F_D`, and a moment `M` on `φ` does the virtual work
//! `M δφ = M g' δx`. With `g = T x` and `F_D = b φ̇` this is eq. 13–17:
//! `m_eq = m_a + T² J_φ`, `b_eq = T² r_cp b`, `k_eq = k_a + T² k_t`.
//!
//! ## The mount (compliant "mechanical ground")
//!
//! The paper's identified `P_I` has a second resonance near 750 Hz that the one-degree-of-freedom
//! model lacks (§II: "vibration of components that are considered mechanical ground ... such as
//! the airframe"). Here the airframe — carrying the actuator's base and the transmission's ground
//! pivot — is a mass `m_m` on a spring `k_m` and damper `c_m` to the lab, moving by `z` along the
//! actuator's stroke. The tip's absolute velocity is `ż + ẋ`; the wing rotates about a pivot on the
//! airframe (its translational inertia is neglected with its mass). So
//!
//! ```text
//! K = ½ m_a (ẋ + ż)² + ½ J_φ g'² ẋ² + ½ m_m ż²,     U = ½ k_a x² + ½ k_t g² + ½ k_m z²
//! ```
//!
//! and, since the actuator force acts between base and tip (virtual work `F_a δx`),
//!
//! ```text
//! [m_a + J g'²   m_a      ] [ẍ]   [F_a − J g' g'' ẋ² − k_a x − k_t g g' − g' r_cp F_D − b_a ẋ]
//! [m_a           m_a + m_m] [z̈] = [−c_m ż − k_m z                                             ]
//! ```
//!
//! **The laser is fixed to the lab and measures the tip relative to the lab, `x + z`**, so the
//! mount mode appears in the measured output directly.
//!
//! For the actuator bench (`Load::ForceSensor`, Fig. 8) there is no transmission; the tip is held
//! by a force sensor of stiffness `k_s` fixed to the lab, adding `U_s = ½ k_s (x + z)²`, and the
//! mount is the clamp holding the actuator's base. The measured force is `k_s (x + z)`.
//!
//! ## Actuator and amplifier
//!
//! The amplifier is first order: `V̇ = 2π f_a (clip(G u, ±V_lim) − V)`. The actuator is a force
//! source behind its spring and mass: `F_a = F_b (V − h)/V_max`, optionally
//! - saturated: `F_a ← F_s tanh(F_a/F_s)`;
//! - hysteretic (Bouc–Wen, rate independent): `ḣ = a V̇ − β |V̇| h − γ V̇ |h|`;
//! - softened by the field: `k_a(V) = k_a (1 − κ |V|/V_max)`.
//!
//! ## Wing
//!
//! Drag and lift are quasi-steady (fwmav::aero, Dickinson's `C_D`, `C_L`):
//! `F_D = ½ρβ C_D(α) φ̇|φ̇|`, `F_L = ½ρβ C_L(α) φ̇²`. The angle of attack is either prescribed,
//! or from the **quasi-static passive rotation**: the pitch inertia is neglected (eq. 7–9: the
//! pitching mode holds 1/47 of the flapping mode's kinetic energy), so the hinge spring balances
//! the aerodynamic moment of the normal force `F_N = ½ρβ C_N(α) φ̇²`, `C_N = √(C_L² + C_D²)`,
//! acting `d_cp` behind the pitch axis:
//!
//! ```text
//! k_ψ (π/2 − α) = ½ρβ C_N(α) φ̇² d_cp        (α = 90°: wing vertical, no rotation)
//! ```
//!
//! whose root `α(|φ̇|)` is tabulated (bisection per node, cubic Hermite in between).
//!
//! ## Lift sensor
//!
//! The double-cantilever beam is `ÿ + 2ζω ẏ + ω² y = ω² F_v` on the vertical force
//! `F_v = F_L − m_w z̈_w`, the lift plus the inertial reaction of the wing's centre of mass, which
//! sits `d_w` behind the pitch axis at height `z_w = −d_w sin α`. To avoid `α̈`, the state is
//! `q = y + ω² m_w z_w`, which obeys `q̈ + 2ζω q̇ + ω² q = ω² F_L + 2ζω³ m_w ż_w + ω⁴ m_w z_w`
//! with `ż_w = −d_w cos α · α̇` and `α̇ = α'(|φ̇|) sign(φ̇) φ̈`.

pub(crate) mod tables;

use crate::error::{Error, Result};
use crate::preset::{Drag, Load, Preset, SensorKind, Transmission, WingRotation};
use fwmav::aero;
use std::f64::consts::{FRAC_PI_2, PI};
use tables::QuinticTable;

/// Number of state variables.
pub const STATES: usize = 10;
/// Number of mechanical states, the first entries of [`State`] (`x, ẋ, z, ż, h`): the ones that
/// feed back. The amplifier is exact, and the sensors only listen, so the simulation integrates
/// these alone on its critical path (see [`Plant::mechanics`]).
pub const MECHANICAL_STATES: usize = 5;
/// Indices into the state vector.
pub mod idx {
    /// Tip deflection relative to the airframe (m).
    pub const X: usize = 0;
    /// Its velocity (m/s).
    pub const XD: usize = 1;
    /// Mount displacement relative to the lab (m).
    pub const Z: usize = 2;
    /// Its velocity (m/s).
    pub const ZD: usize = 3;
    /// Bouc–Wen hysteresis variable (V).
    pub const H: usize = 4;
    /// Amplifier output voltage (V).
    pub const V: usize = 5;
    /// Output sensor filter state 1 (the filtered measurement).
    pub const S1: usize = 6;
    /// Output sensor filter state 2 (its rate, second order only).
    pub const S2: usize = 7;
    /// Lift sensor state `q` (N).
    pub const Q: usize = 8;
    /// Its rate (N/s).
    pub const QD: usize = 9;
}

/// The plant's state vector.
pub type State = [f64; STATES];
/// The mechanical part of the state (`x, ẋ, z, ż, h`).
pub type MechanicalState = [f64; MECHANICAL_STATES];
/// The lift sensor's state `(q, q̇)`.
pub type LiftSensorState = [f64; 2];

/// What the mechanics compute at one instant besides their derivative.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MechanicalSignals {
    /// Flapping angle (rad).
    pub phi: f64,
    /// Flapping velocity (rad/s).
    pub phidot: f64,
    /// Flapping acceleration (rad/s²).
    pub phiddot: f64,
    /// Drag (N), signed with `φ̇`.
    pub drag: f64,
    /// Actuator force (N).
    pub actuator_force: f64,
}

/// What the wing and the lift sensor give at one instant besides the sensor's derivative.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LiftSignals {
    /// Angle of attack (rad).
    pub alpha: f64,
    /// Lift (N).
    pub lift: f64,
    /// Lift-sensor reading before noise (N).
    pub lift_sensor: f64,
}

/// What the wing puts on the lift sensor at one instant (from `t`, `φ̇` and `φ̈`): the beam is
/// driven by the lift and by the height of the wing's mass, which moves as the wing pitches.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WingLoad {
    /// Angle of attack (rad).
    pub alpha: f64,
    /// Lift (N).
    pub lift: f64,
    /// The lift's rate (N/s).
    pub lift_rate: f64,
    /// Height of the wing's centre of mass above the hinge, `−c sin α` (m).
    pub z_w: f64,
    /// The height's rate (m/s).
    pub zd_w: f64,
}

/// Everything the plant computes at one instant besides the derivative.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Signals {
    /// Flapping angle (rad).
    pub phi: f64,
    /// Flapping velocity (rad/s).
    pub phidot: f64,
    /// Angle of attack (rad).
    pub alpha: f64,
    /// Drag (N), signed with `φ̇`.
    pub drag: f64,
    /// Lift (N).
    pub lift: f64,
    /// Actuator force (N).
    pub actuator_force: f64,
    /// The measured physical quantity before the sensor (m or N).
    pub measured: f64,
    /// Lift-sensor reading before noise (N).
    pub lift_sensor: f64,
}

#[derive(Debug, Clone)]
enum Kinematics {
    /// No transmission (actuator bench).
    None,
    Linear(f64),
    Table(QuinticTable<1>),
}

#[derive(Debug, Clone)]
enum Aero {
    Off,
    Linear {
        damping: f64,
    },
    /// Quasi-static wing: table of [α, drag magnitude, lift] in |φ̇|, plus the exact model beyond.
    QuasiStatic {
        table: QuinticTable<4>,
        wing: WingModel,
    },
    Prescribed {
        omega: f64,
        phase: f64,
        wing: WingModel,
    },
}

/// Coefficients of the quasi-steady wing.
#[derive(Debug, Clone, Copy)]
struct WingModel {
    half_rho_beta: f64,
    hinge_stiffness: f64,
    hinge_cp_offset: f64,
}

impl WingModel {
    fn normal_coefficient(alpha: f64) -> f64 {
        aero::lift_coefficient(alpha).hypot(aero::drag_coefficient(alpha))
    }

    /// Quasi-static angle of attack at flapping speed `s = |φ̇|` (bisection: the balance is
    /// monotone in α because `C_N` increases with α on [0, 90°]).
    fn quasi_static_alpha(&self, s: f64) -> f64 {
        let moment = self.half_rho_beta * s * s * self.hinge_cp_offset;
        if moment == 0.0 {
            return FRAC_PI_2;
        }
        let f = |a: f64| self.hinge_stiffness * (FRAC_PI_2 - a) - moment * Self::normal_coefficient(a);
        if f(0.0) <= 0.0 {
            return 0.0;
        }
        // Regula falsi with the Illinois modification (superlinear, ~10 evaluations where
        // bisection takes 60; the tables need three roots per node), keeping the bracket.
        let (mut lo, mut hi) = (0.0, FRAC_PI_2);
        let (mut f_lo, mut f_hi) = (f(lo), f(hi));
        let mut kept = 0i8; // which end the last two steps kept: +1 lo moved, −1 hi moved
        for _ in 0..200 {
            let secant = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
            let mid = if secant > lo && secant < hi { secant } else { 0.5 * (lo + hi) };
            if mid <= lo || mid >= hi {
                break; // the bracket is two adjacent numbers
            }
            let f_mid = f(mid);
            if f_mid > 0.0 {
                (lo, f_lo) = (mid, f_mid);
                if kept == 1 {
                    f_hi *= 0.5;
                }
                kept = 1;
            } else if f_mid < 0.0 {
                (hi, f_hi) = (mid, f_mid);
                if kept == -1 {
                    f_lo *= 0.5;
                }
                kept = -1;
            } else {
                return mid;
            }
        }
        if f_lo.abs() <= f_hi.abs() { lo } else { hi }
    }

    /// The same root by bisection (60 halvings), to check the regula falsi against.
    #[cfg(test)]
    fn quasi_static_alpha_by_bisection(&self, s: f64) -> f64 {
        let moment = self.half_rho_beta * s * s * self.hinge_cp_offset;
        let f = |a: f64| self.hinge_stiffness * (FRAC_PI_2 - a) - moment * Self::normal_coefficient(a);
        let (mut lo, mut hi) = (0.0, FRAC_PI_2);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// `dα/ds` by implicit differentiation of the balance.
    fn quasi_static_alpha_slope(&self, s: f64, alpha: f64) -> f64 {
        if alpha <= 0.0 || s == 0.0 {
            return 0.0;
        }
        let k = self.half_rho_beta * self.hinge_cp_offset;
        let cn = Self::normal_coefficient(alpha);
        let dcn = coefficient_slope(Self::normal_coefficient, alpha);
        -2.0 * k * cn * s / (self.hinge_stiffness + k * s * s * dcn)
    }

    /// [α, |drag|, lift, sin α] and their derivatives in `s`.
    fn quasi_static(&self, s: f64) -> [(f64, f64); 4] {
        let a = self.quasi_static_alpha(s);
        let da = self.quasi_static_alpha_slope(s, a);
        let dcd = coefficient_slope(aero::drag_coefficient, a);
        let dcl = coefficient_slope(aero::lift_coefficient, a);
        let cd = aero::drag_coefficient(a);
        let cl = aero::lift_coefficient(a);
        let q = self.half_rho_beta;
        [
            (a, da),
            (q * cd * s * s, q * (dcd * da * s * s + 2.0 * cd * s)),
            (q * cl * s * s, q * (dcl * da * s * s + 2.0 * cl * s)),
            (a.sin(), a.cos() * da),
        ]
    }
}

/// The slope of an aerodynamic coefficient `f(α)`, by a central difference of step 10⁻⁶ rad.
fn coefficient_slope(f: impl Fn(f64) -> f64, alpha: f64) -> f64 {
    let eps = 1e-6;
    (f(alpha + eps) - f(alpha - eps)) / (2.0 * eps)
}

/// `v · sign(s)`, with the sign of a zero `s` taken: the odd functions of `φ̇` are tabulated in
/// `|φ̇|`. Multiplying by ±1 is exact; it costs the mechanics 6 instructions a sample more than
/// SSE2's and/xor by intrinsics (an `unsafe` block), and about as much as flipping the bit by
/// `to_bits` or a branch on the sign.
#[inline(always)]
fn with_sign_of(v: f64, s: f64) -> f64 {
    v * 1f64.copysign(s)
}

/// The quasi-static wing at `φ̇` from its table (exactly beyond it).
#[inline(always)]
fn quasi_static_wing(table: &QuinticTable<4>, wing: &WingModel, phidot: f64) -> WingState {
    let s = phidot.abs();
    let [a, d, l, sa] = if s <= table.x_end() { table.eval_first(s) } else { wing.quasi_static(s) };
    WingState {
        alpha: a.0,
        drag: with_sign_of(d.0, phidot),
        lift: l.0,
        // The lift is even in φ̇: its slope in |φ̇| takes φ̇'s sign.
        dlift_dphidot: with_sign_of(l.1, phidot),
        lift_rate_t: 0.0,
        sin_alpha: sa.0,
        dsin_alpha_dphidot: with_sign_of(sa.1, phidot),
        sin_alpha_rate_t: 0.0,
    }
}

/// The quasi-static wing's drag alone (the same arithmetic as [`quasi_static_wing`]).
#[inline(always)]
fn quasi_static_drag(table: &QuinticTable<4>, wing: &WingModel, phidot: f64) -> f64 {
    let s = phidot.abs();
    let d = if s <= table.x_end() { table.eval_value(s, 1) } else { wing.quasi_static(s)[1].0 };
    with_sign_of(d, phidot)
}

/// The parts of the plant that are table lookups in the usual configuration (exact fourbar,
/// quasi-static wing), as functions: the simulation chooses them once per block, so that the
/// configuration is not matched in every RK4 stage.
pub(crate) trait PlantTables {
    /// `(g, g', g'')` at `x`.
    fn kinematics(&self, x: f64) -> (f64, f64, f64);
    /// The drag (N) at flapping velocity `phidot` and time `t`.
    fn drag(&self, t: f64, phidot: f64) -> f64;
    /// The wing at flapping velocity `phidot` and time `t`.
    fn wing(&self, t: f64, phidot: f64) -> WingState;
}

/// Any configuration: the plant's own `match`es.
pub(crate) struct AnyTables<'a>(pub(crate) &'a Plant);

impl PlantTables for AnyTables<'_> {
    #[inline(always)]
    fn kinematics(&self, x: f64) -> (f64, f64, f64) {
        self.0.kinematics(x)
    }
    #[inline(always)]
    fn drag(&self, t: f64, phidot: f64) -> f64 {
        self.0.drag(t, phidot)
    }
    #[inline(always)]
    fn wing(&self, t: f64, phidot: f64) -> WingState {
        self.0.wing(t, phidot)
    }
}

/// The exact fourbar and the quasi-static wing, straight from their tables.
pub(crate) struct FourbarQuasiStatic<'a> {
    fourbar: &'a QuinticTable<1>,
    table: &'a QuinticTable<4>,
    wing: &'a WingModel,
}

impl PlantTables for FourbarQuasiStatic<'_> {
    #[inline(always)]
    fn kinematics(&self, x: f64) -> (f64, f64, f64) {
        self.fourbar.eval(x)[0]
    }
    #[inline(always)]
    fn drag(&self, _t: f64, phidot: f64) -> f64 {
        quasi_static_drag(self.table, self.wing, phidot)
    }
    #[inline(always)]
    fn wing(&self, _t: f64, phidot: f64) -> WingState {
        quasi_static_wing(self.table, self.wing, phidot)
    }
}

/// The wing's instantaneous aerodynamic state.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WingState {
    alpha: f64,
    drag: f64,
    lift: f64,
    /// `∂L/∂φ̇` and `∂L/∂t` (the latter for a prescribed α(t)).
    dlift_dphidot: f64,
    lift_rate_t: f64,
    sin_alpha: f64,
    dsin_alpha_dphidot: f64,
    sin_alpha_rate_t: f64,
}

impl WingState {
    fn rigid(drag: f64) -> Self {
        WingState {
            alpha: FRAC_PI_2,
            drag,
            lift: 0.0,
            dlift_dphidot: 0.0,
            lift_rate_t: 0.0,
            sin_alpha: 1.0,
            dsin_alpha_dphidot: 0.0,
            sin_alpha_rate_t: 0.0,
        }
    }
}

/// The amplifier over one sample interval: the input is held, so the first-order amplifier's
/// output is exact, `V(t) = V* + (V₀ − V*) e^{−ω_a (t − t₀)}`, `V* = clip(G u)`.
///
/// The RK4 stages only ever ask for `V` at multiples of half a substep after `t₀`; the decay
/// factors there are computed once per run ([`DecayTable`]), which saves an `exp` per stage.
#[derive(Debug, Clone, Copy)]
pub struct Drive<'a> {
    t0: f64,
    v0: f64,
    target: f64,
    omega: f64,
    decay: Option<&'a DecayTable>,
}

/// `e^{−ω_a τ}` at `τ = j·h/2`, `j = 0, 1, …, 2·substeps`.
#[derive(Debug, Clone)]
pub struct DecayTable {
    half_step: f64,
    inv_half_step: f64,
    factors: Vec<f64>,
}

impl DecayTable {
    /// `e^{−ω_a j h/2}`.
    #[inline(always)]
    pub fn factor(&self, j: usize) -> f64 {
        self.factors[j]
    }

    /// `(V, V̇)` at `τ = j·h/2` into an interval that starts at `v0` and heads for `target`
    /// (the same arithmetic as [`Drive::voltage`] at a stage time).
    #[inline(always)]
    pub fn voltage(&self, omega: f64, v0: f64, target: f64, j: usize) -> (f64, f64) {
        let dv = (v0 - target) * self.factors[j];
        (target + dv, -omega * dv)
    }

    /// The table for bandwidth `omega` (rad/s), substep `h` and `substeps` per interval.
    pub fn new(omega: f64, h: f64, substeps: usize) -> DecayTable {
        let half_step = 0.5 * h;
        DecayTable {
            half_step,
            inv_half_step: 1.0 / half_step,
            factors: (0..=2 * substeps).map(|j| (-omega * half_step * j as f64).exp()).collect(),
        }
    }
}

impl Drive<'_> {
    /// A constant voltage (amplifier settled), for tests.
    pub fn constant(v: f64) -> Drive<'static> {
        Drive { t0: 0.0, v0: v, target: v, omega: 0.0, decay: None }
    }

    /// `(V, V̇)` at time `t`.
    #[inline]
    pub fn voltage(&self, t: f64) -> (f64, f64) {
        let tau = t - self.t0;
        let e = match self.decay {
            Some(d) => {
                let j = (tau * d.inv_half_step + 0.5).max(0.0) as usize;
                match d.factors.get(j) {
                    // Exactly a stage time (up to rounding of t): use the stored factor.
                    Some(f) if (tau - j as f64 * d.half_step).abs() <= 1e-9 * d.half_step => *f,
                    _ => (-self.omega * tau).exp(),
                }
            }
            None => (-self.omega * tau).exp(),
        };
        let dv = (self.v0 - self.target) * e;
        (self.target + dv, -self.omega * dv)
    }
}

/// The sensor's linear low-pass filter, advanced exactly over a step `h` for an input that is
/// the cubic Hermite interpolant of the measured quantity `m` and its rate `ṁ` at both ends:
/// `s(h) = Φ s(0) + Σ_j Γ_j c_j` with `c = [m₀, h ṁ₀, m₁, h ṁ₁]`. `Φ` and `Γ_j` are computed
/// once, from one matrix exponential (see `HermiteStep`). This keeps a filter far faster than
/// the mechanics out of the RK4 step (whose stability would otherwise bound the step).
#[derive(Debug, Clone)]
pub struct SensorFilter {
    phi: [[f64; 2]; 2],
    gamma: [[f64; 4]; 2],
    /// The step (s).
    h: f64,
}

impl SensorFilter {
    /// The filter of order 1 or 2 with bandwidth `omega` (rad/s), for step `h` (s).
    pub fn new(order: u32, omega: f64, h: f64) -> SensorFilter {
        let (a, b) = if order == 1 {
            ([[-omega, 0.0], [0.0, 0.0]], [omega, 0.0])
        } else {
            ([[0.0, 1.0], [-omega * omega, -std::f64::consts::SQRT_2 * omega]], [0.0, omega * omega])
        };
        let HermiteStep { mut phi, values, .. } = HermiteStep::new(a, b, h);
        let mut gamma: [[f64; 4]; 2] = std::array::from_fn(|i| std::array::from_fn(|j| values[j][i]));
        if order == 1 {
            // A first-order filter has one state: its second stays exactly 0.
            phi = [[phi[0][0], 0.0], [0.0, 0.0]];
            gamma[1] = [0.0; 4];
        }
        SensorFilter { phi, gamma, h }
    }

    /// Advances the filter state `(s₁, s₂)` over one step, from the measured quantity and its
    /// rate `(m, ṁ)` at the step's start to their values at its end.
    #[inline(always)]
    pub fn advance_between(&self, s1: &mut f64, s2: &mut f64, start: (f64, f64), end: (f64, f64)) {
        let h = self.h;
        self.advance(s1, s2, [start.0, h * start.1, end.0, h * end.1]);
    }

    /// Advances the filter state `(s₁, s₂)` over one step.
    #[inline]
    pub fn advance(&self, s1: &mut f64, s2: &mut f64, c: [f64; 4]) {
        let (a, b) = (*s1, *s2);
        let g = &self.gamma;
        *s1 = self.phi[0][0] * a
            + self.phi[0][1] * b
            + g[0][0] * c[0]
            + g[0][1] * c[1]
            + g[0][2] * c[2]
            + g[0][3] * c[3];
        *s2 = self.phi[1][0] * a
            + self.phi[1][1] * b
            + g[1][0] * c[0]
            + g[1][1] * c[1]
            + g[1][2] * c[2]
            + g[1][3] * c[3];
    }
}

/// The lift sensor's beam, `q̈ = ω²(F_L − q) − 2ζω q̇ + 2ζω³ m_w ż_w + ω⁴ m_w z_w`, advanced exactly
/// over a step `h` for inputs that are the cubic Hermite interpolants of the lift `F_L` and the
/// wing's height `z_w` from their values and rates at both ends (`ż_w` is the interpolant's
/// derivative): `q(h) = Φ q(0) + Σ_j Γ_j c_j` with
/// `c = [F₀, h Ḟ₀, F₁, h Ḟ₁, z₀, h ż₀, z₁, h ż₁]`, like [`SensorFilter`].
///
/// The beam (about 1 kHz) is the fastest part of the plant and only listens to it, so it is kept
/// out of the RK4 step, whose stability and phase error it would otherwise set: `ωh ≈ 0.6` at
/// 10 kHz. The wing is then evaluated once per step instead of at four stages.
#[derive(Debug, Clone)]
pub struct LiftSensorStep {
    phi: [[f64; 2]; 2],
    gamma: [[f64; 8]; 2],
    /// The step (s).
    h: f64,
    /// `ω² m_w`: the reading is `q − ω² m_w z_w`.
    reading_offset: f64,
}

impl LiftSensorStep {
    fn new(c: &LiftSensorCoefficients, h: f64) -> LiftSensorStep {
        let &LiftSensorCoefficients { w2, two_zeta_w, rate_gain, height_gain, reading_offset } = c;
        // The input `f(t) = ω² F_L + ω⁴ m_w z_w + 2ζω³ m_w ż_w` enters q̈.
        let HermiteStep { phi, values, rates } =
            HermiteStep::new([[0.0, 1.0], [-w2, -two_zeta_w]], [0.0, 1.0], h);
        let mut gamma = [[0.0; 8]; 2];
        for j in 0..4 {
            for i in 0..2 {
                gamma[i][j] = w2 * values[j][i];
                gamma[i][4 + j] = height_gain * values[j][i] + rate_gain / h * rates[j][i];
            }
        }
        LiftSensorStep { phi, gamma, h, reading_offset }
    }

    /// Advances the beam's state `(q, q̇)` over one step, from the wing's load at the step's
    /// start to its load at the end.
    #[inline(always)]
    pub fn advance_between(&self, q: &mut LiftSensorState, start: &WingLoad, end: &WingLoad) {
        let h = self.h;
        self.advance(
            q,
            [
                start.lift,
                h * start.lift_rate,
                end.lift,
                h * end.lift_rate,
                start.z_w,
                h * start.zd_w,
                end.z_w,
                h * end.zd_w,
            ],
        );
    }

    /// Advances the beam's state `(q, q̇)` over one step with the Hermite data `c`.
    #[inline(always)]
    pub fn advance(&self, q: &mut LiftSensorState, c: [f64; 8]) {
        let (a, b) = (q[0], q[1]);
        for (i, qi) in q.iter_mut().enumerate() {
            let g = &self.gamma[i];
            let inputs = g[3].mul_add(c[3], g[2].mul_add(c[2], g[1].mul_add(c[1], g[0] * c[0])));
            let height = g[7].mul_add(c[7], g[6].mul_add(c[6], g[5].mul_add(c[5], g[4] * c[4])));
            *qi = self.phi[i][1].mul_add(b, self.phi[i][0].mul_add(a, inputs + height));
        }
    }

    /// The reading (N) at state `q` and wing height `z_w`: the beam's deflection less the wing's
    /// static share.
    #[inline(always)]
    pub fn reading(&self, q: &LiftSensorState, z_w: f64) -> f64 {
        self.reading_offset.mul_add(-z_w, q[0])
    }
}

/// The cubic Hermite basis on `[0, 1]` for the data `[u₀, h u̇₀, u₁, h u̇₁]`, as coefficients of
/// `1, x, x², x³`: `H₀ = 1 − 3x² + 2x³`, `H₁ = x − 2x² + x³`, `H₂ = 3x² − 2x³`, `H₃ = x³ − x²`.
const HERMITE_BASIS: [[f64; 4]; 4] =
    [[1.0, 0.0, -3.0, 2.0], [0.0, 1.0, -2.0, 1.0], [0.0, 0.0, 3.0, -2.0], [0.0, 0.0, -1.0, 1.0]];

/// The exact step of a two-state linear system `ṡ = A s + b u(t)` over `[0, h]` for inputs `u`
/// that are the cubic Hermite basis functions `H_j(t/h)` or their derivatives `H_j'(t/h)` (in
/// `x = t/h`): `s(h) = Φ s(0) + Σ_j (values_j c_j)` for `u = Σ_j c_j H_j`, and likewise `rates`.
///
/// All of it comes from one matrix exponential (Van Loan's method). A polynomial input is the
/// output of a chain of integrators `w₀' = 0, w_k' = w_{k−1}` (in `x`), whose state from
/// `w(0) = e₀` is `w(x) = (1, x, x²/2, x³/6)`. With `u = w₃` fed to the system,
///
/// ```text
/// E = exp [ hA   h b e₃ᵀ ]     E₁₁ = Φ = e^{hA},  column m of E₁₂ = the response to x^{3−m}/(3−m)!
///         [ 0    N       ]
/// ```
///
/// because `(e^{Nx})₃ₘ = x^{3−m}/(3−m)!`: the responses to `1, x, x², x³` are `E₁₂` columns 3, 2,
/// 1, 0 times `0!, 1!, 2!, 3!`, and those to the basis are their combinations.
struct HermiteStep {
    phi: [[f64; 2]; 2],
    /// `values[j]`: the state at `h` from rest under `u = H_j(t/h)`.
    values: [[f64; 2]; 4],
    /// `rates[j]`: the same under `u = H_j'(t/h)`.
    rates: [[f64; 2]; 4],
}

impl HermiteStep {
    fn new(a: [[f64; 2]; 2], b: [f64; 2], h: f64) -> HermiteStep {
        let monomials = Self::monomial_responses(a, b, h);
        let combine = |coefficients: [f64; 4]| -> [f64; 2] {
            std::array::from_fn(|i| (0..4).map(|k| coefficients[k] * monomials.1[k][i]).sum())
        };
        let values = std::array::from_fn(|j| combine(HERMITE_BASIS[j]));
        let rates = std::array::from_fn(|j| {
            let c = HERMITE_BASIS[j];
            combine([c[1], 2.0 * c[2], 3.0 * c[3], 0.0])
        });
        HermiteStep { phi: monomials.0, values, rates }
    }

    /// `Φ` and the responses from rest to `u = (t/h)^k`, `k = 0..3`.
    fn monomial_responses(a: [[f64; 2]; 2], b: [f64; 2], h: f64) -> ([[f64; 2]; 2], [[f64; 2]; 4]) {
        // The state `(s₀, s₁, w₀, w₁, w₂, w₃)` in the time `x = t/h`.
        let f = lti::faer::Mat::from_fn(6, 6, |i, j| {
            if i < 2 && j < 2 {
                h * a[i][j]
            } else if i < 2 && j == 5 {
                h * b[i]
            } else if i >= 3 && j + 1 == i {
                1.0
            } else {
                0.0
            }
        });
        match lti::matfun::expm(f.as_ref()) {
            Ok(e) => {
                let factorial = [1.0, 1.0, 2.0, 6.0];
                (
                    std::array::from_fn(|i| std::array::from_fn(|j| e[(i, j)])),
                    std::array::from_fn(|k| std::array::from_fn(|i| factorial[k] * e[(i, 2 + 3 - k)])),
                )
            }
            // Only for a system whose exponential overflows (it never decays): integrate instead.
            Err(_) => fine_monomial_responses(a, b, h),
        }
    }
}

/// [`HermiteStep::monomial_responses`] by RK4 with steps of `h/2000` (the reference the exact
/// step is tested against, and its fallback).
fn fine_monomial_responses(a: [[f64; 2]; 2], b: [f64; 2], h: f64) -> ([[f64; 2]; 2], [[f64; 2]; 4]) {
    let run = |s0: [f64; 2], k: i32| {
        fine_response(s0, h, &|s: &[f64; 2], t: f64| {
            let u = if k < 0 { 0.0 } else { (t / h).powi(k) };
            std::array::from_fn(|i| a[i][0] * s[0] + a[i][1] * s[1] + b[i] * u)
        })
    };
    let (free0, free1) = (run([1.0, 0.0], -1), run([0.0, 1.0], -1));
    ([[free0[0], free1[0]], [free0[1], free1[1]]], std::array::from_fn(|k| run([0.0, 0.0], k as i32)))
}

/// `x(h)` of the two-state system `ẋ = rhs(x, t)` from `x0`, by RK4 with steps of `h/2000`.
fn fine_response(x0: [f64; 2], h: f64, rhs: &dyn Fn(&[f64; 2], f64) -> [f64; 2]) -> [f64; 2] {
    let fine = 2000;
    let dh = h / fine as f64;
    let mut s = x0;
    for i in 0..fine {
        let t = i as f64 * dh;
        let k1 = rhs(&s, t);
        let s2 = [s[0] + 0.5 * dh * k1[0], s[1] + 0.5 * dh * k1[1]];
        let k2 = rhs(&s2, t + 0.5 * dh);
        let s3 = [s[0] + 0.5 * dh * k2[0], s[1] + 0.5 * dh * k2[1]];
        let k3 = rhs(&s3, t + 0.5 * dh);
        let s4 = [s[0] + dh * k3[0], s[1] + dh * k3[1]];
        let k4 = rhs(&s4, t + dh);
        for j in 0..2 {
            s[j] += dh / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    s
}

/// The mount's terms of the mass matrix and its spring and damper.
#[derive(Debug, Clone, Copy)]
struct MountCoefficients {
    m_m: f64,
    /// `m_a + m_m`.
    m22: f64,
    k_m: f64,
    c_m: f64,
    /// `m_a m_m`, the determinant's constant part.
    m_a_m_m: f64,
    /// `J_φ (m_a + m_m)`, its coefficient of `g'²`.
    j_m22: f64,
}

/// The lift sensor `q̈ + 2ζω q̇ + ω² q = ω² F_L + 2ζω³ m_w ż_w + ω⁴ m_w z_w`, its products of
/// `ω`, `ζ` and the wing mass `m_w` computed once.
#[derive(Debug, Clone, Copy)]
struct LiftSensorCoefficients {
    /// `ω²`.
    w2: f64,
    /// `2ζω`.
    two_zeta_w: f64,
    /// `2ζω³ m_w`.
    rate_gain: f64,
    /// `ω⁴ m_w`.
    height_gain: f64,
    /// `ω² m_w`: the reading is `q − ω² m_w z_w`.
    reading_offset: f64,
}

/// The plant with every parameter resolved to a number, ready to integrate.
#[derive(Debug, Clone)]
pub struct Plant {
    m_a: f64,
    k_a: f64,
    b_a: f64,
    j_phi: f64,
    k_t: f64,
    r_cp: f64,
    k_s: f64,
    mount: Option<MountCoefficients>,
    force_per_volt: f64,
    saturation: Option<f64>,
    hysteresis: Option<(f64, f64, f64)>,
    /// `k_a κ / V_max` (N/m per V) of the softening `k_a(V) = k_a (1 − κ|V|/V_max)`.
    softening_per_volt: f64,
    amp_gain: f64,
    amp_limit: f64,
    amp_omega: f64,
    sensor_kind: SensorKind,
    sensor_order: u32,
    sensor_omega: f64,
    lift_sensor: Option<LiftSensorCoefficients>,
    lift_sensor_noise: f64,
    wing_cm: f64,
    kinematics: Kinematics,
    aero: Aero,
    x_range: (f64, f64),
}

/// Speeds beyond the table are evaluated exactly (slowly); the table covers typical strokes.
const AERO_TABLE_SPEED: f64 = 6000.0;
const AERO_TABLE_CELLS: usize = 1200;
const FOURBAR_CELLS: usize = 1000;

impl Plant {
    /// Builds the plant of a preset (tabulating the fourbar and the wing).
    pub fn new(preset: &Preset) -> Result<Plant> {
        let p = &preset.physical;
        let cfg = &preset.plant;
        let wing = WingModel {
            half_rho_beta: 0.5 * p.air_density * p.wing_coefficient,
            hinge_stiffness: p.hinge_stiffness,
            hinge_cp_offset: p.hinge_cp_offset,
        };
        let (kinematics, x_range) = match (cfg.load, cfg.transmission) {
            (Load::ForceSensor { .. }, _) => (Kinematics::None, (f64::NEG_INFINITY, f64::INFINITY)),
            (Load::Wing, Transmission::Linear { ratio }) => {
                (Kinematics::Linear(ratio), (f64::NEG_INFINITY, f64::INFINITY))
            }
            (Load::Wing, Transmission::Fourbar) => {
                let fb = p.fourbar;
                if !fb.assembles(0.0) {
                    return Err(Error::Config("the fourbar does not assemble at x = 0".into()));
                }
                // The assembly limits, by bisection outward from 0; the table stops short of them
                // because g' grows without bound there.
                let limit = |dir: f64| {
                    let (mut inside, mut outside) = (0.0, dir * 1e-6);
                    while fb.assembles(outside) && outside.abs() < 1.0 {
                        inside = outside;
                        outside *= 2.0;
                    }
                    for _ in 0..100 {
                        let mid = 0.5 * (inside + outside);
                        if fb.assembles(mid) {
                            inside = mid;
                        } else {
                            outside = mid;
                        }
                    }
                    inside
                };
                let (lo, hi) = (0.98 * limit(-1.0), 0.98 * limit(1.0));
                let table = QuinticTable::new(lo, hi, FOURBAR_CELLS, |x| {
                    [(fb.phi(x), fb.dphi_dx(x), fb.d2phi_dx2(x))]
                });
                (Kinematics::Table(table), (lo, hi))
            }
        };
        let aero = match (cfg.load, cfg.drag) {
            (Load::ForceSensor { .. }, _) | (_, Drag::Off) => Aero::Off,
            (_, Drag::Linear { damping }) => Aero::Linear { damping },
            (_, Drag::Quadratic) => match cfg.wing_rotation {
                WingRotation::QuasiStatic => Aero::QuasiStatic {
                    table: QuinticTable::new(0.0, AERO_TABLE_SPEED, AERO_TABLE_CELLS, |signed: f64| {
                        // The table's first node is half a cell below 0. The wing's functions of
                        // |φ̇| are functions of φ̇² (the loads are quadratic in it), so they extend
                        // to negative arguments as even functions: the same value and curvature,
                        // the opposite slope.
                        let (s, sign) = (signed.abs(), if signed < 0.0 { -1.0 } else { 1.0 });
                        // Second derivatives by central differences of the analytic slopes.
                        let d = 1e-3 * s.max(1.0);
                        let (lo, mid, hi) =
                            (wing.quasi_static(s - d), wing.quasi_static(s), wing.quasi_static(s + d));
                        std::array::from_fn(|k| (mid[k].0, sign * mid[k].1, (hi[k].1 - lo[k].1) / (2.0 * d)))
                    }),
                    wing,
                },
                WingRotation::Prescribed { frequency_hz, phase_rad } => {
                    Aero::Prescribed { omega: 2.0 * PI * frequency_hz, phase: phase_rad, wing }
                }
            },
        };
        let sensor = &preset.sensor;
        Ok(Plant {
            m_a: p.actuator_mass,
            k_a: p.actuator_stiffness,
            b_a: cfg.actuator_damping,
            j_phi: if matches!(kinematics, Kinematics::None) { 0.0 } else { p.wing_inertia },
            k_t: p.flexure_stiffness,
            r_cp: p.r_cp,
            k_s: match cfg.load {
                Load::ForceSensor { stiffness } => stiffness,
                Load::Wing => 0.0,
            },
            mount: preset.mount.map(|m| MountCoefficients {
                m_m: m.mass,
                m22: p.actuator_mass + m.mass,
                k_m: m.stiffness,
                c_m: m.damping,
                m_a_m_m: p.actuator_mass * m.mass,
                j_m22: if matches!(kinematics, Kinematics::None) { 0.0 } else { p.wing_inertia }
                    * (p.actuator_mass + m.mass),
            }),
            force_per_volt: p.blocked_force / p.blocked_force_voltage,
            saturation: cfg.force_saturation,
            hysteresis: cfg.hysteresis.map(|h| (h.a, h.beta_per_v, h.gamma_per_v)),
            softening_per_volt: p.actuator_stiffness * cfg.softening.unwrap_or(0.0) / p.blocked_force_voltage,
            amp_gain: preset.amplifier.gain,
            amp_limit: preset.amplifier.voltage_limit.unwrap_or(f64::INFINITY),
            amp_omega: 2.0 * PI * preset.amplifier.bandwidth_hz,
            sensor_kind: sensor.kind,
            sensor_order: sensor.filter_order,
            sensor_omega: 2.0 * PI * sensor.bandwidth_hz,
            lift_sensor: preset.lift_sensor.map(|l| {
                let (w, zeta, mw) = (2.0 * PI * l.natural_frequency_hz, l.damping_ratio, cfg.wing_mass);
                LiftSensorCoefficients {
                    w2: w * w,
                    two_zeta_w: 2.0 * zeta * w,
                    rate_gain: 2.0 * zeta * w * w * w * mw,
                    height_gain: w * w * w * w * mw,
                    reading_offset: w * w * mw,
                }
            }),
            lift_sensor_noise: preset.lift_sensor.map_or(0.0, |l| l.noise_rms),
            wing_cm: cfg.wing_cm_offset,
            kinematics,
            aero,
            x_range,
        })
    }

    /// The measured quantity (m or N) and its rate at state `s` (its first four entries,
    /// `x, ẋ, z, ż`, are read).
    #[inline]
    pub fn measured(&self, s: &[f64]) -> (f64, f64) {
        let (tip, tipd) = (s[idx::X] + s[idx::Z], s[idx::XD] + s[idx::ZD]);
        match self.sensor_kind {
            SensorKind::Laser => (tip, tipd),
            SensorKind::Force => (self.k_s * tip, self.k_s * tipd),
        }
    }

    /// The sensor filter for an integration step `h` (s).
    pub fn sensor_filter(&self, h: f64) -> SensorFilter {
        SensorFilter::new(self.sensor_order, self.sensor_omega, h)
    }

    /// The range of `x` the transmission model covers (m).
    pub fn x_range(&self) -> (f64, f64) {
        self.x_range
    }

    /// `(g, g', g'')` at `x`.
    #[inline]
    fn kinematics(&self, x: f64) -> (f64, f64, f64) {
        match &self.kinematics {
            Kinematics::None => (0.0, 0.0, 0.0),
            Kinematics::Linear(t) => (t * x, *t, 0.0),
            Kinematics::Table(tab) => tab.eval(x)[0],
        }
    }

    /// The wing at flapping velocity `phidot`: angle of attack, drag (signed), lift, `sin α` and
    /// `d(sin α)/dt` per unit `φ̈` (`d sin α/dφ̇`; for the prescribed rotation, the explicit time
    /// rate is returned in `WingState::sin_alpha_rate_t`).
    #[inline(always)]
    fn wing(&self, t: f64, phidot: f64) -> WingState {
        match &self.aero {
            Aero::Off => WingState::rigid(0.0),
            Aero::Linear { damping } => WingState::rigid(damping * phidot),
            Aero::QuasiStatic { table, wing } => quasi_static_wing(table, wing, phidot),
            Aero::Prescribed { omega, phase, wing } => {
                let (sn, cs) = (omega * t + phase).sin_cos();
                let alpha = FRAC_PI_2 - 0.25 * PI * cs.abs();
                let alpha_rate = 0.25 * PI * cs.signum() * sn * omega;
                let q = wing.half_rho_beta;
                let cl = aero::lift_coefficient(alpha);
                let dcl = coefficient_slope(aero::lift_coefficient, alpha);
                WingState {
                    alpha,
                    drag: q * aero::drag_coefficient(alpha) * phidot * phidot.abs(),
                    lift: q * cl * phidot * phidot,
                    dlift_dphidot: 2.0 * q * cl * phidot,
                    lift_rate_t: q * dcl * alpha_rate * phidot * phidot,
                    sin_alpha: alpha.sin(),
                    dsin_alpha_dphidot: 0.0,
                    sin_alpha_rate_t: alpha.cos() * alpha_rate,
                }
            }
        }
    }

    /// The drag (N) at flapping velocity `phidot` and time `t`: [`Plant::wing`]'s drag without
    /// the rest of the wing (the same arithmetic), for the mechanics.
    #[inline(always)]
    fn drag(&self, t: f64, phidot: f64) -> f64 {
        match &self.aero {
            Aero::QuasiStatic { table, wing } => quasi_static_drag(table, wing, phidot),
            _ => self.wing(t, phidot).drag,
        }
    }

    /// The drag (N) at flapping velocity `phidot` and time `t`.
    pub fn drag_at(&self, t: f64, phidot: f64) -> f64 {
        self.drag(t, phidot)
    }

    /// The angle of attack (rad) at flapping velocity `phidot` and time `t`.
    pub fn alpha_at(&self, t: f64, phidot: f64) -> f64 {
        self.wing(t, phidot).alpha
    }

    /// The amplifier's bandwidth `ω_a` (rad/s) and its target voltage for drive `u` (V).
    #[inline]
    pub fn amplifier(&self, u: f64) -> (f64, f64) {
        (self.amp_omega, self.amplifier_target(u))
    }

    /// The drive over one sample interval starting at `t0` with amplifier voltage `v0`.
    pub fn drive<'a>(&self, t0: f64, v0: f64, u: f64, decay: Option<&'a DecayTable>) -> Drive<'a> {
        Drive { t0, v0, target: self.amplifier_target(u), omega: self.amp_omega, decay }
    }

    /// The amplifier's decay factors for substep `h`.
    pub fn decay_table(&self, h: f64, substeps: usize) -> DecayTable {
        DecayTable::new(self.amp_omega, h, substeps)
    }

    /// The amplifier's target voltage for drive `u`.
    #[inline]
    fn amplifier_target(&self, u: f64) -> f64 {
        (self.amp_gain * u).clamp(-self.amp_limit, self.amp_limit)
    }

    /// The actuator force and the (field-dependent) actuator stiffness at voltage `v`.
    #[inline]
    fn actuator(&self, v: f64, h: f64) -> (f64, f64) {
        let mut f = self.force_per_volt * (v - h);
        if let Some(fs) = self.saturation {
            f = fs * (f / fs).tanh();
        }
        // k_a (1 − κ|V|/V_max), with k_a κ/V_max computed once.
        let k = self.softening_per_volt.mul_add(-v.abs(), self.k_a);
        (f, k)
    }

    /// The derivative of the integrated states and the instantaneous signals at `(t, s)` under
    /// `drive`. The amplifier voltage comes from the drive (exact), the sensor filter is advanced
    /// outside (see [`SensorFilter`]); their derivatives are set to zero here.
    #[inline]
    pub fn evaluate(&self, t: f64, drive: &Drive<'_>, s: &State, ds: &mut State) -> Signals {
        let (v, vdot) = drive.voltage(t);
        self.evaluate_at(t, v, vdot, s, ds)
    }

    /// [`Plant::evaluate`] with the amplifier output `(V, V̇)` at `t` given: the
    /// [mechanics](Plant::mechanics), then the [lift sensor](Plant::lift_sensor) on them.
    #[inline(always)]
    pub fn evaluate_at(&self, t: f64, v: f64, vdot: f64, s: &State, ds: &mut State) -> Signals {
        let mechanical: MechanicalState = s[..MECHANICAL_STATES].try_into().expect("5 of 10");
        let (dm, m) = self.mechanics(t, v, vdot, mechanical);
        let mut dq = [0.0; 2];
        let l = self.lift_sensor(t, m.phidot, m.phiddot, &[s[idx::Q], s[idx::QD]], &mut dq);
        ds[..MECHANICAL_STATES].copy_from_slice(&dm);
        ds[idx::V] = 0.0;
        ds[idx::S1] = 0.0;
        ds[idx::S2] = 0.0;
        ds[idx::Q] = dq[0];
        ds[idx::QD] = dq[1];
        Signals {
            phi: m.phi,
            phidot: m.phidot,
            alpha: l.alpha,
            drag: m.drag,
            lift: l.lift,
            actuator_force: m.actuator_force,
            measured: self.measured(s).0,
            lift_sensor: l.lift_sensor,
        }
    }

    /// The derivative of the mechanical states `(x, ẋ, z, ż, h)` at `(t, s)` with the amplifier
    /// output `(V, V̇)`, and the signals the sensors need. This is everything that feeds back:
    /// the sensors are driven by it and do not act on it.
    #[inline(always)]
    pub fn mechanics(
        &self,
        t: f64,
        v: f64,
        vdot: f64,
        s: MechanicalState,
    ) -> (MechanicalState, MechanicalSignals) {
        self.mechanics_with::<false>(&AnyTables(self), t, v, vdot, s)
    }

    /// [`Plant::mechanics`] with the table lookups given (see [`Plant::direct_tables`]);
    /// `LINEAR_ACTUATOR` (only where [`Plant::linear_actuator`] holds) leaves out the actuator's
    /// nonlinearities, which are then exactly nothing: the same bits, fewer instructions.
    #[inline(always)]
    pub(crate) fn mechanics_with<const LINEAR_ACTUATOR: bool>(
        &self,
        tables: &impl PlantTables,
        t: f64,
        v: f64,
        vdot: f64,
        s: MechanicalState,
    ) -> (MechanicalState, MechanicalSignals) {
        let (x, xd) = (s[idx::X], s[idx::XD]);
        let (z, zd) = (s[idx::Z], s[idx::ZD]);
        let (g, g1, g2) = tables.kinematics(x);
        let phidot = g1 * xd;
        let drag = tables.drag(t, phidot);
        let (fa, k_a) =
            if LINEAR_ACTUATOR { (self.force_per_volt * v, self.k_a) } else { self.actuator(v, s[idx::H]) };
        let tip = x + z;
        // The generalised force on x is `q1 = q_rest − g' r_cp F_D`. The drag is the last input
        // to be known in an RK4 stage (it needs φ̇, which needs the stage's ẋ, then a table
        // lookup), so the accelerations are written as `(part without drag) − (coefficient)·F_D`
        // with everything else computed while the drag is looked up: one multiply-add after it.
        let q_rest = fa
            - k_a.mul_add(x, xd.mul_add((self.j_phi * g1 * g2).mul_add(xd, self.b_a), (self.k_t * g) * g1))
            - self.k_s * tip;
        let drag_arm = g1 * self.r_cp;
        let m11 = self.j_phi.mul_add(g1 * g1, self.m_a);
        let (xdd, zdd) = match self.mount {
            None => {
                let inv_m11 = 1.0 / m11;
                ((-drag_arm * inv_m11).mul_add(drag, q_rest * inv_m11), 0.0)
            }
            Some(MountCoefficients { m22, k_m, c_m, m_a_m_m, j_m22, .. }) => {
                let q2 = -(c_m.mul_add(zd, k_m * z) + self.k_s * tip);
                // det = m11 m22 − m_a² = J g'² m22 + m_a m_m.
                let inv_det = 1.0 / j_m22.mul_add(g1 * g1, m_a_m_m);
                let (a, b) = (m22 * inv_det, self.m_a * inv_det);
                (
                    (-a * drag_arm).mul_add(drag, a.mul_add(q_rest, -b * q2)),
                    (b * drag_arm).mul_add(drag, (m11 * inv_det).mul_add(q2, -b * q_rest)),
                )
            }
        };
        let hd = match self.hysteresis {
            _ if LINEAR_ACTUATOR => 0.0,
            None => 0.0,
            Some((a, beta, gamma)) => {
                let h = s[idx::H];
                a * vdot - beta * vdot.abs() * h - gamma * vdot * h.abs()
            }
        };
        let phiddot = g1.mul_add(xdd, g2 * xd * xd);
        ([xd, xdd, zd, zdd, hd], MechanicalSignals { phi: g, phidot, phiddot, drag, actuator_force: fa })
    }

    /// The wing at `(t, φ̇)` and the derivative of the lift sensor's state `q = (q, q̇)` driven by
    /// it (`φ̈` gives the wing's pitch rate through `α'(|φ̇|)`); without a lift sensor `dq = 0`.
    /// (The simulation advances the sensor exactly instead, see [`LiftSensorStep`].)
    #[inline]
    pub fn lift_sensor(
        &self,
        t: f64,
        phidot: f64,
        phiddot: f64,
        q: &LiftSensorState,
        dq: &mut LiftSensorState,
    ) -> LiftSignals {
        let load = self.wing_load_with(&AnyTables(self), t, phidot, phiddot);
        let lift_sensor = match self.lift_sensor {
            None => {
                dq[0] = 0.0;
                dq[1] = 0.0;
                0.0
            }
            Some(LiftSensorCoefficients { w2, two_zeta_w, rate_gain, height_gain, reading_offset }) => {
                dq[0] = q[1];
                // ω²(F_L − q) − 2ζω q̇ + 2ζω³ m_w ż_w + ω⁴ m_w z_w
                dq[1] = w2.mul_add(
                    load.lift - q[0],
                    rate_gain.mul_add(load.zd_w, height_gain.mul_add(load.z_w, -two_zeta_w * q[1])),
                );
                reading_offset.mul_add(-load.z_w, q[0])
            }
        };
        LiftSignals { alpha: load.alpha, lift: load.lift, lift_sensor }
    }

    /// The wing's load on the lift sensor at `(t, φ̇, φ̈)` (`φ̈` gives the rates through the
    /// slopes in `φ̇`).
    pub fn wing_load(&self, t: f64, phidot: f64, phiddot: f64) -> WingLoad {
        self.wing_load_with(&AnyTables(self), t, phidot, phiddot)
    }

    /// [`Plant::wing_load`] with the table lookups given (see [`Plant::direct_tables`]).
    #[inline(always)]
    pub(crate) fn wing_load_with(
        &self,
        tables: &impl PlantTables,
        t: f64,
        phidot: f64,
        phiddot: f64,
    ) -> WingLoad {
        let wing = tables.wing(t, phidot);
        WingLoad {
            alpha: wing.alpha,
            lift: wing.lift,
            lift_rate: wing.dlift_dphidot.mul_add(phiddot, wing.lift_rate_t),
            z_w: -self.wing_cm * wing.sin_alpha,
            zd_w: -self.wing_cm * wing.dsin_alpha_dphidot.mul_add(phiddot, wing.sin_alpha_rate_t),
        }
    }

    /// The lift sensor advanced exactly over steps of `h` (s), if one is fitted.
    pub fn lift_sensor_step(&self, h: f64) -> Option<LiftSensorStep> {
        self.lift_sensor.map(|c| LiftSensorStep::new(&c, h))
    }

    /// Whether the actuator is the linear one: no saturation, hysteresis or softening (then
    /// the hysteresis state stays at its rest value, 0).
    pub(crate) fn linear_actuator(&self) -> bool {
        self.saturation.is_none() && self.hysteresis.is_none() && self.softening_per_volt == 0.0
    }

    /// The direct table lookups when the plant has the exact fourbar and the quasi-static wing
    /// (the usual configuration), for [`Plant::mechanics_with`] and [`Plant::wing_load_with`].
    pub(crate) fn direct_tables(&self) -> Option<FourbarQuasiStatic<'_>> {
        match (&self.kinematics, &self.aero) {
            (Kinematics::Table(fourbar), Aero::QuasiStatic { table, wing }) => {
                Some(FourbarQuasiStatic { fourbar, table, wing })
            }
            _ => None,
        }
    }

    /// RMS of the lift sensor's white noise (N; 0 without a lift sensor).
    pub fn lift_sensor_noise(&self) -> f64 {
        self.lift_sensor_noise
    }

    /// The state at rest with zero drive (the lift sensor's `q` offset by the wing's weight arm).
    pub fn rest_state(&self) -> State {
        let mut s = [0.0; STATES];
        if let Some(l) = self.lift_sensor {
            let sin_alpha = self.wing(0.0, 0.0).sin_alpha;
            s[idx::Q] = l.reading_offset * (-self.wing_cm * sin_alpha);
        }
        s
    }

    /// Mechanical energy `K + U` (J) of the actuator, transmission, wing, mount and force sensor.
    pub fn mechanical_energy(&self, s: &State) -> f64 {
        let (x, xd, z, zd) = (s[idx::X], s[idx::XD], s[idx::Z], s[idx::ZD]);
        let (g, g1, _) = self.kinematics(x);
        let (_, k_a) = self.actuator(s[idx::V], s[idx::H]);
        let (m_m, k_m) = self.mount.map(|m| (m.m_m, m.k_m)).unwrap_or((0.0, 0.0));
        0.5 * self.m_a * (xd + zd).powi(2)
            + 0.5 * self.j_phi * (g1 * xd).powi(2)
            + 0.5 * m_m * zd * zd
            + 0.5 * k_a * x * x
            + 0.5 * self.k_t * g * g
            + 0.5 * k_m * z * z
            + 0.5 * self.k_s * (x + z).powi(2)
    }
}

#[cfg(test)]
mod tests;
