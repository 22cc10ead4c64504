//! Matrix functions: exponential (Padé with scaling and squaring), logarithm (inverse scaling and squaring), square root.
