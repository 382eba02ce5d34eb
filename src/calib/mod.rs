//! The `calib` stage (see ARCHITECTURE.md).
