//! Tests against SLICOT's published example results (the dryer data) and property tests on
//! simulated systems.

use super::*;
use faer::c64;

/// The dryer data of SLICOT's example files: `header_lines` lines, then 1000 inputs, 1000 outputs.
fn slicot_dryer(file: &str, header_lines: usize) -> Experiment {
    let path = format!("{}/../../data/slicot/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let values: Vec<f64> = text
        .lines()
        .skip(header_lines)
        .flat_map(|l| l.split_whitespace())
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(values.len(), 2000, "{path}");
    Experiment {
        u: Mat::from_fn(1000, 1, |i, _| values[i]),
        y: Mat::from_fn(1000, 1, |i, _| values[1000 + i]),
        source: file.into(),
    }
}

fn sorted_poles(a: &Mat<f64>) -> Vec<c64> {
    let mut p = system::eigenvalues(a).unwrap();
    p.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    p
}

fn markov(sys: &StateSpace, count: usize) -> Vec<f64> {
    let mut out = vec![sys.d()[(0, 0)]];
    let mut x = sys.b().clone();
    for _ in 1..count {
        out.push((sys.c() * &x)[(0, 0)]);
        x = sys.a() * &x;
    }
    out
}

const SLICOT_A: [[f64; 4]; 4] = [
    [0.8924, 0.3887, 0.1285, 0.1716],
    [-0.0837, 0.6186, -0.6273, -0.4582],
    [0.0052, 0.1307, 0.6685, -0.6755],
    [0.0055, 0.0734, -0.2148, 0.4788],
];
const SLICOT_C: [f64; 4] = [-0.4442, 0.6663, 0.3961, 0.4102];

#[test]
fn ib01ad_singular_values_and_order() {
    let e = slicot_dryer("IB01AD.dat", 2);
    let id = Identification::builder()
        .method(Method::Moesp)
        .horizon(15)
        .order(Order::LargestGap { max: None })
        .build()
        .unwrap()
        .run(&[e], 1.0)
        .unwrap();
    let expected = [
        69.8841, 14.9963, 3.6675, 1.9677, 0.3000, 0.2078, 0.1651, 0.1373, 0.1133, 0.1059, 0.0856, 0.0784,
        0.0733, 0.0678, 0.0571,
    ];
    assert_eq!(id.singular_values.len(), 15);
    for (got, want) in id.singular_values.iter().zip(expected) {
        assert!((got - want).abs() < 0.6e-4, "singular values {:?}", id.singular_values);
    }
    assert_eq!(id.order, 4, "{}", id.order_reason);
    assert_eq!(id.path, RFactorPath::Cholesky);
    let text = id.explanation.to_string();
    assert!(text.contains("σ4") && text.contains("60×J"), "{text}");
}

fn slicot_system(b: [f64; 4], d: f64) -> StateSpace {
    StateSpace::discrete(
        Mat::from_fn(4, 4, |i, j| SLICOT_A[i][j]),
        Mat::from_fn(4, 1, |i, _| b[i]),
        Mat::from_fn(1, 4, |_, j| SLICOT_C[j]),
        Mat::from_fn(1, 1, |_, _| d),
        1.0,
    )
    .unwrap()
}

/// SLICOT's printed IB01BD results (METH='C', JOB='A', JOBCK='K', NOBR = 15, N = 4).
const SLICOT_B: [f64; 4] = [-0.2142, -0.1968, 0.0525, 0.0361];
const SLICOT_D: f64 = -0.0041;
const SLICOT_K: [f64; 4] = [-1.9513, -0.1867, 0.6348, -0.3486];
const SLICOT_Q: [[f64; 4]; 4] = [
    [0.0052, 0.0005, -0.0017, 0.0009],
    [0.0005, 0.0000, -0.0002, 0.0001],
    [-0.0017, -0.0002, 0.0006, -0.0003],
    [0.0009, 0.0001, -0.0003, 0.0002],
];
const SLICOT_RY: f64 = 0.0012;
const SLICOT_S: [f64; 4] = [-0.0025, -0.0002, 0.0008, -0.0005];

/// `|got − printed| ≤ half a unit of the printed 4th decimal` (plus rounding of our own arithmetic).
fn rounds_to(got: f64, printed: f64, what: &str) {
    assert!(
        (got - printed).abs() <= 0.5e-4 + 1e-9,
        "{what}: {got:.6} does not round to SLICOT's {printed:.4}"
    );
}

#[test]
fn ib01bd_poles_feedthrough_markov_parameters_and_noise() {
    let e = slicot_dryer("IB01BD.dat", 3);
    let id = Identification::builder()
        .horizon(15)
        .order(Order::Fixed(4))
        .bd_method(BdMethod::N4sid)
        .build()
        .unwrap()
        .run(&[e], 1.0)
        .unwrap();
    let slicot = slicot_system(SLICOT_B, SLICOT_D);
    // Eigenvalues of SLICOT's printed A: 0.4758 ± 0.2001j, 0.7455, 0.9611.
    let want = sorted_poles(slicot.a());
    let got = sorted_poles(id.system.a());
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).norm() < 5e-4, "poles {got:?} vs SLICOT {want:?}");
    }
    // Basis independent: D, the Markov parameters D, CB, CAB, …, Ry and C A^k K. SLICOT's values
    // are computed from its printed (rounded) A, B, C, K, which moves them by up to
    // Σ|C_i|·0.5e-4 + Σ|B_i|·0.5e-4 ≈ 1.2e-4 (more for K, whose entries are larger).
    rounds_to(id.system.d()[(0, 0)], SLICOT_D, "D");
    for (k, (g, w)) in markov(&id.system, 20).iter().zip(markov(&slicot, 20)).enumerate() {
        assert!((g - w).abs() < 1.2e-4, "Markov parameter {k}: {g} vs SLICOT {w}");
    }
    let nc = id.noise_covariance.as_ref().unwrap();
    rounds_to(nc.r[(0, 0)], SLICOT_RY, "Ry");
    let k = id.kalman_gain.as_ref().expect("a Kalman gain");
    let (mut xs, mut xm) = (Mat::from_fn(4, 1, |i, _| SLICOT_K[i]), k.clone());
    for j in 0..10 {
        let (hs, hm) = ((slicot.c() * &xs)[(0, 0)], (id.system.c() * &xm)[(0, 0)]);
        assert!((hs - hm).abs() < 1.5e-4, "C A^{j} K: SLICOT {hs}, ours {hm}");
        xs = slicot.a() * &xs;
        xm = id.system.a() * &xm;
    }
    // SLICOT's state basis is that of the MOESP left singular vectors U₁ (Γ = U₁), ours is
    // Γ = U₁ S₁^{1/2}: with x_slicot = ± S₁^{1/2} x (the signs of singular vectors are arbitrary;
    // they are fixed by C) every printed matrix, basis dependent or not, must round to ours.
    let root: Vec<f64> = id.singular_values[..4].iter().map(|s| s.sqrt()).collect();
    let c = id.system.c();
    let w: Vec<f64> = (0..4).map(|j| root[j] * (c[(0, j)] / root[j] * SLICOT_C[j]).signum()).collect();
    let (a, b) = (id.system.a(), id.system.b());
    for i in 0..4 {
        rounds_to(c[(0, i)] / w[i], SLICOT_C[i], &format!("C[{i}]"));
        rounds_to(w[i] * b[(i, 0)], SLICOT_B[i], &format!("B[{i}]"));
        rounds_to(w[i] * k[(i, 0)], SLICOT_K[i], &format!("K[{i}]"));
        rounds_to(w[i] * nc.s[(i, 0)], SLICOT_S[i], &format!("S[{i}]"));
        for j in 0..4 {
            rounds_to(w[i] * a[(i, j)] / w[j], SLICOT_A[i][j], &format!("A[{i}][{j}]"));
            rounds_to(w[i] * nc.q[(i, j)] * w[j], SLICOT_Q[i][j], &format!("Q[{i}][{j}]"));
        }
    }
    assert!(id.explanation.to_string().contains("N4SID least squares"));
}

