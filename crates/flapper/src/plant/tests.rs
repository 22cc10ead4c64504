use super::*;
use crate::integrator::rk4_step;
use crate::preset::{Drag, Preset};

fn conservative_hmf(with_mount: bool) -> Plant {
    let mut preset = Preset::builtin("hmf-2011").unwrap();
    preset.plant.drag = Drag::Off;
    preset.plant.actuator_damping = 0.0;
    preset.plant.hysteresis = None;
    preset.plant.softening = None;
    preset.lift_sensor = None;
    preset.mount = if with_mount {
        preset.mount.map(|mut m| {
            m.damping = 0.0;
            m
        })
    } else {
        None
    };
    Plant::new(&preset).unwrap()
}

fn integrate(plant: &Plant, s: &mut State, h: f64, steps: usize) {
    let drive = Drive::constant(0.0);
    let f = |t: f64, x: &State, dx: &mut State| {
        plant.evaluate(t, &drive, x, dx);
    };
    for i in 0..steps {
        rk4_step(&f, i as f64 * h, h, s);
    }
}

/// Drive and damping off, large stroke through the nonlinear fourbar: `K + U` is constant.
/// 1000 periods of the ~130 Hz mode (7.6 s) at h = 10 µs.
#[test]
fn energy_is_conserved_over_1000_periods() {
    let plant = conservative_hmf(false);
    let mut s = plant.rest_state();
    s[idx::X] = 200e-6; // φ ≈ 40°, well into the nonlinear range of the fourbar
    let e0 = plant.mechanical_energy(&s);
    let h = 1e-5;
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        integrate(&plant, &mut s, h, 7_600);
        worst = worst.max(((plant.mechanical_energy(&s) - e0) / e0).abs());
    }
    assert!(worst < 1e-6, "relative energy drift {worst:e}");
}

/// The same with the compliant mount (the 750 Hz mode), over 100 periods of the main mode.
#[test]
fn energy_is_conserved_with_the_mount() {
    let plant = conservative_hmf(true);
    let mut s = plant.rest_state();
    s[idx::X] = 150e-6;
    s[idx::ZD] = 0.02;
    let e0 = plant.mechanical_energy(&s);
    integrate(&plant, &mut s, 2.5e-6, 300_000);
    let drift = ((plant.mechanical_energy(&s) - e0) / e0).abs();
    assert!(drift < 1e-6, "relative energy drift {drift:e}");
}

/// Halving the step divides the error by about 2⁴ = 16 (full nonlinear plant: exact fourbar,
/// quadratic drag with the quasi-static wing, mount, lift sensor). The error is the largest
/// deviation of `x` at 50 checkpoints over 20 ms from a 32× finer reference.
#[test]
fn rk4_converges_at_fourth_order_on_the_plant() {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let plant = Plant::new(&preset).unwrap();
    let drive = Drive::constant(150.0);
    let f = |t: f64, x: &State, dx: &mut State| {
        plant.evaluate(t, &drive, x, dx);
    };
    let checkpoints = 50;
    let run = |steps_per_checkpoint: usize| -> Vec<f64> {
        let mut s = plant.rest_state();
        let h = 0.02 / (checkpoints * steps_per_checkpoint) as f64;
        let mut out = Vec::new();
        for c in 0..checkpoints {
            for i in 0..steps_per_checkpoint {
                rk4_step(&f, (c * steps_per_checkpoint + i) as f64 * h, h, &mut s);
            }
            out.push(s[idx::X]);
        }
        out
    };
    let reference = run(32 * 8);
    let err = |n: usize| run(n).iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let (e1, e2) = (err(2), err(4));
    let ratio = e1 / e2;
    eprintln!("RK4 error ratio on halving the step: {ratio:.2} ({e1:e} → {e2:e})");
    assert!((13.0..19.0).contains(&ratio), "error ratio {ratio} ({e1:e} → {e2:e})");
}

/// The tabulated fourbar matches fwmav's exact kinematics.
#[test]
fn fourbar_table_matches_the_exact_kinematics() {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let plant = Plant::new(&preset).unwrap();
    let fb = preset.physical.fourbar;
    for i in 0..=400 {
        let x = -300e-6 + 650e-6 * i as f64 / 400.0;
        let (g, g1, g2) = plant.kinematics(x);
        assert!((g - fb.phi(x)).abs() < 1e-9, "phi at {x}");
        assert!((g1 - fb.dphi_dx(x)).abs() < 1e-6 * fb.dphi_dx(x).abs(), "g' at {x}");
        assert!((g2 - fb.d2phi_dx2(x)).abs() < 1e-4 * (fb.d2phi_dx2(x).abs() + 1e6), "g'' at {x}");
    }
    // The linear lever of eq. 6: g'(0) = 1/L3.
    assert!((plant.kinematics(0.0).1 - 1.0 / fb.l3).abs() < 1e-6);
}

/// The quasi-static wing balances the hinge at the paper's operating point: the fwmav hinge
/// stiffness was chosen to give α = 45° at φ̇₀ = 392 rad/s.
#[test]
fn quasi_static_wing_pitches_to_45_degrees_at_the_operating_point() {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let plant = Plant::new(&preset).unwrap();
    let alpha = plant.alpha_at(0.0, preset.physical.operating_phidot).to_degrees();
    assert!((alpha - 45.0).abs() < 0.5, "alpha {alpha}");
    assert!((plant.alpha_at(0.0, 0.0) - FRAC_PI_2).abs() < 1e-12);
    // Drag has the sign of the motion and the Dickinson magnitude.
    let phidot = 300.0;
    let a = plant.alpha_at(0.0, phidot);
    let expected =
        fwmav::aero::drag_force(preset.physical.air_density, preset.physical.wing_coefficient, a, phidot);
    assert!((plant.drag_at(0.0, phidot) - expected).abs() < 1e-6 * expected);
    assert!((plant.drag_at(0.0, -phidot) + expected).abs() < 1e-6 * expected);
}

