//! The `render` stage (see ARCHITECTURE.md).