#[test]
fn ib01bd_data_by_the_states_path() {
    let e = slicot_dryer("IB01BD.dat", 3);
    let id =
        Identification::builder().horizon(15).order(Order::Fixed(4)).build().unwrap().run(&[e], 1.0).unwrap();
    // Eigenvalues of SLICOT's printed A: 0.4758 ± 0.2001j, 0.7455, 0.9611.
    let slicot = slicot_system([-0.2142, -0.1968, 0.0525, 0.0361], -0.0041);
    let want = sorted_poles(slicot.a());
    let got = sorted_poles(id.system.a());
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).norm() < 5e-4, "poles {got:?} vs SLICOT {want:?}");
    }
    // The default BdMethod::States, not SLICOT's computation (that is BdMethod::N4sid, the test
    // above): the same equations on the scaled basis Γ = U₁ S₁^{1/2} with the N_i blocks from
    // powers of the estimated A, landing within 2.5e-4 of SLICOT's D and 0.3 % of the largest
    // Markov parameter.
    let d = id.system.d()[(0, 0)];
    assert!((d - -0.0041).abs() < 3e-4, "D = {d}");
    for (k, (g, w)) in markov(&id.system, 20).iter().zip(markov(&slicot, 20)).enumerate() {
        assert!((g - w).abs() < 6e-4, "Markov parameter {k}: {g} vs SLICOT {w}");
    }
    // Output noise covariance Ry = 0.0012 (printed to 4 decimals).
    let nc = id.noise_covariance.as_ref().unwrap();
    assert!((nc.r[(0, 0)] - 0.0012).abs() < 0.5e-4, "Ry = {}", nc.r[(0, 0)]);
    // The Kalman gain through the basis-independent C A^k K; SLICOT: K = [-1.9513; -0.1867; 0.6348; -0.3486].
    let k = id.kalman_gain.as_ref().expect("a Kalman gain");
    let ks = Mat::from_fn(4, 1, |i, _| [-1.9513, -0.1867, 0.6348, -0.3486][i]);
    let (mut xs, mut xm) = (ks, k.clone());
    for j in 0..10 {
        let (hs, hm) = ((slicot.c() * &xs)[(0, 0)], (id.system.c() * &xm)[(0, 0)]);
        eprintln!("C A^{j} K: SLICOT {hs:.4}, ours {hm:.4}");
        assert!((hs - hm).abs() < 0.025 * hs.abs() + 1e-3, "C A^{j} K: SLICOT {hs}, ours {hm}");
        xs = slicot.a() * &xs;
        xm = id.system.a() * &xm;
    }
}

