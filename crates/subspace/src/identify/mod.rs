//! Subspace identification (MOESP, N4SID, CVA).
