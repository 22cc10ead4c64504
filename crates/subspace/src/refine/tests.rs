//! Tests of output-error refinement: exact recovery on noise-free data, a cost that never
//! increases, and the DaISy sets against the better of SLICOT and SIPPY
//! (`scripts/results/daisy_peers.md`).

use super::*;
use crate::data::{ColumnSpec, LoadOptions, SampleRange, TimeBase, load_experiment};
use crate::identify::{Identification, Method, Order};
use faer::Mat;
use faer::c64;
use faer::linalg::solvers::Solve;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

fn gaussian(rng: &mut StdRng, rows: usize, cols: usize, sd: f64) -> Mat<f64> {
    Mat::from_fn(rows, cols, |_, _| sd * rng.sample::<f64, _>(StandardNormal))
}

/// A real block-diagonal `A` with poles `r e^{±jφ}`, in the basis `T`: `T A_blk T⁻¹`.
fn modal_a(pairs: &[(f64, f64)], t: &Mat<f64>) -> Mat<f64> {
    let n = 2 * pairs.len();
    let mut blk = Mat::<f64>::zeros(n, n);
    for (k, &(r, phi)) in pairs.iter().enumerate() {
        let (c, s) = (r * phi.cos(), r * phi.sin());
        blk[(2 * k, 2 * k)] = c;
        blk[(2 * k, 2 * k + 1)] = s;
        blk[(2 * k + 1, 2 * k)] = -s;
        blk[(2 * k + 1, 2 * k + 1)] = c;
    }
    // T A_blk T⁻¹ = (T⁻ᵀ (T A_blk)ᵀ)ᵀ.
    let ta = t * &blk;
    t.transpose().partial_piv_lu().solve(ta.transpose()).transpose().to_owned()
}

fn sorted_poles(a: &Mat<f64>) -> Vec<c64> {
    let mut p = lti::poles::eigenvalues(a.as_ref()).unwrap();
    p.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    p
}

fn fit(y: &Mat<f64>, yhat: &Mat<f64>) -> Vec<f64> {
    (0..y.ncols())
        .map(|r| lti::metrics::fit_percent(y.col_as_slice(r), yhat.col_as_slice(r)).unwrap())
        .collect()
}

/// A random stable 4-state, 2-input, 2-output system and a start whose poles are moved ~5 %
/// (radius ×0.97 or ×1.03, angle ×1.05), with `B`, `C` perturbed by 5 %.
fn true_and_perturbed(seed: u64) -> (StateSpace, StateSpace) {
    let mut rng = StdRng::seed_from_u64(seed);
    let pairs: Vec<(f64, f64)> = (0..2)
        .map(|k| (0.6 + 0.3 * rng.random::<f64>(), 0.3 + 1.0 * k as f64 + 0.8 * rng.random::<f64>()))
        .collect();
    let t = Mat::from_fn(4, 4, |i, j| if i == j { 1.0 } else { 0.0 }) + gaussian(&mut rng, 4, 4, 0.3);
    let b = gaussian(&mut rng, 4, 2, 1.0);
    let c = gaussian(&mut rng, 2, 4, 1.0);
    let d = gaussian(&mut rng, 2, 2, 0.3);
    let moved: Vec<(f64, f64)> = pairs
        .iter()
        .enumerate()
        .map(|(k, &(r, phi))| (if k % 2 == 0 { r * 0.97 } else { (r * 1.03).min(0.99) }, phi * 1.05))
        .collect();
    let truth = StateSpace::discrete(modal_a(&pairs, &t), b.clone(), c.clone(), d.clone(), 1.0).unwrap();
    let bp = Mat::from_fn(4, 2, |i, j| b[(i, j)] * (1.0 + 0.05 * rng.sample::<f64, _>(StandardNormal)));
    let cp = Mat::from_fn(2, 4, |i, j| c[(i, j)] * (1.0 + 0.05 * rng.sample::<f64, _>(StandardNormal)));
    let start = StateSpace::discrete(modal_a(&moved, &t), bp, cp, Mat::zeros(2, 2), 1.0).unwrap();
    (truth, start)
}