#[test]
fn ib01cd_b_d_and_x0_by_simulation_error() {
    let e = slicot_dryer("IB01CD.dat", 3);
    let id = Identification::builder()
        .horizon(15)
        .order(Order::Fixed(4))
        .bd_method(BdMethod::SimulationError)
        .build()
        .unwrap()
        .run(std::slice::from_ref(&e), 1.0)
        .unwrap();
    // SLICOT IB01CD: B = [-0.2150; -0.1962; 0.0511; 0.0373], D = -0.0018, x0 = [-11.4329 -0.6767 0.0472 0.3600].
    let slicot = slicot_system([-0.2150, -0.1962, 0.0511, 0.0373], -0.0018);
    let d = id.system.d()[(0, 0)];
    assert!((d - -0.0018).abs() < 0.6e-4, "D = {d}");
    for (k, (g, w)) in markov(&id.system, 20).iter().zip(markov(&slicot, 20)).enumerate() {
        assert!((g - w).abs() < 1e-4, "Markov parameter {k}: {g} vs SLICOT {w}");
    }
    // x0 in different bases: compare the free responses C A^k x0.
    let x0_slicot = Mat::from_fn(4, 1, |i, _| [-11.4329, -0.6767, 0.0472, 0.3600][i]);
    let x0 = Mat::from_fn(4, 1, |i, _| id.x0[0][i]);
    let (mut xs, mut xm) = (x0_slicot, x0);
    let mut worst: f64 = 0.0;
    for _ in 0..40 {
        let (ys, ym) = ((slicot.c() * &xs)[(0, 0)], (id.system.c() * &xm)[(0, 0)]);
        worst = worst.max((ys - ym).abs());
        xs = slicot.a() * &xs;
        xm = id.system.a() * &xm;
    }
    // The free response starts at C x0 ≈ 5 (the undetrended mean level).
    assert!(worst < 0.02, "free responses differ by {worst}");
}

#[test]
fn the_default_b_d_path_also_estimates_x0() {
    let e = slicot_dryer("IB01AD.dat", 2);
    let id = Identification::builder()
        .horizon(15)
        .order(Order::Fixed(4))
        .build()
        .unwrap()
        .run(&[e], 0.08)
        .unwrap();
    assert_eq!(id.x0.len(), 1);
    assert_eq!(id.system.dt(), Some(0.08));
    let model = id.model();
    assert_eq!(model.x0.as_ref().map(Vec::len), Some(4));
    assert!(model.noise_covariance.is_some());
}

/// A small deterministic generator (splitmix64) with Gaussian samples by Box–Muller.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A random stable system of order `n` with `m` inputs and `l` outputs whose poles are at least
/// `separation` apart, with radii in `[rmin, rmax]`; returns it with its poles.
fn random_system(
    rng: &mut Rng,
    n: usize,
    m: usize,
    l: usize,
    (rmin, rmax): (f64, f64),
    separation: f64,
) -> (StateSpace, Vec<c64>) {
    loop {
        let mut poles = Vec::new();
        let mut a = Mat::<f64>::zeros(n, n);
        let mut i = 0;
        while i < n {
            let r = rmin + (rmax - rmin) * rng.uniform();
            if i + 1 < n && rng.uniform() < 0.6 {
                let th = 0.2 + 2.5 * rng.uniform();
                let (re, im) = (r * th.cos(), r * th.sin());
                a[(i, i)] = re;
                a[(i, i + 1)] = im;
                a[(i + 1, i)] = -im;
                a[(i + 1, i + 1)] = re;
                poles.push(c64::new(re, im));
                poles.push(c64::new(re, -im));
                i += 2;
            } else {
                let sign = if rng.uniform() < 0.3 { -1.0 } else { 1.0 };
                a[(i, i)] = sign * r;
                poles.push(c64::new(sign * r, 0.0));
                i += 1;
            }
        }
        let ok = (0..n).all(|i| (0..i).all(|j| (poles[i] - poles[j]).norm() >= separation));
        if !ok {
            continue;
        }
        // A random, well-conditioned change of basis T = I + 0.3 G.
        let t = Mat::from_fn(
            n,
            n,
            |i, j| if i == j { 1.0 } else { 0.0 } + 0.3 * rng.normal() / (n as f64).sqrt(),
        );
        let tinv = linalg::lstsq(t.as_ref(), Mat::<f64>::identity(n, n).as_ref(), 1e-14, "T").unwrap().x;
        let a = &t * &a * &tinv;
        let b = Mat::from_fn(n, m, |_, _| rng.normal());
        let c = Mat::from_fn(l, n, |_, _| rng.normal());
        let d = Mat::from_fn(l, m, |_, _| 0.5 * rng.normal());
        return (StateSpace::discrete(a, b, c, d, 1.0).unwrap(), poles);
    }
}

/// Simulates with white Gaussian inputs from a random initial state; output noise of standard
/// deviation `noise` (relative to the noise-free output's).
fn simulate(rng: &mut Rng, sys: &StateSpace, n_samples: usize, noise: f64) -> Experiment {
    let (n, m, l) = (sys.order(), sys.n_inputs(), sys.n_outputs());
    let u = Mat::from_fn(n_samples, m, |_, _| rng.normal());
    let mut x = Mat::from_fn(n, 1, |_, _| rng.normal());
    let mut y = Mat::<f64>::zeros(n_samples, l);
    for t in 0..n_samples {
        let ut = Mat::from_fn(m, 1, |q, _| u[(t, q)]);
        let yt = sys.c() * &x + sys.d() * &ut;
        for i in 0..l {
            y[(t, i)] = yt[(i, 0)];
        }
        x = sys.a() * &x + sys.b() * &ut;
    }
    if noise > 0.0 {
        for i in 0..l {
            let sd =
                (0..n_samples).map(|t| y[(t, i)] * y[(t, i)]).sum::<f64>().sqrt() / (n_samples as f64).sqrt();
            for t in 0..n_samples {
                y[(t, i)] += noise * sd * rng.normal();
            }
        }
    }
    Experiment { u, y, source: "simulated".into() }
}