/// The exact sensor filter step agrees with the filter's step response.
#[test]
fn sensor_filter_step_response() {
    // First order: s(h) = 1 − e^{−ωh} for a unit step held from 0 (m0 = m1 = 1, rates 0).
    let w = 2.0 * PI * 1000.0;
    let h = 1e-4;
    let f = SensorFilter::new(1, w, h);
    let (mut a, mut b) = (0.0, 0.0);
    f.advance(&mut a, &mut b, [1.0, 0.0, 1.0, 0.0]);
    assert!((a - (1.0 - (-w * h).exp())).abs() < 1e-12, "{a}");
    // Second-order Butterworth: the step response at t = h.
    let f = SensorFilter::new(2, w, h);
    let (mut a, mut b) = (0.0, 0.0);
    f.advance(&mut a, &mut b, [1.0, 0.0, 1.0, 0.0]);
    let (sg, wd) = (w / 2f64.sqrt(), w / 2f64.sqrt());
    let exact = 1.0 - (-sg * h).exp() * ((wd * h).cos() + sg / wd * (wd * h).sin());
    assert!((a - exact).abs() < 1e-12, "{a} vs {exact}");
}

/// The exact Hermite step (one matrix exponential) agrees with closed forms: `Φ` of a damped
/// oscillator and of a first-order lag up to `ωh = 60`, and the lag's response to `u = x`. And
/// its responses to `1, x, x², x³` agree with a 2000-step RK4 integration for the sensors'
/// systems at `ωh ≤ 0.6` (at `ωh = 6` that RK4 is itself 4·10⁻⁹ off a lightly damped `Φ`).
#[test]
fn the_exact_hermite_step_matches_closed_forms_and_a_fine_integration() {
    let h = 1e-4;
    let close = |x: f64, y: f64, tol: f64| (x - y).abs() <= tol * y.abs().max(1e-300);
    for w in [2.0 * PI * 100.0, 2.0 * PI * 1000.0, 2.0 * PI * 1e4] {
        let zeta: f64 = 0.02;
        let (phi, _) =
            HermiteStep::monomial_responses([[0.0, 1.0], [-w * w, -2.0 * zeta * w]], [0.0, 1.0], h);
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let (decay, (sn, cs)) = ((-zeta * w * h).exp(), (wd * h).sin_cos());
        let exact = [
            [decay * (cs + zeta * w / wd * sn), decay * sn / wd],
            [-decay * w * w / wd * sn, decay * (cs - zeta * w / wd * sn)],
        ];
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            assert!(
                close(phi[i][j], exact[i][j], 1e-11),
                "w = {w}: Φ[{i}][{j}] {} vs {}",
                phi[i][j],
                exact[i][j]
            );
        }
    }
    for w in [2.0 * PI * 100.0, 2.0 * PI * 1e4, 2.0 * PI * 1e5] {
        // First order: Φ = e^{−ωh}, and under u = x, s(h) = 1 − (1 − e^{−ωh})/(ωh).
        let (phi, responses) = HermiteStep::monomial_responses([[-w, 0.0], [0.0, 0.0]], [w, 0.0], h);
        let wh = w * h;
        assert!(close(phi[0][0], (-wh).exp(), 1e-13), "w = {w}: Φ = {}", phi[0][0]);
        let exact = 1.0 - (1.0 - (-wh).exp()) / wh;
        assert!((responses[1][0] - exact).abs() < 1e-14, "w = {w}: {} vs {exact}", responses[1][0]);
        assert_eq!(responses[1][1], 0.0);
    }
    for w in [2.0 * PI * 100.0, 2.0 * PI * 1000.0] {
        for (a, b) in [
            ([[-w, 0.0], [0.0, 0.0]], [w, 0.0]),
            ([[0.0, 1.0], [-w * w, -std::f64::consts::SQRT_2 * w]], [0.0, w * w]),
            ([[0.0, 1.0], [-w * w, -0.04 * w]], [0.0, 1.0]),
        ] {
            let (_, responses) = HermiteStep::monomial_responses(a, b, h);
            let (_, reference) = fine_monomial_responses(a, b, h);
            for k in 0..4 {
                let scale = reference[k][0].abs().max(reference[k][1].abs());
                let error =
                    (responses[k][0] - reference[k][0]).abs().max((responses[k][1] - reference[k][1]).abs());
                assert!(error <= 1e-10 * scale, "w = {w}, x^{k}: {:?} vs {:?}", responses[k], reference[k]);
            }
        }
    }
}

/// The quasi-static angle of attack by regula falsi equals the bisection root to rounding, over
/// the table's range of flapping speeds.
#[test]
fn quasi_static_root_matches_bisection() {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let plant = Plant::new(&preset).unwrap();
    let Aero::QuasiStatic { wing, .. } = &plant.aero else { panic!("hmf-2011 has the quasi-static wing") };
    for i in 1..=600 {
        let s = 10.0 * i as f64;
        let (a, b) = (wing.quasi_static_alpha(s), wing.quasi_static_alpha_by_bisection(s));
        assert!((a - b).abs() <= 4.0 * f64::EPSILON, "s = {s}: {a} vs {b}");
    }
}
