//! Prints Table I's derived values recomputed and the paper's errata.
fn main() {
    let p = fwmav::PhysicalParams::hmf_2011();
    for d in fwmav::theory::derived_values(&p) {
        println!(
            "{:<28} {:<5} recomputed {:.6e} {:<6} Table I {:.6e} ({:+.2} %)",
            d.name,
            d.symbol,
            d.recomputed,
            d.unit,
            d.table_value,
            100.0 * d.relative_difference
        );
    }
    println!();
    for e in fwmav::theory::errata() {
        println!(
            "[{}]\n  printed:    {}\n  recomputed: {}\n  note:       {}",
            e.location, e.printed, e.recomputed, e.note
        );
    }
}