/// The largest distance from a true pole to its matched estimate.
fn pole_error(estimated: &StateSpace, truth: &[c64]) -> f64 {
    let est = system::eigenvalues(estimated.a()).unwrap();
    system::match_poles(truth, &est).iter().map(|(z, w)| (z - w).norm()).fold(0.0, f64::max)
}

fn identify(method: Method, e: &[Experiment], s: usize, order: Order) -> Identified {
    Identification::builder().method(method).horizon(s).order(order).build().unwrap().run(e, 1.0).unwrap()
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        // A fixed seed: the same cases on every run (the project is deterministic).
        #![proptest_config(ProptestConfig {
            cases: 8,
            rng_seed: proptest::test_runner::RngSeed::Fixed(option_env!("IDENTIFY_PROPTEST_SEED").map_or(20240716, |s| s.parse().unwrap())),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        #[test]
        fn noise_free_mimo_data_give_the_poles(seed in any::<u64>(), n in 3usize..=6) {
            let mut rng = Rng(seed);
            let (sys, poles) = random_system(&mut rng, n, 2, 2, (0.3, 0.9), 0.05);
            let e = simulate(&mut rng, &sys, 2000, 0.0);
            let id = identify(Method::Moesp, std::slice::from_ref(&e), 8, Order::LargestGap { max: None });
            prop_assert_eq!(id.order, n, "{}", id.order_reason);
            prop_assert_eq!(id.path, RFactorPath::Qr);
            let err = pole_error(&id.system, &poles);
            prop_assert!(err < 1e-6, "pole error {err:e}");
            // Markov parameters too (B, D from the state equations).
            let h_true = markov_mimo(&sys, 6);
            let h_est = markov_mimo(&id.system, 6);
            let scale = h_true.iter().map(|x| x.abs()).fold(0.0, f64::max);
            let diff = h_true.iter().zip(&h_est).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            prop_assert!(diff < 1e-6 * scale, "Markov parameters differ by {diff:e}");
        }

        #[test]
        fn noisy_mimo_data_give_the_poles_approximately(seed in any::<u64>(), n in 3usize..=5) {
            let mut rng = Rng(seed);
            let (sys, poles) = random_system(&mut rng, n, 2, 2, (0.5, 0.9), 0.15);
            // Output noise of 2 % of the output's RMS; pole radii of at least 0.5, so that no
            // mode decays so fast that it sinks into the noise floor of the singular values.
            let e = simulate(&mut rng, &sys, 2000, 0.02);
            let id = identify(Method::Moesp, std::slice::from_ref(&e), 8, Order::Fixed(n));
            // The worst pole (usually a weakly visible one) within 0.1, the typical one within 0.03.
            let est = system::eigenvalues(id.system.a()).unwrap();
            let errors: Vec<f64> = system::match_poles(&poles, &est).iter().map(|(z, w)| (z - w).norm()).collect();
            let worst = errors.iter().cloned().fold(0.0, f64::max);
            let mean = errors.iter().sum::<f64>() / errors.len() as f64;
            prop_assert!(worst < 0.1 && mean < 0.03, "pole errors {errors:?}");
        }
    }
}

/// All Markov parameters `D, CB, CAB, …` flattened.
fn markov_mimo(sys: &StateSpace, count: usize) -> Vec<f64> {
    let mut out: Vec<f64> = linalg::vec_of(sys.d().as_ref());
    let mut x = sys.b().clone();
    for _ in 1..count {
        out.extend(linalg::vec_of((sys.c() * &x).as_ref()));
        x = sys.a() * &x;
    }
    out
}

/// Output noise with a resonance of its own (white noise through a lightly damped second-order
/// filter at another frequency), as vibrations of a test stand add to a sensor reading.
fn add_resonant_noise(rng: &mut Rng, e: &mut Experiment, relative: f64, pole: c64) {
    let (a1, a2) = (2.0 * pole.re, -pole.norm_sqr());
    let n = e.y.nrows();
    let mut v = vec![0.0; n];
    for k in 0..n {
        let past = if k >= 2 {
            a1 * v[k - 1] + a2 * v[k - 2]
        } else if k == 1 {
            a1 * v[0]
        } else {
            0.0
        };
        v[k] = past + rng.normal();
    }
    let rms = |x: &mut dyn Iterator<Item = f64>| {
        let (s, c) = x.fold((0.0, 0usize), |(s, c), z| (s + z * z, c + 1));
        (s / c as f64).sqrt()
    };
    let sy = rms(&mut e.y.col_as_slice(0).iter().copied());
    let sv = rms(&mut v.iter().copied());
    for (k, vk) in v.iter().enumerate() {
        e.y[(k, 0)] += relative * sy / sv * vk;
    }
}

