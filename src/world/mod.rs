//! The `world` stage (see ARCHITECTURE.md).