#[test]
fn noise_free_data_recover_the_true_output_and_poles() {
    for seed in [1u64, 2, 3] {
        let (truth, start) = true_and_perturbed(seed);
        let mut rng = StdRng::seed_from_u64(100 + seed);
        let u = gaussian(&mut rng, 400, 2, 1.0);
        let x0 = [1.0, -0.5, 0.3, 0.8];
        let y = truth.simulate(u.as_ref(), Some(&x0)).unwrap();
        let exp = Experiment { u, y: y.clone(), source: format!("synthetic seed {seed}") };
        let before =
            refine_output_error(&start, std::slice::from_ref(&exp), &RefineOptions::default()).unwrap();
        let start_fit = fit(&y, &start.simulate(exp.u.as_ref(), Some(&before_x0(&start, &exp))).unwrap());
        let out = &before;
        let yhat = out.system.simulate(exp.u.as_ref(), Some(&out.x0[0])).unwrap();
        let f = fit(&y, &yhat);
        for (r, fr) in f.iter().enumerate() {
            assert!(
                (100.0 - fr).abs() < 1e-6,
                "seed {seed}, output {r}: fit {fr} (start {:?}), {}",
                start_fit,
                out.stop_reason
            );
        }
        let (pt, pr) = (sorted_poles(truth.a()), sorted_poles(out.system.a()));
        for (a, b) in pt.iter().zip(&pr) {
            assert!((a - b).norm() < 1e-6, "seed {seed}: pole {a} recovered as {b}");
        }
        assert!(out.final_cost < 1e-12 * out.initial_cost, "{} → {}", out.initial_cost, out.final_cost);
    }
}

fn before_x0(sys: &StateSpace, exp: &Experiment) -> Vec<f64> {
    estimate_initial_state(sys, exp).unwrap()
}

#[test]
fn the_cost_never_increases() {
    let mut rng = StdRng::seed_from_u64(9);
    for seed in [4u64, 5] {
        let (truth, start) = true_and_perturbed(seed);
        // Two experiments with 10 % output noise: the minimum is not zero.
        let exps: Vec<Experiment> = (0..2)
            .map(|e| {
                let u = gaussian(&mut rng, 300, 2, 1.0);
                let y = truth.simulate(u.as_ref(), None).unwrap() + gaussian(&mut rng, 300, 2, 0.1);
                Experiment { u, y, source: format!("noisy {e}") }
            })
            .collect();
        for max_iterations in [1, 3, 50] {
            let opts = RefineOptions { max_iterations, ..RefineOptions::default() };
            let out = refine_output_error(&start, &exps, &opts).unwrap();
            assert!(out.iterations <= max_iterations);
            assert!(out.final_cost <= out.initial_cost);
            assert_eq!(out.cost_history[0], out.initial_cost);
            assert_eq!(*out.cost_history.last().unwrap(), out.final_cost);
            assert!(out.cost_history.windows(2).all(|w| w[1] <= w[0]), "{:?}", out.cost_history);
            // The refined model is stable like the start.
            assert!(sorted_poles(out.system.a()).iter().all(|z| z.norm() < 1.0));
            // Refining the refined model finds (almost) nothing more and never does worse.
            let again = refine_output_error(&out.system, &exps, &opts).unwrap();
            assert!(again.final_cost <= again.initial_cost);
            if max_iterations == 50 {
                assert!(again.initial_cost <= out.final_cost * (1.0 + 1e-9), "{again:?}");
                assert!(
                    again.final_cost >= out.final_cost * (1.0 - 1e-4),
                    "{} vs {}",
                    again.final_cost,
                    out.final_cost
                );
            }
        }
    }
}

#[test]
fn options_and_inputs_are_checked() {
    assert!(RefineOptions::builder().max_iterations(0).build().is_err());
    assert!(RefineOptions::builder().tolerance(0.0).build().is_err());
    assert!(RefineOptions::builder().tolerance(f64::NAN).build().is_err());
    let opts =
        RefineOptions::builder().max_iterations(5).tolerance(1e-6).scale_outputs(false).build().unwrap();
    assert_eq!(
        opts,
        RefineOptions { max_iterations: 5, tolerance: 1e-6, scale_outputs: false, feedthrough: true }
    );
    let (truth, _) = true_and_perturbed(1);
    let u = Mat::<f64>::zeros(10, 2);
    let y = Mat::<f64>::zeros(10, 1);
    let exp = Experiment { u, y, source: "wrong".into() };
    let err = refine_output_error(&truth, &[exp], &opts).unwrap_err();
    assert!(matches!(err, RefineError::Data(_)), "{err}");
    assert_eq!(refine_output_error(&truth, &[], &opts).unwrap_err(), RefineError::NoExperiments);
    let cont =
        StateSpace::continuous(truth.a().clone(), truth.b().clone(), truth.c().clone(), truth.d().clone())
            .unwrap();
    let exp = Experiment { u: Mat::zeros(10, 2), y: Mat::zeros(10, 2), source: "c".into() };
    assert_eq!(refine_output_error(&cont, &[exp], &opts).unwrap_err(), RefineError::Continuous);
}

#[test]
fn without_feedthrough_d_stays_as_given() {
    let (truth, start) = true_and_perturbed(2);
    let mut rng = StdRng::seed_from_u64(3);
    let u = gaussian(&mut rng, 300, 2, 1.0);
    let y = truth.simulate(u.as_ref(), None).unwrap();
    let exp = Experiment { u, y, source: "d fixed".into() };
    let opts = RefineOptions { feedthrough: false, ..RefineOptions::default() };
    let out = refine_output_error(&start, &[exp], &opts).unwrap();
    assert_eq!(out.system.d(), start.d());
    assert!(out.final_cost < out.initial_cost);
}