#[test]
fn pi_moesp_sees_only_the_input_driven_dynamics_under_resonant_output_noise() {
    // A second-order system at θ = 0.6 rad, output noise at θ = 1.8 rad with |z| = 0.98 and 30 %
    // of the output's RMS. The past outputs carry the noise resonance, so PO-MOESP's singular
    // values show it as two more states; the past inputs do not, so PI-MOESP's show two states
    // and its poles are those of the system.
    let mut rng = Rng(7);
    let truth = c64::from_polar(0.9, 0.6);
    let a = Mat::from_fn(2, 2, |i, j| match (i, j) {
        (0, 0) | (1, 1) => truth.re,
        (0, 1) => truth.im,
        _ => -truth.im,
    });
    let sys = StateSpace::discrete(
        a,
        Mat::from_fn(2, 1, |i, _| [1.0, 0.5][i]),
        Mat::from_fn(1, 2, |_, j| [1.0, -0.3][j]),
        Mat::zeros(1, 1),
        1.0,
    )
    .unwrap();
    let mut e = simulate(&mut rng, &sys, 20_000, 0.0);
    add_resonant_noise(&mut rng, &mut e, 0.3, c64::from_polar(0.98, 1.8));
    let exps = std::slice::from_ref(&e);
    let pi = identify(Method::PiMoesp, exps, 10, Order::LargestGap { max: Some(6) });
    assert_eq!(pi.order, 2, "PI-MOESP: {} {:?}", pi.order_reason, &pi.singular_values[..6]);
    let err = pole_error(&pi.system, &[truth, truth.conj()]);
    assert!(err < 0.01, "PI-MOESP pole error {err:e}");
    let po = identify(Method::Moesp, exps, 10, Order::LargestGap { max: Some(6) });
    assert_eq!(po.order, 4, "PO-MOESP: {} {:?}", po.order_reason, &po.singular_values[..6]);
    let est = system::eigenvalues(po.system.a()).unwrap();
    let noise_pole = c64::from_polar(0.98, 1.8);
    let nearest = est.iter().map(|z| (z - noise_pole).norm()).fold(f64::INFINITY, f64::min);
    assert!(nearest < 0.02, "PO-MOESP should model the noise resonance: {est:?}");
}

#[test]
fn n4sid_cva_and_pi_moesp_recover_the_poles_of_noise_free_data() {
    for seed in [1u64, 2, 3] {
        let mut rng = Rng(seed);
        let (sys, poles) = random_system(&mut rng, 4, 2, 2, (0.3, 0.9), 0.05);
        let e = simulate(&mut rng, &sys, 1500, 0.0);
        for method in [Method::N4sid, Method::Cva, Method::PiMoesp] {
            let id = identify(method, std::slice::from_ref(&e), 6, Order::LargestGap { max: None });
            assert_eq!(id.order, 4, "{method}: {}", id.order_reason);
            let err = pole_error(&id.system, &poles);
            assert!(err < 1e-6, "{method} seed {seed}: pole error {err:e}");
        }
        // CVA's singular values are canonical correlations: n of them are 1 without noise.
        let id = identify(Method::Cva, std::slice::from_ref(&e), 6, Order::Fixed(4));
        for s in &id.singular_values[..4] {
            assert!((s - 1.0).abs() < 1e-6, "{:?}", id.singular_values);
        }
    }
}

#[test]
fn several_experiments_are_combined_and_each_gets_its_x0() {
    let mut rng = Rng(11);
    let (sys, poles) = random_system(&mut rng, 3, 1, 1, (0.3, 0.9), 0.1);
    let e1 = simulate(&mut rng, &sys, 400, 0.0);
    let e2 = simulate(&mut rng, &sys, 700, 0.0);
    let id = identify(Method::Moesp, &[e1.clone(), e2.clone()], 6, Order::Fixed(3));
    assert!(pole_error(&id.system, &poles) < 1e-7);
    assert_eq!(id.x0.len(), 2);
    assert_eq!(id.explanation.columns, (400 - 11) + (700 - 11));
    // The simulated outputs from each x0 reproduce each record.
    for (e, x0) in [&e1, &e2].into_iter().zip(&id.x0) {
        let mut x = Mat::from_fn(3, 1, |i, _| x0[i]);
        let mut worst: f64 = 0.0;
        for t in 0..e.u.nrows() {
            let ut = Mat::from_fn(1, 1, |_, _| e.u[(t, 0)]);
            let yt = id.system.c() * &x + id.system.d() * &ut;
            worst = worst.max((yt[(0, 0)] - e.y[(t, 0)]).abs());
            x = id.system.a() * &x + id.system.b() * &ut;
        }
        assert!(worst < 1e-6, "{worst}");
    }
}

#[test]
fn without_feedthrough_d_is_zero() {
    let mut rng = Rng(5);
    let (sys, _) = random_system(&mut rng, 3, 1, 1, (0.3, 0.8), 0.1);
    let (a, b, c, _, dt) = sys.into_parts();
    let sys = StateSpace::new(a, b, c, Mat::zeros(1, 1), dt).unwrap();
    let e = simulate(&mut rng, &sys, 600, 0.0);
    for bd in [BdMethod::States, BdMethod::SimulationError] {
        let id = Identification::builder()
            .horizon(6)
            .order(Order::Fixed(3))
            .feedthrough(false)
            .bd_method(bd)
            .build()
            .unwrap()
            .run(std::slice::from_ref(&e), 1.0)
            .unwrap();
        assert_eq!(id.system.d()[(0, 0)], 0.0);
        let diff = markov_mimo(&sys, 8)
            .iter()
            .zip(markov_mimo(&id.system, 8))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff < 1e-7, "{bd:?}: {diff}");
    }
}

