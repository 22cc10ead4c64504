//! 100 s of the hmf-2011 flapper at 10 kHz (the speed target: ≥ 1000× real time, i.e. ≤ 0.1 s).

use flapper::{ExcitationKind, Preset, SimulationConfig, simulate};

fn main() {
    divan::main();
}

#[divan::bench(sample_count = 5)]
fn hmf_2011_noise_100s_at_10khz(bencher: divan::Bencher) {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let mut cfg = SimulationConfig::for_kind(&preset, ExcitationKind::Noise);
    cfg.duration_s = 100.0;
    cfg.fs_hz = 10_000.0;
    bencher.bench_local(|| simulate(&preset, &cfg, &mut |_| {}).unwrap());
}

#[divan::bench(sample_count = 5)]
fn linear_noise_100s_at_10khz(bencher: divan::Bencher) {
    let preset = Preset::builtin("linear").unwrap();
    let mut cfg = SimulationConfig::for_kind(&preset, ExcitationKind::Noise);
    cfg.duration_s = 100.0;
    bencher.bench_local(|| simulate(&preset, &cfg, &mut |_| {}).unwrap());
}
