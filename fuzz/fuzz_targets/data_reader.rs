//! Fuzzes the data reader `subspace::data` (through a temporary file, as the CLI reads it): any
//! bytes, read with a few column and time-base choices, must give an experiment or an error, never
//! a panic; an experiment that loads has only finite samples and a positive sample time.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::io::Write;
use subspace::data::{ColumnSpec, LoadOptions, SampleRange, TimeBase, load_experiment, scan_samples};

fuzz_target!(|data: &[u8]| {
    // The first byte picks the options; the rest is the file.
    let Some((&choice, body)) = data.split_first() else {
        return;
    };
    let path = std::env::temp_dir().join(format!("hankel-fuzz-{}.csv", std::process::id()));
    {
        let mut f = std::fs::File::create(&path).expect("temporary file");
        f.write_all(body).expect("write temporary file");
    }
    let col = |k: u8| -> ColumnSpec {
        match k % 4 {
            0 => ColumnSpec::Index(1),
            1 => ColumnSpec::Index(2),
            2 => ColumnSpec::Name("u".into()),
            _ => ColumnSpec::Name("y".into()),
        }
    };
    let time = if choice & 0x10 == 0 {
        TimeBase::SampleRate(1000.0)
    } else {
        TimeBase::TimeColumn(if choice & 0x20 == 0 {
            ColumnSpec::Index(3)
        } else {
            ColumnSpec::Name("t".into())
        })
    };
    let range = (choice & 0x40 != 0).then_some(SampleRange { first: 2, last: 5 });
    let opts = LoadOptions { inputs: vec![col(choice)], outputs: vec![col(choice >> 2)], time, range };
    if let Ok(e) = load_experiment(&path, &opts) {
        assert!(e.dt.is_finite() && e.dt > 0.0, "dt = {}", e.dt);
        let x = &e.experiment;
        for j in 0..x.u.ncols() {
            for i in 0..x.u.nrows() {
                assert!(x.u[(i, j)].is_finite());
            }
        }
        for j in 0..x.y.ncols() {
            for i in 0..x.y.nrows() {
                assert!(x.y[(i, j)].is_finite());
            }
        }
    }
    // The streaming reader makes the same checks.
    let mut rows = 0usize;
    let _ = scan_samples(&path, &opts, |u, y| {
        assert!(u.iter().chain(y).all(|v| v.is_finite()));
        rows += 1;
    });
    let _ = std::fs::remove_file(&path);
});
