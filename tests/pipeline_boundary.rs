//! The boundary that keeps the results honest, checked on the source: the pipeline's modules
//! (`control`, `vision`, `calib`, `grasp`) name none of `world`, `render`, `trial` (nor the
//! modules downstream of the truth: `metrics`, `sweep`, `report`). They reach the cell through
//! `crate::port` and get frames through their own camera traits.

use std::path::{Path, PathBuf};

/// The modules the pipeline must not name.
const FORBIDDEN: [&str; 6] = ["world", "render", "trial", "metrics", "sweep", "report"];
/// The pipeline's modules.
const PIPELINE: [&str; 4] = ["control", "vision", "calib", "grasp"];

/// Every place in `source` (one file of module folder `module`, `depth` folders below `src/`)
/// that names a forbidden module: `crate::world`, `celltwin::world`, `use crate::{.., world, ..}`,
/// or `super::…::world` climbing to the crate root. Comments are skipped.
fn violations(source: &str, depth: usize) -> Vec<String> {
    let mut found = Vec::new();
    for (n, line) in source.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        let mut roots = vec!["crate::".to_string(), "celltwin::".to_string()];
        roots.push("super::".repeat(depth));
        for root in &roots {
            let mut rest = code;
            while let Some(i) = rest.find(root.as_str()) {
                let after = &rest[i + root.len()..];
                let named: Vec<&str> = if let Some(group) = after.strip_prefix('{') {
                    group.split('}').next().unwrap_or("").split(',').map(|s| s.trim().split("::").next().unwrap_or("")).collect()
                } else {
                    vec![after.split(|c: char| !c.is_alphanumeric() && c != '_').next().unwrap_or("")]
                };
                for m in named {
                    if FORBIDDEN.contains(&m) {
                        found.push(format!("line {}: `{}`", n + 1, line.trim()));
                    }
                }
                rest = after;
            }
        }
    }
    found
}

/// The `.rs` files under `dir` (`depth` folders below `src/`) with how many `super::` climb from
/// each to the crate root: `src/control/mod.rs` once, `src/control/cycle.rs` twice.
fn sources(dir: &Path, depth: usize, out: &mut Vec<(PathBuf, usize)>) {
    for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, depth + 1, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let own_folder = path.file_name().is_some_and(|f| f == "mod.rs");
            out.push((path, if own_folder { depth } else { depth + 1 }));
        }
    }
}

#[test]
fn the_pipeline_modules_name_neither_world_nor_render_nor_trial() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut problems = Vec::new();
    let mut files = 0;
    for module in PIPELINE {
        let mut list = Vec::new();
        // Files in src/MODULE/ are one folder below src/ (mod.rs climbs once to the root, a
        // sibling file twice); a single-file module src/MODULE.rs climbs once.
        let folder = src.join(module);
        if folder.is_dir() {
            sources(&folder, 1, &mut list);
        } else {
            list.push((src.join(format!("{module}.rs")), 1));
        }
        for (path, depth) in list {
            files += 1;
            let text = std::fs::read_to_string(&path).unwrap();
            for v in violations(&text, depth) {
                problems.push(format!("{}: {v}", path.display()));
            }
        }
    }
    assert!(files >= 20, "only {files} pipeline source files found under {}", src.display());
    assert!(problems.is_empty(), "the pipeline names modules on the truth's side of the boundary:\n{}", problems.join("\n"));
}

#[test]
fn the_scan_finds_every_way_of_naming_a_forbidden_module() {
    let bad = [
        ("use crate::world::World;", 1),
        ("use crate::{port::CellIo, render::Camera};", 1),
        ("let t = celltwin::trial::Twin::new;", 1),
        ("use super::super::world::Truth;", 2),
        ("use super::render;", 1),
    ];
    for (line, depth) in bad {
        assert_eq!(violations(line, depth).len(), 1, "{line} (depth {depth}) was not caught");
    }
    let fine = [
        ("use crate::port::{CameraId, CellIo};", 1),
        ("use super::world_model::Arm;", 1),
        ("// use crate::world::World;", 1),
        ("use super::guidance::wrap_deg;", 2),
        ("let worldly = crate::vision::analyze;", 1),
    ];
    for (line, depth) in fine {
        assert!(violations(line, depth).is_empty(), "{line} (depth {depth}) was flagged");
    }
}
