//! Tests of the data reader, the data set and detrending.

use super::*;
use proptest::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Writes `text` to a fresh file in a per-process scratch folder and returns its path.
fn scratch(name: &str, text: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!("subspace-data-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    let path = dir.join(format!("{k}-{name}"));
    std::fs::write(&path, text).unwrap();
    path
}

fn daisy(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/daisy").join(name)
}

fn cols(s: &str) -> Vec<ColumnSpec> {
    parse_column_list(s).unwrap()
}

fn opts(inputs: &str, outputs: &str, time: TimeBase) -> LoadOptions {
    LoadOptions { inputs: cols(inputs), outputs: cols(outputs), time, range: None }
}

fn fs(hz: f64) -> TimeBase {
    TimeBase::SampleRate(hz)
}

fn load_err(text: &str, o: &LoadOptions) -> (String, DataError) {
    let p = scratch("bad.csv", text);
    let e = load_experiment(&p, o).expect_err("the file should be rejected");
    (p.display().to_string(), e)
}

const SMALL_CSV: &str = "# a comment\nt,u,y\n0.0,1,10\n0.1,2,20\n0.2,3,30\n0.3,4,40\n";

#[test]
fn column_specs_parse() {
    assert_eq!(
        parse_column_list("u1, 3 ,y").unwrap(),
        vec![ColumnSpec::Name("u1".into()), ColumnSpec::Index(3), ColumnSpec::Name("y".into())]
    );
    assert!(matches!(parse_column_list("0"), Err(DataError::InvalidColumnSpec { .. })));
    assert!(matches!(parse_column_list("u1,,y"), Err(DataError::InvalidColumnSpec { .. })));
    assert!(matches!(parse_column_list(""), Err(DataError::InvalidColumnSpec { .. })));
}

#[test]
fn ranges_parse() {
    assert_eq!("1:900".parse::<SampleRange>().unwrap(), SampleRange { first: 1, last: 900 });
    assert_eq!("5:5".parse::<SampleRange>().unwrap().len(), 1);
    for bad in ["0:3", "4:3", "1-3", "a:3", "3:"] {
        assert!(matches!(bad.parse::<SampleRange>(), Err(DataError::InvalidRange { .. })), "{bad}");
    }
}

#[test]
fn detrend_names_round_trip() {
    for d in [Detrend::None, Detrend::Mean, Detrend::Linear] {
        assert_eq!(d.as_str().parse::<Detrend>().unwrap(), d);
    }
    assert_eq!("Linear".parse::<Detrend>().unwrap(), Detrend::Linear);
    assert!(matches!("quadratic".parse::<Detrend>(), Err(DataError::InvalidDetrend(_))));
}

#[test]
fn csv_with_header_by_name_and_time_column() {
    let p = scratch("small.csv", SMALL_CSV);
    let o = opts("u", "y", TimeBase::TimeColumn(ColumnSpec::Name("t".into())));
    let e = load_experiment(&p, &o).unwrap();
    assert_eq!(e.experiment.n_samples(), 4);
    assert_eq!(e.experiment.u[(2, 0)], 3.0);
    assert_eq!(e.experiment.y[(3, 0)], 40.0);
    assert!((e.dt - 0.1).abs() < 1e-15);
    assert_eq!(e.input_names, vec!["u"]);
    assert_eq!(e.output_names, vec!["y"]);
    assert_eq!(e.file.rows, 4);
    let tc = e.time_check.unwrap();
    assert!(tc.worst_relative < 1e-12);
    // Columns of a headed file may also be chosen by index.
    let by_index = load_experiment(&p, &opts("2", "3", fs(10.0))).unwrap();
    assert_eq!(by_index.experiment.u, e.experiment.u);
    assert_eq!(by_index.input_names, vec!["u"]);
}

#[test]
fn headerless_whitespace_semicolon_and_quoted_header() {
    let p = scratch("plain.dat", "% matlab comment\n  1.0\t 2.0 \n 3.0   4.0\t\n\n5 6\n");
    let e = load_experiment(&p, &opts("1", "2", fs(2.0))).unwrap();
    assert_eq!(e.experiment.n_samples(), 3);
    assert_eq!(e.experiment.y[(2, 0)], 6.0);
    assert_eq!(e.dt, 0.5);
    assert_eq!(e.input_names, vec!["col1"]);
    let p = scratch("semi.csv", "1;2;3\n4;5;6\n");
    let e = load_experiment(&p, &opts("3", "1,2", fs(1.0))).unwrap();
    assert_eq!(e.experiment.u[(1, 0)], 6.0);
    assert_eq!(e.experiment.y[(1, 1)], 5.0);
    let p = scratch("quoted.csv", "\"time\",\"in\",\"out\",\n0,1,2,\n1,3,4,\n");
    let e = load_experiment(&p, &opts("in", "out", TimeBase::TimeColumn(ColumnSpec::Name("time".into()))))
        .unwrap();
    assert_eq!(e.experiment.y[(1, 0)], 4.0);
    assert_eq!(e.dt, 1.0);
}

#[test]
fn daisy_dryer_reads_as_described() {
    // README: 2 columns, 1000 rows, u ∈ {3.41, 6.41} with mean 5.0, y mean 4.89, range 3.20..6.25.
    let e = load_experiment(&daisy("dryer.dat"), &opts("1", "2", fs(1.0 / 0.08))).unwrap();
    let (u, y) = (&e.experiment.u, &e.experiment.y);
    assert_eq!(e.file.rows, 1000);
    assert_eq!(u.nrows(), 1000);
    assert_eq!((u[(0, 0)], y[(0, 0)]), (6.41, 4.7660989));
    assert_eq!((u[(1, 0)], y[(1, 0)]), (3.41, 4.7636589));
    assert!((0..1000).all(|k| u[(k, 0)] == 3.41 || u[(k, 0)] == 6.41));
    let mean = |c: &[f64]| c.iter().sum::<f64>() / c.len() as f64;
    assert!((mean(u.col_as_slice(0)) - 5.0).abs() < 0.005);
    assert!((mean(y.col_as_slice(0)) - 4.89).abs() < 0.005);
    let (lo, hi) = y.col_as_slice(0).iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!((lo - 3.20).abs() < 0.005 && (hi - 6.25).abs() < 0.005, "{lo} {hi}");
    // The checksum recorded in data/daisy/SOURCES.md.
    assert_eq!(e.file.sha256, "adcb2f5a1d9e174d08dd49f7f037626745b5e69cbda0bc1e8dca2a7c687d4538");
}

#[test]
fn daisy_glass_furnace_with_index_column_as_time() {
    // README: 10 columns, 1247 rows; column 1 the sample index, 2..4 inputs, 5..10 outputs (std ~1).
    let o = opts("2,3,4", "5,6,7,8,9,10", TimeBase::TimeColumn(ColumnSpec::Index(1)));
    let e = load_experiment(&daisy("glassfurnace.dat"), &o).unwrap();
    assert_eq!(e.file.rows, 1247);
    assert_eq!(e.dt, 1.0);
    assert_eq!(e.experiment.u.shape(), (1247, 3));
    assert_eq!(e.experiment.y.shape(), (1247, 6));
    assert_eq!(e.experiment.u[(0, 0)], -1.4468e-1);
    assert_eq!(e.experiment.y[(1246, 5)], -9.1109e-2);
    for c in
        (0..3).map(|j| e.experiment.u.col_as_slice(j)).chain((0..6).map(|j| e.experiment.y.col_as_slice(j)))
    {
        let m = c.iter().sum::<f64>() / c.len() as f64;
        let sd = (c.iter().map(|v| (v - m).powi(2)).sum::<f64>() / c.len() as f64).sqrt();
        assert!(m.abs() < 0.05 && (sd - 1.0).abs() < 0.05, "mean {m} std {sd}");
    }
    assert_eq!(e.file.sha256, "073cc118b7aaf589da46b8472be1767ed5240186a4d00df36bc389326a3f8f35");
    // The book's split: estimation 1:900, validation 901:1247.
    let mut val = o.clone();
    val.range = Some("901:1247".parse().unwrap());
    let v = load_experiment(&daisy("glassfurnace.dat"), &val).unwrap();
    assert_eq!(v.experiment.n_samples(), 347);
    assert_eq!(v.experiment.y[(346, 5)], -9.1109e-2);
    assert_eq!(v.experiment.u[(0, 0)], e.experiment.u[(900, 0)]);
    assert_eq!(v.experiment.source, format!("{}[901:1247]", daisy("glassfurnace.dat").display()));
    assert_eq!(v.file.rows, 1247);
}

#[test]
fn range_selects_samples_not_lines() {
    let p = scratch("r.csv", SMALL_CSV);
    let mut o = opts("u", "y", fs(10.0));
    o.range = Some("2:3".parse().unwrap());
    let e = load_experiment(&p, &o).unwrap();
    assert_eq!(e.experiment.u.col_as_slice(0), &[2.0, 3.0]);
    o.range = Some("3:5".parse().unwrap());
    let err = load_experiment(&p, &o).unwrap_err();
    assert!(matches!(err, DataError::RangeOutside { samples: 4, .. }), "{err}");
    assert!(err.to_string().contains("which has 4 samples"), "{err}");
}

#[test]
fn streaming_pass_sees_the_same_samples() {
    let o = opts("1", "2", fs(12.5));
    let loaded = load_experiment(&daisy("dryer.dat"), &o).unwrap();
    let mut k = 0;
    let rec = for_each_sample(&daisy("dryer.dat"), &o, |u, y| {
        assert_eq!(u[0], loaded.experiment.u[(k, 0)]);
        assert_eq!(y[0], loaded.experiment.y[(k, 0)]);
        k += 1;
    })
    .unwrap();
    assert_eq!(k, 1000);
    assert_eq!(rec, loaded.file);
    let p = scratch("jitter.csv", "t,u,y\n0,1,1\n1,1,1\n2.005,1,1\n3,1,1\n");
    let s = scan_samples(&p, &opts("u", "y", TimeBase::TimeColumn(ColumnSpec::Name("t".into()))), |_, _| {})
        .unwrap();
    assert_eq!(s.dt, 1.0);
    let tc = s.time_check.unwrap();
    assert!((tc.worst_deviation_s - 0.005).abs() < 1e-12 && tc.worst_row == 4, "{tc:?}");
}

#[test]
fn several_files_make_a_data_set() {
    let a = scratch("a.csv", SMALL_CSV);
    let b = scratch("b.csv", "t,u,y\n5.0,1,2\n5.1,3,4\n");
    let o = opts("u", "y", TimeBase::TimeColumn(ColumnSpec::Name("t".into())));
    let set = load_experiments(&[&a, &b], &o).unwrap();
    assert_eq!(set.experiments.len(), 2);
    assert_eq!(set.experiments[1].n_samples(), 2);
    assert_eq!(set.files.len(), 2);
    assert!((set.dt - 0.1).abs() < 1e-12);
    let c = scratch("c.csv", "t,u,y\n0,1,2\n0.2,3,4\n");
    let err = load_experiments(&[&a, &c], &o).unwrap_err();
    assert!(matches!(err, DataError::SampleTimesDiffer { .. }), "{err}");
    let d = scratch("d.csv", "t,v,y\n0,1,2\n0.1,3,4\n");
    let err = load_experiments(&[&a, &d], &opts("2", "3", fs(10.0))).unwrap_err();
    assert!(matches!(err, DataError::NamesDiffer { .. }), "{err}");
    assert!(matches!(load_experiments::<&Path>(&[], &o), Err(DataError::NoFiles)));
}

#[test]
fn error_empty_and_header_only() {
    let o = opts("1", "2", fs(1.0));
    let (f, e) = load_err("", &o);
    assert_eq!(e, DataError::Empty { file: f });
    let (_, e) = load_err("# only\n% comments\n\n", &o);
    assert!(matches!(e, DataError::Empty { .. }));
    let (f, e) = load_err("u,y\n", &o);
    assert_eq!(e.to_string(), format!("{f}: the file has a header row but no data rows"));
}

#[test]
fn error_ragged_row_names_the_line() {
    let (f, e) = load_err("u,y\n1,2\n# c\n3\n", &opts("u", "y", fs(1.0)));
    assert_eq!(e.to_string(), format!("{f}, row 4: 1 fields, expected 2 like the first row"));
}

#[test]
fn error_unparsable_and_not_finite_cells() {
    let o = opts("u", "y", fs(1.0));
    let (f, e) = load_err("u,y\n1,2\n1,abc\n", &o);
    assert_eq!(e.to_string(), format!("{f}, row 3, column `y`: `abc` is not a number"));
    let mut text = String::from("u,y\n");
    for k in 0..15 {
        text += &format!("{k},1\n");
    }
    text += "1,NaN\n";
    let (f, e) = load_err(&text, &o);
    assert_eq!(e.to_string(), format!("{f}, row 17, column `y`: NaN is not a valid sample"));
    let (_, e) = load_err("u,y\n-inf,1\n", &o);
    assert!(matches!(e, DataError::NotFinite { what: "-Inf", row: 2, .. }), "{e}");
    let (_, e) = load_err("1 2\n3 inf\n", &opts("1", "2", fs(1.0)));
    assert!(matches!(e, DataError::NotFinite { what: "Inf", row: 2, .. }), "{e}");
    assert!(e.to_string().contains("column 2"), "{e}");
}

#[test]
fn error_duplicate_unknown_and_out_of_range_columns() {
    let (f, e) = load_err("u,y,u\n1,2,3\n", &opts("u", "y", fs(1.0)));
    assert_eq!(
        e.to_string(),
        format!("{f}: the header names `u` twice (columns 1 and 3); names must be unique")
    );
    let (f, e) = load_err("t,u,y\n0,1,2\n", &opts("x", "y", fs(1.0)));
    assert_eq!(e.to_string(), format!("{f}: no column named `x`; the columns are `t`, `u`, `y`"));
    let (_, e) = load_err("1,2\n3,4\n", &opts("u", "2", fs(1.0)));
    assert!(matches!(e, DataError::NoHeader { columns: 2, .. }), "{e}");
    let (f, e) = load_err("1,2\n3,4\n", &opts("1", "5", fs(1.0)));
    assert_eq!(e.to_string(), format!("{f}: column 5 is out of range: the file has 2 columns"));
}

#[test]
fn error_column_used_twice() {
    let (_, e) = load_err("u,y\n1,2\n", &opts("u", "1", fs(1.0)));
    assert!(matches!(e, DataError::ColumnReused { first: "an input", second: "an output", .. }), "{e}");
    let (_, e) = load_err("u,y\n1,2\n", &opts("u", "y", TimeBase::TimeColumn(ColumnSpec::Name("y".into()))));
    assert!(matches!(e, DataError::ColumnReused { second: "the time column", .. }), "{e}");
    let p = scratch("ok.csv", "u,y\n1,2\n");
    let o = LoadOptions { inputs: cols("u"), outputs: vec![], time: fs(1.0), range: None };
    assert_eq!(load_experiment(&p, &o).unwrap_err(), DataError::NoOutputs);
}

#[test]
fn error_time_not_increasing_or_not_uniform() {
    let o = opts("u", "y", TimeBase::TimeColumn(ColumnSpec::Name("t".into())));
    let (f, e) = load_err("t,u,y\n0,1,1\n1,1,1\n1,1,1\n", &o);
    assert_eq!(
        e.to_string(),
        format!("{f}, row 4, column `t`: time 1 s is not after the previous 1 s; time must increase")
    );
    let (_, e) = load_err("t,u,y\n0,1,1\n1,1,1\n2,1,1\n3.5,1,1\n4.5,1,1\n", &o);
    match &e {
        DataError::TimeNotUniform { row, step, reference, percent, .. } => {
            assert_eq!((*row, *step, *reference), (5, 1.5, 1.0));
            assert!((percent - 50.0).abs() < 1e-9);
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("deviates 50.000 % from the median step 1 s"), "{e}");
    // The row reported is the file line, past comments and blank lines.
    let (_, e) = load_err("t,u,y\n0,1,1\n# c\n1,1,1\n\n2,1,1\n3.5,1,1\n", &o);
    assert!(matches!(e, DataError::TimeNotUniform { row: 7, .. }), "{e}");
    let (_, e) = load_err("t,u,y\n0,1,1\n", &o);
    assert!(matches!(e, DataError::TooFewSamples { samples: 1, .. }), "{e}");
    let p = scratch("nu.csv", "t,u,y\n0,1,1\n1,1,1\n2,1,1\n3.5,1,1\n4.5,1,1\n");
    assert!(matches!(
        scan_samples(&p, &o, |_, _| {}),
        Err(DataError::TimeNotUniform { reference_name: "mean", .. })
    ));
}

#[test]
fn error_bad_sample_rate_and_missing_file() {
    let p = scratch("ok.csv", "u,y\n1,2\n");
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = load_experiment(&p, &opts("u", "y", fs(bad))).unwrap_err();
        assert!(matches!(e, DataError::InvalidSampleRate(_)), "{e}");
    }
    let e = load_experiment(Path::new("/nonexistent/x.csv"), &opts("u", "y", fs(1.0))).unwrap_err();
    assert!(
        matches!(e, DataError::Io { .. }) && e.to_string().starts_with("/nonexistent/x.csv: cannot read"),
        "{e}"
    );
}

#[test]
fn mean_detrend_leaves_zero_mean() {
    let mut e = load_experiment(&daisy("dryer.dat"), &opts("1", "2", fs(12.5))).unwrap().experiment;
    let before = e.clone();
    detrend(&mut e, Detrend::None);
    assert_eq!(e, before);
    detrend(&mut e, Detrend::Mean);
    for c in [e.u.col_as_slice(0), e.y.col_as_slice(0)] {
        assert!(c.iter().sum::<f64>().abs() < 1e-10);
    }
    // Only an offset was removed.
    assert!(((before.y[(7, 0)] - e.y[(7, 0)]) - (before.y[(0, 0)] - e.y[(0, 0)])).abs() < 1e-12);
}

#[test]
fn linear_detrend_removes_an_exact_line_and_leaves_residuals_orthogonal_to_time() {
    let n = 500;
    let mut e = Experiment {
        u: Mat::from_fn(n, 1, |k, _| 3.0 - 0.02 * k as f64),
        y: Mat::from_fn(n, 2, |k, j| (j as f64 + 1.0) * (0.1 * k as f64).sin() + 5.0 + 0.3 * k as f64),
        source: "synthetic".into(),
    };
    detrend(&mut e, Detrend::Linear);
    assert!(e.u.col_as_slice(0).iter().all(|v| v.abs() < 1e-12));
    for j in 0..2 {
        let c = e.y.col_as_slice(j);
        let sum: f64 = c.iter().sum();
        let tsum: f64 = c.iter().enumerate().map(|(k, v)| k as f64 * v).sum();
        assert!(sum.abs() < 1e-9 && tsum.abs() < 1e-6, "{sum} {tsum}");
        assert!(c.iter().map(|v| v * v).sum::<f64>() > 1.0, "the sine must survive");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// What is written with Rust's shortest round-trip formatting reads back exactly, in every layout.
    #[test]
    fn written_samples_read_back_exactly(
        rows in proptest::collection::vec(proptest::collection::vec(-1e6f64..1e6, 3), 1..40),
        layout in 0usize..3,
    ) {
        let (sep, header) = [(",", true), (" ", false), (";", true)][layout];
        let mut text = String::new();
        if header {
            text += &["a", "b", "c"].join(sep);
            text.push('\n');
        }
        for r in &rows {
            text += &r.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(sep);
            text.push('\n');
        }
        let p = scratch("prop.txt", &text);
        let e = load_experiment(&p, &opts("3,1", "2", fs(1.0))).unwrap();
        for (k, r) in rows.iter().enumerate() {
            prop_assert_eq!(e.experiment.u[(k, 0)], r[2]);
            prop_assert_eq!(e.experiment.u[(k, 1)], r[0]);
            prop_assert_eq!(e.experiment.y[(k, 0)], r[1]);
        }
        prop_assert_eq!(e.file.rows, rows.len());
    }

    /// Linear detrending is idempotent and leaves zero mean and zero correlation with time.
    #[test]
    fn linear_detrend_invariants(x in proptest::collection::vec(-1e3f64..1e3, 2..200)) {
        let n = x.len();
        let mut e = Experiment { u: Mat::zeros(n, 0), y: Mat::from_fn(n, 1, |k, _| x[k]), source: String::new() };
        detrend(&mut e, Detrend::Linear);
        let once = e.clone();
        detrend(&mut e, Detrend::Linear);
        let c = once.y.col_as_slice(0);
        let scale = x.iter().map(|v| v.abs()).fold(1.0, f64::max) * n as f64;
        prop_assert!(c.iter().sum::<f64>().abs() < 1e-10 * scale);
        prop_assert!(c.iter().enumerate().map(|(k, v)| k as f64 * v).sum::<f64>().abs() < 1e-10 * scale * n as f64);
        for (k, ck) in c.iter().enumerate() {
            prop_assert!((e.y[(k, 0)] - ck).abs() < 1e-9 * scale);
        }
    }
}
