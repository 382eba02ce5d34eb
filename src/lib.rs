//! celltwin: a digital twin of vision-guided pick cells on phone-assembly lines.
//!
//! The modules follow the data flow (see ARCHITECTURE.md):
//! `scenario` → `world` → `render` → `vision` / `calib` / `grasp` → (control, trial, metrics)
//! → `sweep` (many trials) → `report`. `port` holds the commands and observations that `world`
//! and `control` exchange, so that the pipeline never names `world`; `lens` the lens distortion
//! model that the renderer (the truth) and `calib` (the estimate) share, like `geom`'s shapes.

pub mod calib;
pub mod control;
pub mod fit;
pub mod geom;
pub mod grasp;
pub mod lens;
pub mod metrics;
pub mod port;
pub mod render;
pub mod report;
pub mod scenario;
pub mod sweep;
pub mod trial;
pub mod vision;
pub mod world;