// ---------------------------------------------------------------------------------------------
// DaISy

struct DaisyCase {
    name: &'static str,
    file: &'static str,
    inputs: &'static [usize],
    outputs: &'static [usize],
    order: usize,
    horizon: usize,
    estimation: (usize, usize),
    validation: (usize, usize),
    /// The better of SLICOT and SIPPY per output (scripts/results/daisy_peers.md).
    target: &'static [f64],
}

fn load(case: &DaisyCase, range: (usize, usize)) -> Experiment {
    let path = format!("{}/../../data/daisy/{}", env!("CARGO_MANIFEST_DIR"), case.file);
    let opts = LoadOptions {
        inputs: case.inputs.iter().map(|&i| ColumnSpec::Index(i)).collect(),
        outputs: case.outputs.iter().map(|&i| ColumnSpec::Index(i)).collect(),
        time: TimeBase::SampleRate(1.0),
        range: Some(SampleRange { first: range.0, last: range.1 }),
    };
    load_experiment(std::path::Path::new(&path), &opts).unwrap_or_else(|e| panic!("{e}")).experiment
}

/// Validation fit per output with the least-squares `x0` (as the peers are scored).
fn validation_fit(sys: &StateSpace, val: &Experiment) -> Vec<f64> {
    let report = crate::validate::validate(&lti::Model::new(sys.clone()), std::slice::from_ref(val)).unwrap();
    report.experiments[0].outputs.iter().map(|o| o.simulation_fit_percent).collect()
}

struct DaisyResult {
    unrefined: Vec<f64>,
    refined: Vec<f64>,
    refinement: Refined,
    seconds: f64,
}

fn run_daisy(case: &DaisyCase, opts: &RefineOptions) -> DaisyResult {
    let est = load(case, case.estimation);
    let val = load(case, case.validation);
    let id = Identification::builder()
        .method(Method::Moesp)
        .horizon(case.horizon)
        .order(Order::Fixed(case.order))
        .build()
        .unwrap()
        .run(std::slice::from_ref(&est), 1.0)
        .unwrap();
    let clock = std::time::Instant::now();
    let refinement = refine_output_error(&id.system, std::slice::from_ref(&est), opts).unwrap();
    let seconds = clock.elapsed().as_secs_f64();
    let unrefined = validation_fit(&id.system, &val);
    let refined = validation_fit(&refinement.system, &val);
    eprintln!(
        "{}: peers {:?}\n  unrefined {:?}\n  refined   {:?}\n  cost {:.6e} → {:.6e}, {} iterations, {:.3} s, {}",
        case.name,
        case.target,
        unrefined.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>(),
        refined.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>(),
        refinement.initial_cost,
        refinement.final_cost,
        refinement.iterations,
        seconds,
        refinement.stop_reason
    );
    DaisyResult { unrefined, refined, refinement, seconds }
}

const DRYER: DaisyCase = DaisyCase {
    name: "dryer",
    file: "dryer.dat",
    inputs: &[1],
    outputs: &[2],
    order: 4,
    horizon: 15,
    estimation: (1, 1000),
    validation: (1, 1000),
    target: &[89.16],
};

const CD_PLAYER_ARM: DaisyCase = DaisyCase {
    name: "CD player arm",
    file: "CD_player_arm.dat",
    inputs: &[1, 2],
    outputs: &[3, 4],
    order: 8,
    horizon: 15,
    estimation: (1, 1024),
    validation: (1025, 2048),
    target: &[67.55, 76.41],
};

const GLASS_FURNACE: DaisyCase = DaisyCase {
    name: "glass furnace",
    file: "glassfurnace.dat",
    inputs: &[2, 3, 4],
    outputs: &[5, 6, 7, 8, 9, 10],
    order: 5,
    horizon: 10,
    estimation: (1, 900),
    validation: (901, 1247),
    target: &[40.94, 39.68, 40.86, 72.14, 72.99, 46.15],
};

const EVAPORATOR: DaisyCase = DaisyCase {
    name: "evaporator",
    file: "evaporator.dat",
    inputs: &[1, 2, 3],
    outputs: &[4, 5, 6],
    order: 4,
    horizon: 10,
    estimation: (1, 3300),
    validation: (3301, 6305),
    target: &[56.85, 52.11, 54.22],
};

#[test]
fn dryer_refined_beats_the_unrefined_model_and_the_best_peer() {
    let r = run_daisy(&DRYER, &RefineOptions::default());
    assert!(r.refined[0] >= r.unrefined[0], "{} < {}", r.refined[0], r.unrefined[0]);
    assert!(r.refined[0] >= DRYER.target[0], "{} < {}", r.refined[0], DRYER.target[0]);
    assert!(r.refinement.final_cost <= r.refinement.initial_cost);
    assert!(r.seconds >= 0.0);
}

