//! The `hankel` binary run on small inputs, one test binary: each module is a file of `tests/`
//! (one link of the crate and its dependencies instead of one per file).

#[path = "../cli_smoke.rs"]
mod cli_smoke;
#[path = "../generate.rs"]
mod generate;
