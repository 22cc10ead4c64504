//! Output-error refinement (`subspace::refine`) of the MOESP model on the DaISy sets, with the
//! default options (50 iterations at most, outputs scaled, `D` estimated), from the same start as
//! the tests: order and horizon of `scripts/results/daisy_peers.md`, estimation part only.
//!
//! Run with `cargo bench -p subspace --bench refine`.

use std::path::Path;
use subspace::data::{ColumnSpec, Experiment, LoadOptions, SampleRange, TimeBase, load_experiment};
use subspace::identify::{Identification, Method, Order};
use subspace::refine::{RefineOptions, refine_output_error};

fn main() {
    divan::main();
}

/// (file, inputs, outputs, order, horizon, estimation range)
type Case = (&'static str, &'static [usize], &'static [usize], usize, usize, (usize, usize));

const DRYER: Case = ("dryer.dat", &[1], &[2], 4, 15, (1, 1000));
const CD_PLAYER_ARM: Case = ("CD_player_arm.dat", &[1, 2], &[3, 4], 8, 15, (1, 1024));
const GLASS_FURNACE: Case = ("glassfurnace.dat", &[2, 3, 4], &[5, 6, 7, 8, 9, 10], 5, 10, (1, 900));
const EVAPORATOR: Case = ("evaporator.dat", &[1, 2, 3], &[4, 5, 6], 4, 10, (1, 3300));

fn start(case: Case) -> (lti::StateSpace, Experiment) {
    let (file, inputs, outputs, order, horizon, (first, last)) = case;
    let path = format!("{}/../../data/daisy/{file}", env!("CARGO_MANIFEST_DIR"));
    let opts = LoadOptions {
        inputs: inputs.iter().map(|&i| ColumnSpec::Index(i)).collect(),
        outputs: outputs.iter().map(|&i| ColumnSpec::Index(i)).collect(),
        time: TimeBase::SampleRate(1.0),
        range: Some(SampleRange { first, last }),
    };
    let exp = load_experiment(Path::new(&path), &opts).expect("DaISy file").experiment;
    let id = Identification::builder()
        .method(Method::Moesp)
        .horizon(horizon)
        .order(Order::Fixed(order))
        .build()
        .expect("settings")
        .run(std::slice::from_ref(&exp), 1.0)
        .expect("identification");
    (id.system, exp)
}

fn bench_case(bencher: divan::Bencher, case: Case) {
    let (sys, exp) = start(case);
    let opts = RefineOptions::default();
    bencher.bench(|| refine_output_error(&sys, std::slice::from_ref(&exp), &opts).expect("refinement"));
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn dryer_n4(bencher: divan::Bencher) {
    bench_case(bencher, DRYER);
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn cd_player_arm_n8(bencher: divan::Bencher) {
    bench_case(bencher, CD_PLAYER_ARM);
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn glass_furnace_n5(bencher: divan::Bencher) {
    bench_case(bencher, GLASS_FURNACE);
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn evaporator_n4(bencher: divan::Bencher) {
    bench_case(bencher, EVAPORATOR);
}
