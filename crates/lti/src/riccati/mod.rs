//! The discrete algebraic Riccati equation and the steady-state Kalman gain.
