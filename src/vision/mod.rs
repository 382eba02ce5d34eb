//! The `vision` stage (see ARCHITECTURE.md).
