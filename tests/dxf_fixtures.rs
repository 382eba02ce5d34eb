//! The fixture drawings of `tests/fixtures/dxf/`, written by an independent DXF implementation
//! (ezdxf, from `generate.py` beside them): every one gives the frame model of its TOML twin
//! within 1 µm, the drawings hold every entity type, version family and format they claim, and
//! the drawing with a title block around the part needs its layer filter.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use celltwin::geom::{P2, Shape};
use celltwin::scenario::dxf::{DxfOptions, load};
use celltwin::scenario::{FrameModel, InputError};
use serde::Deserialize;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dxf")
}

#[derive(Deserialize)]
struct Manifest {
    fixture: Vec<Fixture>,
}

#[derive(Deserialize)]
struct Fixture {
    subject: String,
    twin: String,
    covers: String,
}

fn manifest() -> Manifest {
    toml::from_str(&std::fs::read_to_string(dir().join("fixtures.toml")).unwrap()).unwrap()
}

/// Points along a shape's boundary: the vertices of a fine polygon and its edge midpoints.
fn boundary_samples(s: &Shape) -> Vec<P2> {
    let p = s.to_polygon(1e-9);
    p.edges().flat_map(|(a, b)| [a, P2::from((a.coords + b.coords) / 2.0)]).collect()
}

/// The largest distance from either boundary to the other, m.
fn deviation(a: &Shape, b: &Shape) -> f64 {
    let one_way = |from: &Shape, to: &Shape| boundary_samples(from).into_iter().map(|p| to.signed_distance(p).abs()).fold(0.0, f64::max);
    one_way(a, b).max(one_way(b, a))
}

/// Compare a model with its twin: the same sizes and holes, each boundary within `tol` m.
/// Returns the largest deviation, or what differs.
fn compare(model: &FrameModel, twin: &FrameModel, tol: f64) -> Result<f64, String> {
    if model.holes.len() != twin.holes.len() {
        return Err(format!("{} holes, the twin has {}", model.holes.len(), twin.holes.len()));
    }
    if (model.thickness_m - twin.thickness_m).abs() > 1e-12 || (model.density_kg_m3 - twin.density_kg_m3).abs() > 1e-9 || (model.min_web_m - twin.min_web_m).abs() > 1e-12 {
        return Err("thickness, density or minimum web differ".into());
    }
    let mut worst = deviation(&model.outline, &twin.outline);
    if worst > tol {
        return Err(format!("the outline is {:.3} µm off", worst * 1e6));
    }
    for (i, (a, b)) in model.holes.iter().zip(&twin.holes).enumerate() {
        let d = deviation(a, b);
        if d > tol {
            return Err(format!("holes[{i}] is {:.3} µm off (centre {:?} vs the twin's {:?})", d * 1e6, a.center(), b.center()));
        }
        worst = worst.max(d);
    }
    Ok(worst)
}

