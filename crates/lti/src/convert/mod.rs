//! Conversions between continuous and discrete time: c2d (ZOH, Tustin with prewarp) and d2c (ZOH through the matrix logarithm, Tustin).
