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
        .order(Order::Auto { max: None })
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

#[test]
fn ib01bd_poles_feedthrough_markov_parameters_and_noise() {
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
    // D and the Markov parameters D, CB, CAB, … (basis independent). SLICOT's B, D come from its
    // own N4SID least squares (IB01PD); ours weights the same equations by L11 and lands within
    // 2.5e-4 of its D and 0.3 % of the largest Markov parameter.
    let d = id.system.d()[(0, 0)];
    assert!((d - -0.0041).abs() < 3e-4, "D = {d}");
    for (k, (g, w)) in markov(&id.system, 20).iter().zip(markov(&slicot, 20)).enumerate() {
        assert!((g - w).abs() < 6e-4, "Markov parameter {k}: {g} vs SLICOT {w}");
    }
    // Output noise covariance Ry = 0.0012 (printed to 4 decimals).
    let nc = id.noise_covariance.as_ref().unwrap();
    assert!((nc.r[(0, 0)] - 0.0012).abs() < 0.5e-4, "Ry = {}", nc.r[(0, 0)]);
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