#[test]
fn every_fixture_drawing_gives_its_twin_within_a_micrometre() {
    let mut failures = Vec::new();
    for f in manifest().fixture {
        let model = FrameModel::load(&dir().join(&f.subject)).unwrap_or_else(|e| panic!("{}: {e}", f.subject));
        let twin = FrameModel::load(&dir().join(&f.twin)).unwrap_or_else(|e| panic!("{}: {e}", f.twin));
        // 1 µm: the reader's chord error; the twins' own polygons are within 0.05 µm of the curve.
        match compare(&model, &twin, 1e-6 + 1e-12) {
            Ok(worst) => eprintln!("{:<22} {:>3} holes, largest deviation {:.3} µm  ({})", f.subject, model.holes.len(), worst * 1e6, f.covers),
            Err(e) => failures.push(format!("{}: {e}", f.subject)),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_comparison_notices_a_hole_moved_by_two_micrometres() {
    let twin = FrameModel::load(&dir().join("standard-r12.twin.toml")).unwrap();
    let model = FrameModel::load(&dir().join("version-r12.dxf")).unwrap();
    assert!(compare(&model, &twin, 1e-6 + 1e-12).is_ok());
    let mut moved = model.clone();
    if let Shape::Circle { center, .. } = &mut moved.holes[1] {
        center.x += 2e-6;
    }
    let e = compare(&moved, &twin, 1e-6 + 1e-12).unwrap_err();
    assert!(e.contains("holes[1]"), "{e}");
}

#[test]
fn the_fixtures_hold_every_entity_type_version_family_and_format() {
    let mut entities = BTreeSet::new();
    let mut versions = BTreeSet::new();
    let mut binary = 0;
    let mut inches = 0;
    for f in manifest().fixture {
        let path = dir().join(&f.subject);
        let drawing_path = if f.subject.ends_with(".toml") { dir().join("titleblock.dxf") } else { path };
        let bytes = std::fs::read(&drawing_path).unwrap();
        binary += usize::from(bytes.starts_with(b"AutoCAD Binary DXF"));
        let d = dxf::Drawing::load(&mut &bytes[..]).unwrap();
        versions.insert(format!("{:?}", d.header.version));
        inches += usize::from(d.header.default_drawing_units == dxf::enums::Units::Inches);
        for e in d.entities().chain(d.blocks().flat_map(|b| b.entities.iter())) {
            let name = format!("{:?}", e.specific);
            entities.insert(name.split('(').next().unwrap().to_string());
        }
    }
    for want in ["Line", "Arc", "Circle", "Ellipse", "Spline", "LwPolyline", "Polyline", "Insert", "Text", "MText", "RotatedDimension", "RadialDimension", "DiameterDimension", "XLine"] {
        assert!(entities.contains(want), "no {want} in the fixtures: {entities:?}");
    }
    for want in ["R12", "R2000", "R2004", "R2007", "R2010", "R2013", "R2018"] {
        assert!(versions.contains(want), "no {want} drawing: {versions:?}");
    }
    assert!(binary >= 2, "binary drawings: {binary}");
    assert!(inches >= 1, "a drawing in inches");
    let text = std::fs::read_to_string(dir().join("titleblock.dxf")).unwrap();
    assert!(text.contains("\nHATCH\r\n") || text.contains("\nHATCH\n"), "the title block drawing has a hatch");
}

fn titleblock(layers: &[&str]) -> Result<FrameModel, InputError> {
    load(&dir().join("titleblock.dxf"), &DxfOptions { layers: layers.iter().map(|l| l.to_string()).collect(), ..DxfOptions::default() })
}

#[test]
fn the_title_block_drawing_reads_with_its_layer_filter_only() {
    let e = titleblock(&[]).unwrap_err().to_string();
    assert!(e.contains("layers") && e.contains("PART") && e.contains("TITLE") && e.contains("--layer"), "{e}");
    let twin = FrameModel::load(&dir().join("standard.twin.toml")).unwrap();
    let part = titleblock(&["part"]).unwrap();
    assert!(compare(&part, &twin, 1e-6 + 1e-12).is_ok(), "layer names compare without case");
    let e = titleblock(&["PARTS"]).unwrap_err().to_string();
    assert!(e.contains("no layer `PARTS`") && e.contains("CENTER, DEFPOINTS, DIM, HATCH, PART, TITLE"), "{e}");
    // With the construction layer too, its circle crosses the part's holes.
    let e = titleblock(&["PART", "CENTER"]).unwrap_err().to_string();
    assert!(e.contains("entities["), "{e}");
}

fn celltwin(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_celltwin")).args(args).output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr))
}

#[test]
fn check_takes_a_layer_filter_for_a_drawing() {
    let drawing = dir().join("titleblock.dxf");
    let drawing = drawing.to_str().unwrap();
    let (code, out) = celltwin(&["check", drawing, "--layer", "PART"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("7 holes"), "{out}");
    let (code, out) = celltwin(&["check", drawing]);
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("titleblock.dxf") && !out.contains("panicked"), "{out}");
    let reference = dir().join("titleblock-part.toml");
    let (code, out) = celltwin(&["check", reference.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}");
    let (code, out) = celltwin(&["check", reference.to_str().unwrap(), "--layer", "PART"]);
    assert_eq!(code, Some(2), "a frame-model file names its layers itself: {out}");
}
