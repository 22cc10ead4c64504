//! 100 s of the hmf-2011 flapper at 10 kHz (the speed target: ≥ 1000× real time, i.e. ≤ 0.1 s),
//! into an in-memory log (`simulate`: 16 columns, 128 MB of fresh memory) and streamed to a sink
//! (`simulate_to`: the rows in reused blocks, as `hankel simulate` writes its CSV).

use flapper::{ExcitationKind, Preset, RowSink, SimulationConfig, simulate, simulate_to};

fn main() {
    divan::main();
}

fn hmf_2011_noise_100s() -> (Preset, SimulationConfig) {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let mut cfg = SimulationConfig::for_kind(&preset, ExcitationKind::Noise);
    cfg.duration_s = 100.0;
    cfg.fs_hz = 10_000.0;
    (preset, cfg)
}

#[divan::bench(sample_count = 5)]
fn hmf_2011_noise_100s_at_10khz(bencher: divan::Bencher) {
    let (preset, cfg) = hmf_2011_noise_100s();
    bencher.bench_local(|| simulate(&preset, &cfg, &mut |_| {}).unwrap());
}

/// A sink that looks at every block of rows and keeps nothing.
struct Discard;

impl RowSink for Discard {
    fn write_rows(&mut self, _first: usize, columns: &[&[f64]]) -> std::io::Result<()> {
        divan::black_box(columns);
        Ok(())
    }
}

#[divan::bench(sample_count = 5)]
fn hmf_2011_noise_100s_at_10khz_streamed(bencher: divan::Bencher) {
    let (preset, cfg) = hmf_2011_noise_100s();
    bencher.bench_local(|| simulate_to(&preset, &cfg, &mut Discard, &mut |_| {}).unwrap());
}

#[divan::bench(sample_count = 5)]
fn linear_noise_100s_at_10khz(bencher: divan::Bencher) {
    let preset = Preset::builtin("linear").unwrap();
    let mut cfg = SimulationConfig::for_kind(&preset, ExcitationKind::Noise);
    cfg.duration_s = 100.0;
    bencher.bench_local(|| simulate(&preset, &cfg, &mut |_| {}).unwrap());
}

/// The host's state, to read the times above by: 10⁷ dependent floating-point multiplies (a
/// multiply's latency, 4 cycles, each). On the 2-core VM of the README's figures, 8.7 ms
/// (0.87 ns a multiply) was a quiet host and 9.1–12 ms a slow one, where the two threads of a
/// run also slow each other down.
#[divan::bench(sample_count = 5)]
fn host_probe_dependent_multiplies() -> f64 {
    let a = divan::black_box(1.0f64);
    let mut f = divan::black_box(1.0f64);
    for _ in 0..10_000_000 / 4 {
        f *= a;
        f *= a;
        f *= a;
        f *= a;
    }
    f
}