#[test]
fn an_unstable_estimate_is_made_stable_with_a_warning() {
    // y = G u with a pole at 1.02: the unconstrained estimate is unstable.
    let sys = StateSpace::discrete(
        lti::mat(&[&[1.02, 0.0], &[0.0, 0.5]]),
        lti::mat(&[&[1.0], &[1.0]]),
        lti::mat(&[&[1.0, 1.0]]),
        lti::mat(&[&[0.0]]),
        1.0,
    )
    .unwrap();
    let mut rng = Rng(3);
    let e = simulate(&mut rng, &sys, 300, 0.0);
    let free = identify(Method::Moesp, std::slice::from_ref(&e), 5, Order::Fixed(2));
    assert!(!free.system.is_stable().unwrap());
    let id = Identification::builder().horizon(5).order(Order::Fixed(2)).stable(true).build().unwrap();
    let id = id.run(std::slice::from_ref(&e), 1.0).unwrap();
    assert!(id.system.is_stable().unwrap());
    let w: Vec<String> = id.warnings.iter().map(Warning::to_string).collect();
    assert!(matches!(id.warnings[..], [Warning::UnstablePolesReflected { .. }]), "{w:?}");
    assert!(w[0].contains("1.0200") && w[0].contains("reflected"), "{w:?}");
    assert!(id.explanation.stable_enforced);
    // Only the unstable pole moved, to 1/1.02; the one at 0.5 is kept.
    let mut p: Vec<f64> = system::eigenvalues(id.system.a()).unwrap().iter().map(|z| z.re).collect();
    p.sort_by(f64::total_cmp);
    assert!((p[0] - 0.5).abs() < 1e-6 && (p[1] - 1.0 / 1.02).abs() < 1e-6, "{p:?}");
    // From a stream (no data for B, D) the stable shift equation is used instead (noisy data:
    // the stream has no QR fallback for the exactly rank-deficient noise-free correlations).
    let noisy = simulate(&mut rng, &sys, 300, 0.01);
    let mut acc = CorrelationAccumulator::new(1, 1, 5, 5).unwrap();
    acc.push_experiment(&noisy).unwrap();
    let st = Identification::builder().horizon(5).order(Order::Fixed(2)).stable(true).build().unwrap();
    let st = st.run_accumulated(&acc, 1.0).unwrap();
    assert!(st.system.is_stable().unwrap());
    assert!(
        st.warnings.iter().any(|w| matches!(w, Warning::UnstablePolesShifted { .. })
            && w.to_string().contains("moved the poles")),
        "{:?}",
        st.warnings
    );
}

#[test]
fn reflecting_unstable_poles_keeps_the_stable_ones_and_the_resonance_frequency() {
    // A pair at 1.05 e^{±0.7j} and a stable pair at 0.6 e^{±2j}, in a coupled basis.
    let (p, q) = (c64::from_polar(1.05, 0.7), c64::from_polar(0.6, 2.0));
    let blockdiag = lti::mat(&[
        &[p.re, p.im, 0.3, 0.0],
        &[-p.im, p.re, 0.0, 0.2],
        &[0.0, 0.0, q.re, q.im],
        &[0.0, 0.0, -q.im, q.re],
    ]);
    let t = lti::mat(&[
        &[1.0, 0.2, 0.0, 0.1],
        &[0.0, 1.0, 0.3, 0.0],
        &[0.1, 0.0, 1.0, 0.2],
        &[0.0, 0.1, 0.0, 1.0],
    ]);
    let tinv = linalg::lstsq(t.as_ref(), Mat::<f64>::identity(4, 4).as_ref(), 1e-14, "T").unwrap().x;
    let a = &t * &blockdiag * &tinv;
    let reflected = system::reflect_unstable_poles(&a).unwrap().expect("an unstable A is reflected");
    let got = system::eigenvalues(&reflected).unwrap();
    let want = [p.inv().conj(), p.inv(), q, q.conj()];
    for w in want {
        let d = got.iter().map(|z| (z - w).norm()).fold(f64::INFINITY, f64::min);
        assert!(d < 1e-10, "{w} missing from {got:?}");
    }
    assert!(
        system::reflect_unstable_poles(&blockdiag.as_ref().subrows(2, 2).subcols(2, 2).to_owned())
            .unwrap()
            .is_none()
    );
}

