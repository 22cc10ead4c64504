//! Validation of a model against data: simulation and one-step prediction fit, residual tests.
