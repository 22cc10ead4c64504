//! hankel against SLICOT on noisy data: three random stable 2×2 systems (orders 4, 5, 6), 2000
//! samples with 10 % output noise, identified by SLICOT IB01AD (MOESP, Cholesky) + IB01BD
//! (METH='C') through ctrlsys — the reference numbers in `data/slicot_noisy/*.slicot.json`, made by
//! `scripts/peers/slicot_reference.py`. hankel's MOESP with `BdMethod::N4sid` is the same
//! algorithm, so it must give SLICOT's singular values, poles and Markov parameters, and with them
//! exactly SLICOT's accuracy against the true poles. (In the order-5 case the real pole at 0.53
//! sinks into the noise floor, σ5 ≈ σ6: both place it at −0.83, and both have that pole error.)
use lti::faer::{Mat, c64};
use serde_json::Value;
use subspace::data::Experiment;
use subspace::identify::{BdMethod, Identification, Method, Order};

fn data_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/slicot_noisy")
}

fn read_json(name: &str) -> Value {
    let path = data_dir().join(name);
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"))).unwrap()
}

/// The CSV `u1,u2,y1,y2` as an experiment.
fn experiment(name: &str) -> Experiment {
    let path = data_dir().join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let rows: Vec<Vec<f64>> =
        text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    Experiment {
        u: Mat::from_fn(rows.len(), 2, |i, j| rows[i][j]),
        y: Mat::from_fn(rows.len(), 2, |i, j| rows[i][2 + j]),
        source: name.into(),
    }
}

fn complex_list(v: &Value) -> Vec<c64> {
    v.as_array().unwrap().iter().map(|p| c64::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap())).collect()
}

/// Pairs each pole of `a` with its nearest unused pole of `b` (greedy on the sorted distances;
/// the poles here are well separated) and returns the largest distance.
fn matched_distance(a: &[c64], b: &[c64]) -> f64 {
    let mut used = vec![false; b.len()];
    let mut worst: f64 = 0.0;
    for z in a {
        let (k, d) = b
            .iter()
            .enumerate()
            .filter(|(k, _)| !used[*k])
            .map(|(k, w)| (k, (z - w).norm()))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        used[k] = true;
        worst = worst.max(d);
    }
    worst
}

fn markov(sys: &lti::StateSpace, count: usize) -> Vec<Vec<f64>> {
    let mut out = vec![sys.d().col_iter().flat_map(|c| c.iter().copied().collect::<Vec<_>>()).collect()];
    let mut x = sys.b().clone();
    for _ in 1..count {
        let h = sys.c() * &x;
        out.push(h.col_iter().flat_map(|c| c.iter().copied().collect::<Vec<_>>()).collect());
        x = sys.a() * &x;
    }
    out
}

#[test]
fn hankel_reaches_exactly_slicots_accuracy_on_noisy_mimo_data() {
    for case in ["mimo2x2_n4", "mimo2x2_n5", "mimo2x2_n6"] {
        let reference = read_json(&format!("{case}.slicot.json"));
        let truth = read_json(&format!("{case}.truth.json"));
        let (n, s) =
            (reference["order"].as_u64().unwrap() as usize, reference["horizon"].as_u64().unwrap() as usize);
        let e = experiment(reference["data"].as_str().unwrap());
        let id = Identification::builder()
            .method(Method::Moesp)
            .horizon(s)
            .order(Order::Fixed(n))
            .bd_method(BdMethod::N4sid)
            .build()
            .unwrap()
            .run(std::slice::from_ref(&e), 1.0)
            .unwrap();

        let sv_ref: Vec<f64> =
            reference["singular_values"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(id.singular_values.len(), sv_ref.len(), "{case}");
        for (k, (a, b)) in id.singular_values.iter().zip(&sv_ref).enumerate() {
            assert!((a - b).abs() <= 1e-9 * sv_ref[0], "{case}: σ{} = {a} vs SLICOT {b}", k + 1);
        }

        let poles: Vec<c64> = id.system.poles().unwrap().iter().map(|p| p.value).collect();
        let slicot_poles = complex_list(&reference["poles"]);
        let true_poles = complex_list(&truth["provenance"]["poles"]);
        let to_slicot = matched_distance(&poles, &slicot_poles);
        assert!(to_slicot < 1e-8, "{case}: poles differ from SLICOT's by {to_slicot:e}");
        let (ours, theirs) =
            (matched_distance(&true_poles, &poles), matched_distance(&true_poles, &slicot_poles));
        eprintln!("{case}: largest pole error hankel {ours:.6e}, SLICOT {theirs:.6e}");
        assert!((ours - theirs).abs() < 1e-8, "{case}: pole error {ours} vs SLICOT {theirs}");

        let h_ref = reference["markov_parameters"].as_array().unwrap();
        let h = markov(&id.system, h_ref.len());
        let scale = h_ref
            .iter()
            .flat_map(|m| m.as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter()))
            .map(|v| v.as_f64().unwrap().abs())
            .fold(0.0, f64::max);
        for (k, (ours, theirs)) in h.iter().zip(h_ref).enumerate() {
            // SLICOT's matrices are row-major nested lists, ours column-major flattened.
            let rows = theirs.as_array().unwrap();
            let (p, m) = (rows.len(), rows[0].as_array().unwrap().len());
            for i in 0..p {
                for j in 0..m {
                    let want = rows[i][j].as_f64().unwrap();
                    let got = ours[j * p + i];
                    assert!(
                        (got - want).abs() < 1e-7 * scale,
                        "{case}: Markov parameter {k} ({i},{j}): {got} vs SLICOT {want}"
                    );
                }
            }
        }
    }
}