#[test]
fn errors_say_what_the_data_cannot_support() {
    let mut rng = Rng(8);
    let (sys, _) = random_system(&mut rng, 2, 1, 1, (0.3, 0.8), 0.1);
    let e = simulate(&mut rng, &sys, 100, 0.0);
    // Too few samples: N ≥ 2(m+l+1)s − 1 = 6s − 1.
    let err = Identification::builder()
        .horizon(20)
        .build()
        .unwrap()
        .run(std::slice::from_ref(&e), 1.0)
        .unwrap_err();
    assert_eq!(
        err,
        IdentifyError::TooFewSamples { experiment: "simulated (experiment 1)".into(), have: 100, need: 119 }
    );
    // Order 0 and too large an order.
    assert!(matches!(
        Identification::builder().order(Order::Fixed(0)).build(),
        Err(IdentifyError::InvalidOrder(_))
    ));
    let err = Identification::builder()
        .horizon(5)
        .order(Order::Fixed(5))
        .build()
        .unwrap()
        .run(std::slice::from_ref(&e), 1.0);
    let msg = err.unwrap_err().to_string();
    assert!(msg.contains("l(f−1) = 4"), "{msg}");
    // A constant input is not persistently exciting.
    let constant =
        Experiment { u: Mat::from_fn(100, 1, |_, _| 1.0), y: e.y.clone(), source: "step.csv".into() };
    let err = Identification::builder().horizon(5).build().unwrap().run(&[constant], 1.0).unwrap_err();
    assert!(matches!(err, IdentifyError::NotPersistentlyExciting(_)), "{err}");
    // A single sinusoid excites order 2 only.
    let sine = Experiment {
        u: Mat::from_fn(100, 1, |t, _| (0.3 * t as f64).sin()),
        y: e.y.clone(),
        source: "sine.csv".into(),
    };
    let err = Identification::builder().horizon(5).build().unwrap().run(&[sine], 1.0).unwrap_err();
    assert!(err.to_string().contains("persistently exciting"), "{err}");
    // NaN in the data names the experiment and sample.
    let mut bad = e.clone();
    bad.y[(41, 0)] = f64::NAN;
    let err = Identification::builder().horizon(5).build().unwrap().run(&[bad], 1.0).unwrap_err().to_string();
    assert!(err.contains("sample 42") && err.contains("output column 1"), "{err}");
    // Mismatched experiments.
    let other = Experiment { u: Mat::zeros(100, 2), y: Mat::zeros(100, 1), source: "two-inputs.csv".into() };
    let err =
        Identification::builder().horizon(5).build().unwrap().run(&[e, other], 1.0).unwrap_err().to_string();
    assert!(err.contains("two-inputs.csv"), "{err}");
}

#[test]
fn a_streamed_record_gives_the_same_model_as_the_whole_record() {
    let e = slicot_dryer("IB01AD.dat", 2);
    let mut acc = CorrelationAccumulator::new(1, 1, 15, 15).unwrap();
    for t in 0..1000 {
        acc.push_sample(&[e.u[(t, 0)]], &[e.y[(t, 0)]]);
    }
    acc.end_experiment("stream").unwrap();
    let settings = Identification::builder().horizon(15).order(Order::Fixed(4)).build().unwrap();
    let streamed = settings.run_accumulated(&acc, 1.0).unwrap();
    let whole = settings.run(std::slice::from_ref(&e), 1.0).unwrap();
    for (a, b) in streamed.singular_values.iter().zip(&whole.singular_values) {
        assert!((a - b).abs() < 1e-9 * a.max(1.0));
    }
    let diff = markov(&streamed.system, 10)
        .iter()
        .zip(markov(&whole.system, 10))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-9);
    assert!(streamed.x0.is_empty());
}

/// Noise-free data satisfy the N4SID equations exactly, whatever the weighting (and so whatever the
/// basis of Γ): the Markov parameters come out exact, with D = 0 kept exactly when asked.
#[test]
fn n4sid_b_d_are_exact_on_noise_free_mimo_data() {
    let mut rng = Rng(11);
    let (sys, _) = random_system(&mut rng, 4, 2, 2, (0.3, 0.85), 0.1);
    let e = simulate(&mut rng, &sys, 800, 0.0);
    for method in [Method::Moesp, Method::N4sid, Method::Cva] {
        let id = Identification::builder()
            .method(method)
            .horizon(6)
            .order(Order::Fixed(4))
            .bd_method(BdMethod::N4sid)
            .build()
            .unwrap()
            .run(std::slice::from_ref(&e), 1.0)
            .unwrap();
        let diff = markov_mimo(&sys, 10)
            .iter()
            .zip(markov_mimo(&id.system, 10))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff < 1e-7, "{method}: Markov parameters off by {diff}");
    }
    let (a, b, c, _, dt) = sys.into_parts();
    let strictly_proper = StateSpace::new(a, b, c, Mat::zeros(2, 2), dt).unwrap();
    let e = simulate(&mut rng, &strictly_proper, 800, 0.0);
    let id = Identification::builder()
        .horizon(6)
        .order(Order::Fixed(4))
        .feedthrough(false)
        .bd_method(BdMethod::N4sid)
        .build()
        .unwrap()
        .run(std::slice::from_ref(&e), 1.0)
        .unwrap();
    assert!((0..2).all(|i| (0..2).all(|j| id.system.d()[(i, j)] == 0.0)));
    let diff = markov_mimo(&strictly_proper, 10)
        .iter()
        .zip(markov_mimo(&id.system, 10))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-7, "without feedthrough: {diff}");
}

