//! Prints the design studies: transmission optimisation, L3 optimum, Fig. 16, sensitivities.
use fwmav::design::*;
use fwmav::{Fourbar, PhysicalParams};

fn main() {
    let p = PhysicalParams::hmf_2011();
    let prob = TransmissionProblem::default();
    for (name, fb) in [("nominal", Fourbar::nominal()), ("paper optimum", Fourbar::paper_optimum())] {
        let c = linearity_cost(&fb, prob.half_stroke, prob.target_ratio, prob.intervals);
        println!(
            "{name:>14}: L = {:.1} {:.1} {:.1} {:.1} µm, φ(±250 µm) = {:.2}°/{:.2}°, cost(T*={:.1}) = {:?}",
            fb.l1 * 1e6,
            fb.l2 * 1e6,
            fb.l3 * 1e6,
            fb.l4 * 1e6,
            fb.phi(-250e-6).to_degrees(),
            fb.phi(250e-6).to_degrees(),
            prob.target_ratio,
            c
        );
    }
    match optimize_transmission(&Fourbar::nominal(), prob) {
        Ok(o) => println!(
            "     optimised: L = {:.1} {:.1} {:.1} {:.1} µm, cost {:.4e} (start {:.4e}, paper {:?}), rms slope err {:.4}, {} iters, φ(±250) {:.2}/{:.2}",
            o.fourbar.l1 * 1e6,
            o.fourbar.l2 * 1e6,
            o.fourbar.l3 * 1e6,
            o.fourbar.l4 * 1e6,
            o.cost,
            o.start_cost,
            o.paper_optimum_cost,
            o.rms_relative_slope_error,
            o.iterations,
            o.fourbar.phi(-250e-6).to_degrees(),
            o.fourbar.phi(250e-6).to_degrees()
        ),
        Err(e) => println!("optimiser: {e}"),
    }
    let opt = optimal_l3(&p, (100e-6, 2000e-6)).unwrap();
    println!("optimal L3 = {:.1} µm: {opt:?}", opt.l3_m * 1e6);
    println!("unloaded actuator {:.1} Hz", unloaded_actuator_resonance_hz(&p));
    for (a, m) in damping_study(&p).unwrap() {
        println!("α = {a}°: ζ = {:.3}, f_peak = {:?}, f_d = {:.1}", m.zeta, m.f_peak_hz, m.f_d_hz);
    }
    for r in sensitivity(&p).unwrap() {
        println!(
            "{:<20} {:.2} / {:.2} Hz  elasticity {:+.3}",
            r.parameter, r.minus_10_percent_f_peak_hz, r.plus_10_percent_f_peak_hz, r.elasticity
        );
    }
}
