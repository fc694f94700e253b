//! Synthetic grid scenarios exactly as the reference generator (hhp-reference.md section 9).
