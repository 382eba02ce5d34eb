//! The `scenario` stage (see ARCHITECTURE.md).
