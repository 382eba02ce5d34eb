//! celltwin: a digital twin of vision-guided pick cells on phone-assembly lines.
//!
//! The modules follow the data flow (see ARCHITECTURE.md):
//! `scenario` → `world` → `render` → `vision` / `calib` / `grasp` → (control, trial, metrics).

pub mod calib;
pub mod geom;
pub mod grasp;
pub mod render;
pub mod scenario;
pub mod vision;
pub mod world;
