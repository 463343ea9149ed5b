//! Artificial families Ω_h of a base image (paper §3.3, eq. 2).
