//! Real Schur decomposition A = Q T Qᵀ (Francis double-shift QR on a Hessenberg matrix).
