//! Model reduction: Hankel singular values, balanced truncation (square root and balancing-free square root), singular perturbation, the stable/unstable split.
