//! The HTML report of a sweep directory (placeholder until written).