/// Asserts `refined ≥ target` on the outputs listed in `beats`, `refined ≥ unrefined` on those in
/// `improves`; the others are reported (the module's report lists them with the numbers).
fn check_against_peers(case: &DaisyCase, beats: &[usize], improves: &[usize]) {
    let r = run_daisy(case, &RefineOptions::default());
    assert!(r.refinement.final_cost < r.refinement.initial_cost, "{}", case.name);
    assert!(r.refinement.spectral_radius < 1.0, "{}", case.name);
    for &j in beats {
        assert!(
            r.refined[j] >= case.target[j],
            "{} y{}: refined {:.2} < best peer {:.2}",
            case.name,
            j + 1,
            r.refined[j],
            case.target[j]
        );
    }
    for &j in improves {
        assert!(
            r.refined[j] >= r.unrefined[j],
            "{} y{}: refined {:.2} < unrefined {:.2}",
            case.name,
            j + 1,
            r.refined[j],
            r.unrefined[j]
        );
    }
}

#[test]
fn cd_player_arm_refined_beats_the_best_peer_on_both_outputs() {
    check_against_peers(&CD_PLAYER_ARM, &[0, 1], &[0, 1]);
}

/// y4 stays below SLICOT moesp_cd's 72.14 (whose y1–y3 are near 30 %): the output-error optimum
/// of order 5 trades it for 12–22 points on y1, y2, y3, y6.
#[test]
fn glass_furnace_refined_beats_the_best_peer_on_five_of_six_outputs() {
    check_against_peers(&GLASS_FURNACE, &[0, 1, 2, 4, 5], &[0, 1, 2, 3, 4, 5]);
}

/// The output-error optimum on the estimation part (fits 55.7 / 52.1 / 52.4 % there, against the
/// subspace model's 41.3 / 53.0 / 47.8 %) validates better on y3 only; y1 and y2 lose.
#[test]
fn evaporator_refined_beats_the_best_peer_on_y3() {
    check_against_peers(&EVAPORATOR, &[2], &[2]);
}

#[test]
#[ignore = "exploration: prints the refinement from several subspace starts"]
fn explore_daisy_starts() {
    use crate::identify::BdMethod;
    let r2 = |v: Vec<f64>| v.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>();
    for case in [&GLASS_FURNACE, &EVAPORATOR, &CD_PLAYER_ARM] {
        let est = load(case, case.estimation);
        let val = load(case, case.validation);
        for method in [Method::Moesp, Method::N4sid, Method::Cva] {
            for bd in [BdMethod::States, BdMethod::SimulationError] {
                let id = Identification::builder()
                    .method(method)
                    .horizon(case.horizon)
                    .order(Order::Fixed(case.order))
                    .bd_method(bd)
                    .build()
                    .unwrap()
                    .run(std::slice::from_ref(&est), 1.0)
                    .unwrap();
                let r =
                    refine_output_error(&id.system, std::slice::from_ref(&est), &RefineOptions::default())
                        .unwrap();
                eprintln!(
                    "{} {method} {bd:?}: start val {:?}; refined cost {:.4e} val {:?} rho {:.6}",
                    case.name,
                    r2(validation_fit(&id.system, &val)),
                    r.final_cost,
                    r2(validation_fit(&r.system, &val)),
                    r.spectral_radius
                );
            }
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 8, ..Default::default() })]

    /// Whatever the system, start, noise and iteration budget: the cost never rises, the history
    /// is non-increasing, and a stable start gives a stable result.
    #[test]
    fn cost_is_monotone_for_random_problems(
        seed in 0u64..1000,
        noise in 0.0f64..0.5,
        max_iterations in 1usize..20,
        scale_outputs in proptest::bool::ANY,
    ) {
        let (truth, start) = true_and_perturbed(seed);
        let mut rng = StdRng::seed_from_u64(seed + 1);
        let u = gaussian(&mut rng, 200, 2, 1.0);
        let y = truth.simulate(u.as_ref(), None).unwrap() + gaussian(&mut rng, 200, 2, noise);
        let exp = Experiment { u, y, source: "random".into() };
        let opts = RefineOptions { max_iterations, scale_outputs, ..RefineOptions::default() };
        let out = refine_output_error(&start, &[exp], &opts).unwrap();
        proptest::prop_assert!(out.final_cost <= out.initial_cost);
        proptest::prop_assert!(out.cost_history.windows(2).all(|w| w[1] <= w[0]));
        proptest::prop_assert!(out.spectral_radius < 1.0);
        proptest::prop_assert!(out.iterations <= max_iterations);
    }
}