/// N4sid needs only the R factor, so a streamed record gives the model of the whole record.
#[test]
fn n4sid_b_d_work_on_a_streamed_record() {
    let e = slicot_dryer("IB01BD.dat", 3);
    let mut acc = CorrelationAccumulator::new(1, 1, 15, 15).unwrap();
    for t in 0..1000 {
        acc.push_sample(&[e.u[(t, 0)]], &[e.y[(t, 0)]]);
    }
    acc.end_experiment("stream").unwrap();
    let settings = Identification::builder()
        .horizon(15)
        .order(Order::Fixed(4))
        .bd_method(BdMethod::N4sid)
        .build()
        .unwrap();
    let streamed = settings.run_accumulated(&acc, 1.0).unwrap();
    let whole = settings.run(std::slice::from_ref(&e), 1.0).unwrap();
    assert_eq!(streamed.explanation.bd_method, BdMethod::N4sid);
    let diff = markov(&streamed.system, 10)
        .iter()
        .zip(markov(&whole.system, 10))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-9, "{diff}");
    let (rs, rw) = (streamed.noise_covariance.unwrap().r[(0, 0)], whole.noise_covariance.unwrap().r[(0, 0)]);
    assert!((rs - rw).abs() < 1e-12, "Ry {rs} vs {rw}");
}

#[test]
fn the_default_horizon_follows_the_order_the_outputs_and_the_record() {
    let s = |order: Order, m, l, n| default_horizon(&order, m, l, n);
    // One output: n + 2 block rows, at least 10 (the paper's order 48 gets 50).
    assert_eq!(s(Order::Fixed(48), 1, 1, None), 50);
    assert_eq!(s(Order::Fixed(4), 1, 1, None), 10);
    assert_eq!(s(Order::Auto { max: Some(20) }, 1, 1, None), 22);
    assert_eq!(s(Order::Auto { max: None }, 1, 1, None), 10);
    // Fifty outputs need only ⌈20/50⌉ + 1 block rows for order 20: the floor of 10 applies.
    assert_eq!(s(Order::Fixed(20), 50, 50, None), 10);
    assert_eq!(s(Order::Fixed(120), 2, 4, None), 32);
    // A short record: the largest s with N ≥ 2s(m+l+1) − 1, but never below what the order needs.
    assert_eq!(s(Order::Fixed(4), 1, 1, Some(50)), 8);
    assert_eq!(s(Order::Fixed(4), 1, 1, Some(10)), 5);
    assert_eq!(s(Order::Fixed(48), 1, 1, Some(100_000)), 50);
}

/// The structured solver of the B, D least squares (normal equations from the Kronecker blocks)
/// gives the B, D, covariances and condition number of the dense formulation it replaced, on a
/// noisy MIMO case, with and without feedthrough.
#[test]
fn structured_b_d_least_squares_equal_the_dense_formulation() {
    let mut rng = Rng(23);
    let (sys, _) = random_system(&mut rng, 5, 3, 2, (0.3, 0.9), 0.05);
    let e = simulate(&mut rng, &sys, 3000, 0.1);
    let (m, l, s, n) = (3, 2, 6, 5);
    let mut acc = CorrelationAccumulator::new(m, l, s, s).unwrap();
    acc.push_experiment(&e).unwrap();
    let rf = RFactor::from_accumulator(&acc).map_err(|(e, _)| e).unwrap();
    let blocks = Blocks::new(m, l, s, s);
    let proj = weights::weighted_projection(&rf, blocks, Method::Moesp).unwrap();
    let gamma = proj.observability(n);
    let ac = system::a_c_from_observability(gamma.as_ref(), l, false).unwrap();
    let rel = |x: &Mat<f64>, y: &Mat<f64>| (x - y).norm_max() / y.norm_max().max(f64::MIN_POSITIVE);
    for feedthrough in [true, false] {
        let problem = BdProblem {
            rf: &rf,
            blocks,
            gamma: gamma.as_ref(),
            a: &ac.a,
            c: &ac.c,
            m,
            feedthrough,
            samples: 3000,
        };
        let reference = system::b_d_from_states_reference(&problem).unwrap();
        for dense in [false, true] {
            let got = system::b_d_from_states_by(&problem, dense).unwrap();
            assert!(rel(&got.b, &reference.b) < 1e-10, "B, dense {dense}, feedthrough {feedthrough}");
            if feedthrough {
                assert!(rel(&got.d, &reference.d) < 1e-10, "D, dense {dense}");
            } else {
                assert!(got.d.norm_max() == 0.0);
            }
            assert!(rel(&got.covariance, &reference.covariance) < 1e-10, "covariance, dense {dense}");
            assert!((got.condition / reference.condition - 1.0).abs() < 1e-6, "condition, dense {dense}");
        }
    }
}

/// The correlation pass splits the record into fixed chunks summed in order: 1, 2 and 3 threads
/// give the same bits of the Gram matrix and of the identified model.
#[test]
fn the_thread_count_changes_no_bit_of_the_identification() {
    let mut rng = Rng(31);
    let (sys, _) = random_system(&mut rng, 4, 2, 2, (0.3, 0.9), 0.05);
    let e = simulate(&mut rng, &sys, 3 * hankel::CHUNK + 777, 0.1);
    let bits = |m: &Mat<f64>| -> Vec<u64> {
        (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| (i, j)))
            .map(|(i, j)| m[(i, j)].to_bits())
            .collect()
    };
    let run = |threads: usize| {
        let (acc, id) = lti::parallel::with_threads(threads, || {
            let mut acc = CorrelationAccumulator::new(2, 2, 8, 8).unwrap();
            acc.push_experiment(&e).unwrap();
            (acc, identify(Method::Moesp, std::slice::from_ref(&e), 8, Order::Fixed(4)))
        });
        let s = &id.system;
        (bits(&acc.gram()), [bits(s.a()), bits(s.b()), bits(s.c()), bits(s.d())])
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}
