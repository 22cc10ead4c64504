//! The end-to-end tests, one test binary: each module is a file of `tests/` (the `hankel` binary
//! run on real inputs, and the library against outside references). One binary instead of one per
//! file links the workspace's crates once instead of fourteen times, which was about a third of a
//! cold `cargo test --workspace --release`.

#[path = "../cli_basics.rs"]
mod cli_basics;
#[path = "../common/mod.rs"]
mod common;
#[path = "../first_try.rs"]
mod first_try;
#[path = "../first_try_simulate.rs"]
mod first_try_simulate;
#[path = "../flapper_identification.rs"]
mod flapper_identification;
#[path = "../frf.rs"]
mod frf;
#[path = "../hardening.rs"]
mod hardening;
#[path = "../identify_refine.rs"]
mod identify_refine;
#[path = "../reproduce.rs"]
mod reproduce;
#[path = "../reproduce_figures.rs"]
mod reproduce_figures;
#[path = "../reproduce_numbers.rs"]
mod reproduce_numbers;
#[path = "../reproduce_recipe.rs"]
mod reproduce_recipe;
#[path = "../slicot_noisy.rs"]
mod slicot_noisy;
#[path = "../uncertainty.rs"]
mod uncertainty;
