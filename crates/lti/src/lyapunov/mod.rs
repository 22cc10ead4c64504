//! Lyapunov and Stein equations: continuous A X + X Aᵀ + Q = 0 and discrete A X Aᵀ − X + Q = 0; controllability and observability Gramians.
