//! The `grasp` stage (see ARCHITECTURE.md).
