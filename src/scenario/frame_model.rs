//! The frame-model file: a phone mid-frame's outline and holes, as an engineer writes it for a
//! new model (see docs/frame-model.md).
//!
//! The file is in millimetres and degrees; [`FrameModel`] holds metres and radians.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::error::{InputError, SourceText, read_text};
use crate::geom::{P2, Polygon, Shape, boundary_gap};

/// Default density: aluminium 6061, kg/m³.
pub const DEFAULT_DENSITY_KG_M3: f64 = 2700.0;
/// Default minimum web of material between a hole and the edge or another hole, mm.
pub const DEFAULT_MIN_WEB_MM: f64 = 0.3;
/// At most this many holes in one frame model.
pub const MAX_HOLES: usize = 500;
/// At most this many vertices in one polygon.
pub const MAX_POLYGON_VERTICES: usize = 5000;
/// Tessellation tolerance (chord error) used to check webs, metres.
const CHECK_SAGITTA_M: f64 = 1e-6;
/// A frame's length and width (its outline's extents) lie in this range, mm: no phone's
/// mid-frame (nor a tablet's) lies outside it.
pub const OUTLINE_RANGE_MM: [f64; 2] = [10.0, 400.0];
/// A frame's (or a belt part's) thickness lies in this range, mm: phone frames are a few mm,
/// seed 001's blocks on the UR5 cell's belt 30 mm.
pub const THICKNESS_RANGE_MM: [f64; 2] = [0.1, 50.0];
/// A frame's density lies in this range, kg/m³ (plastics to tungsten).
pub const DENSITY_RANGE_KG_M3: [f64; 2] = [100.0, 25_000.0];
/// The least web a model may ask for lies in this range, mm.
pub const MIN_WEB_RANGE_MM: [f64; 2] = [0.0, 10.0];
/// The narrowest hole a machine shop makes, mm: a 0.1 mm drill (a circle's diameter, a slot's
/// width, a rectangle's or polygon's least width).
pub const MIN_HOLE_MM: f64 = 0.1;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFrameModel {
    name: String,
    thickness_mm: f64,
    density_kg_m3: Option<f64>,
    min_web_mm: Option<f64>,
    outline: RawOutline,
    #[serde(default)]
    holes: Vec<RawHole>,
}

/// A frame-model file whose geometry is a DXF drawing: `drawing` (relative to the file) and the
/// `layers` that are the part (default: all), with what a drawing does not say.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDrawingModel {
    name: String,
    thickness_mm: f64,
    density_kg_m3: Option<f64>,
    min_web_mm: Option<f64>,
    drawing: String,
    #[serde(default)]
    layers: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawOutline {
    RoundedRect { length_mm: f64, width_mm: f64, corner_radius_mm: Option<f64> },
    Polygon { points_mm: Vec<[f64; 2]> },
}

#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawHole {
    Circle { center_mm: [f64; 2], radius_mm: f64 },
    Slot { center_mm: [f64; 2], length_mm: f64, width_mm: f64, angle_deg: Option<f64> },
    Rect { center_mm: [f64; 2], size_mm: [f64; 2], angle_deg: Option<f64>, corner_radius_mm: Option<f64> },
    Polygon { points_mm: Vec<[f64; 2]> },
}

/// A validated phone mid-frame model, in metres, frame-local: origin at the outline's centre,
/// x along the length, z up from the bottom face.
#[derive(Debug, Clone)]
pub struct FrameModel {
    /// The model's name.
    pub name: String,
    /// The file it was read from.
    pub source: PathBuf,
    /// Plate thickness, m.
    pub thickness_m: f64,
    /// Density, kg/m³.
    pub density_kg_m3: f64,
    /// Minimum web the file was checked against, m.
    pub min_web_m: f64,
    /// The outer boundary.
    pub outline: Shape,
    /// The through-holes.
    pub holes: Vec<Shape>,
}

impl FrameModel {
    /// Read and validate a frame-model file: TOML, or a DXF drawing (by its extension, with
    /// the default [`DxfOptions`](super::dxf::DxfOptions)).
    pub fn load(path: &Path) -> Result<FrameModel, InputError> {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("dxf")) {
            return super::dxf::load(path, &super::dxf::DxfOptions::default());
        }
        let text = read_text(path)?;
        Self::parse(path, &text)
    }

    /// Parse and validate frame-model text; `path` names it in errors (and locates the drawing
    /// of a model with a `drawing` key).
    pub fn parse(path: &Path, text: &str) -> Result<FrameModel, InputError> {
        let src = SourceText { path, text };
        if toml::from_str::<toml::Table>(text).is_ok_and(|t| t.contains_key("drawing")) {
            return from_drawing(&src, src.parse()?);
        }
        let raw: RawFrameModel = src.parse()?;
        build(&src, raw)
    }

    /// Area of material (outline minus holes), m².
    pub fn material_area_m2(&self) -> f64 {
        self.outline.area() - self.holes.iter().map(Shape::area).sum::<f64>()
    }

    /// Mass, kg.
    pub fn mass_kg(&self) -> f64 {
        self.material_area_m2() * self.thickness_m * self.density_kg_m3
    }

    /// Whether a frame-local point (m) lies on material: inside the outline and in no hole.
    pub fn is_material(&self, p: P2) -> bool {
        self.outline.contains(p) && !self.holes.iter().any(|h| h.contains(p))
    }

    /// Outline perimeter, m (of a fine tessellation).
    pub fn perimeter_m(&self) -> f64 {
        self.outline.to_polygon(1e-7).edges().map(|(a, b)| (b - a).norm()).sum()
    }
}

fn mm(v: f64) -> f64 {
    v * 1e-3
}

fn point_mm(p: [f64; 2]) -> P2 {
    P2::new(mm(p[0]), mm(p[1]))
}

fn positive(src: &SourceText, field: &str, value: f64) -> Result<(), InputError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(src.invalid(field, format!("{value} is not a positive size"), "a finite number > 0"))
    }
}

fn in_range(src: &SourceText, field: &str, value: f64, [lo, hi]: [f64; 2], what: &str) -> Result<(), InputError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(src.invalid(field, format!("{value} is not a plausible {what}"), format!("a number from {lo} to {hi}")))
    }
}

/// The outline's length and width (its bounding box, the longer side first), mm.
pub(super) fn outline_extent_mm(outline: &Shape) -> [f64; 2] {
    let (lo, hi) = outline.bounding_box();
    let (a, b) = ((hi.x - lo.x) * 1e3, (hi.y - lo.y) * 1e3);
    [a.max(b), a.min(b)]
}

/// What is wrong with an outline of `extent_mm` (length, width), and what is expected.
pub(super) fn outline_problem(extent_mm: [f64; 2]) -> Option<(String, String)> {
    let [lo, hi] = OUTLINE_RANGE_MM;
    let bad = extent_mm.iter().any(|v| !v.is_finite() || *v < lo || *v > hi);
    bad.then(|| (format!("the outline is {} × {} mm, beyond any phone frame", extent_mm[0], extent_mm[1]), format!("a length and width from {lo} to {hi} mm")))
}

/// The least width of a hole, mm: a circle's diameter, a slot's width, a rectangle's shorter
/// side, a polygon's least extent across (over directions 1° apart).
pub(super) fn least_width_mm(hole: &Shape) -> f64 {
    1e3 * match hole {
        Shape::Circle { radius, .. } => 2.0 * radius,
        Shape::Slot { width, .. } => *width,
        Shape::Rect { size, .. } => size[0].min(size[1]),
        Shape::Polygon(p) => (0..180)
            .map(|k| {
                let (s, c) = (k as f64).to_radians().sin_cos();
                let (lo, hi) = p.points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| (lo.min(c * q.x + s * q.y), hi.max(c * q.x + s * q.y)));
                hi - lo
            })
            .fold(f64::INFINITY, f64::min),
    }
}

/// What is wrong with a hole too narrow to machine, and what is expected.
pub(super) fn hole_problem(hole: &Shape) -> Option<(String, String)> {
    let w = least_width_mm(hole);
    (!(w >= MIN_HOLE_MM)).then(|| (format!("the hole is {w} mm across at its narrowest, below what can be machined"), format!("a hole at least {MIN_HOLE_MM} mm across (a radius of at least {} mm)", MIN_HOLE_MM / 2.0)))
}

fn non_negative(src: &SourceText, field: &str, value: f64) -> Result<(), InputError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(src.invalid(field, format!("{value} is negative or not finite"), "a finite number >= 0"))
    }
}

fn finite_points(src: &SourceText, field: &str, pts: &[[f64; 2]]) -> Result<(), InputError> {
    if pts.iter().flatten().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(src.invalid(field, "a coordinate is not finite", "finite numbers"))
    }
}

fn polygon(src: &SourceText, field: &str, pts: &[[f64; 2]]) -> Result<Shape, InputError> {
    finite_points(src, field, pts)?;
    if pts.len() < 3 || pts.len() > MAX_POLYGON_VERTICES {
        return Err(src.invalid(
            field,
            format!("{} vertices", pts.len()),
            format!("between 3 and {MAX_POLYGON_VERTICES} vertices"),
        ));
    }
    let poly = Polygon::new(pts.iter().copied().map(point_mm).collect());
    if let Some((i, j)) = poly.self_intersection() {
        return Err(src.invalid(
            field,
            format!("edges {i} and {j} cross: the polygon intersects itself"),
            "a simple polygon (no crossing edges)",
        ));
    }
    if poly.area().abs() < 1e-12 {
        return Err(src.invalid(field, "the polygon has no area", "a polygon enclosing an area"));
    }
    Ok(Shape::Polygon(poly.counter_clockwise()))
}

fn angle(deg: Option<f64>) -> f64 {
    deg.unwrap_or(0.0).to_radians()
}

/// A model whose geometry is the drawing it names, read with its layers and sizes.
fn from_drawing(src: &SourceText, raw: RawDrawingModel) -> Result<FrameModel, InputError> {
    if raw.name.trim().is_empty() {
        return Err(src.invalid("name", "the name is empty", "a non-empty model name"));
    }
    positive(src, "thickness_mm", raw.thickness_mm)?;
    let density_kg_m3 = raw.density_kg_m3.unwrap_or(DEFAULT_DENSITY_KG_M3);
    positive(src, "density_kg_m3", density_kg_m3)?;
    let min_web_mm = raw.min_web_mm.unwrap_or(DEFAULT_MIN_WEB_MM);
    non_negative(src, "min_web_mm", min_web_mm)?;
    if raw.layers.iter().any(|l| l.trim().is_empty()) {
        return Err(src.invalid("layers", "a layer name is empty", "the names of the drawing's layers that are the part"));
    }
    let drawing = src.path.parent().unwrap_or(Path::new("")).join(&raw.drawing);
    let options = super::dxf::DxfOptions { thickness_mm: raw.thickness_mm, density_kg_m3, min_web_mm, layers: raw.layers };
    let model = super::dxf::load(&drawing, &options).map_err(|e| match e {
        InputError::Io { path, error } => src.invalid("drawing", format!("cannot read {}: {error}", path.display()), "a DXF drawing, its path relative to this file"),
        other => other,
    })?;
    Ok(FrameModel { name: raw.name, source: src.path.to_path_buf(), ..model })
}

fn build(src: &SourceText, raw: RawFrameModel) -> Result<FrameModel, InputError> {
    if raw.name.trim().is_empty() {
        return Err(src.invalid("name", "the name is empty", "a non-empty model name"));
    }
    in_range(src, "thickness_mm", raw.thickness_mm, THICKNESS_RANGE_MM, "frame thickness")?;
    let density = raw.density_kg_m3.unwrap_or(DEFAULT_DENSITY_KG_M3);
    in_range(src, "density_kg_m3", density, DENSITY_RANGE_KG_M3, "density")?;
    let min_web_mm = raw.min_web_mm.unwrap_or(DEFAULT_MIN_WEB_MM);
    in_range(src, "min_web_mm", min_web_mm, MIN_WEB_RANGE_MM, "minimum web")?;

    let outline = match &raw.outline {
        RawOutline::RoundedRect { length_mm, width_mm, corner_radius_mm } => {
            in_range(src, "outline.length_mm", *length_mm, OUTLINE_RANGE_MM, "frame length, mm")?;
            in_range(src, "outline.width_mm", *width_mm, OUTLINE_RANGE_MM, "frame width, mm")?;
            let r = corner_radius_mm.unwrap_or(0.0);
            non_negative(src, "outline.corner_radius_mm", r)?;
            if 2.0 * r > length_mm.min(*width_mm) {
                return Err(src.invalid(
                    "outline.corner_radius_mm",
                    format!("{r} mm is more than half the width"),
                    format!("at most {} mm", length_mm.min(*width_mm) / 2.0),
                ));
            }
            Shape::Rect { center: P2::origin(), size: [mm(*length_mm), mm(*width_mm)], angle: 0.0, corner_radius: mm(r) }
        }
        RawOutline::Polygon { points_mm } => {
            finite_points(src, "outline.points_mm", points_mm)?;
            // Sizes first: a polygon of astronomic coordinates is refused before it is examined.
            let extent = [0, 1].map(|k| points_mm.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) - points_mm.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min));
            if let Some((problem, expected)) = outline_problem([extent[0].max(extent[1]), extent[0].min(extent[1])]) {
                return Err(src.invalid("outline.points_mm", problem, expected));
            }
            polygon(src, "outline.points_mm", points_mm)?
        }
    };

    if raw.holes.len() > MAX_HOLES {
        return Err(src.invalid("holes", format!("{} holes", raw.holes.len()), format!("at most {MAX_HOLES} holes")));
    }
    let mut holes = Vec::with_capacity(raw.holes.len());
    for (i, hole) in raw.holes.iter().enumerate() {
        let f = |name: &str| format!("holes[{i}].{name}");
        let shape = match hole {
            RawHole::Circle { center_mm, radius_mm } => {
                finite_points(src, &f("center_mm"), &[*center_mm])?;
                positive(src, &f("radius_mm"), *radius_mm)?;
                Shape::Circle { center: point_mm(*center_mm), radius: mm(*radius_mm) }
            }
            RawHole::Slot { center_mm, length_mm, width_mm, angle_deg } => {
                finite_points(src, &f("center_mm"), &[*center_mm])?;
                positive(src, &f("length_mm"), *length_mm)?;
                positive(src, &f("width_mm"), *width_mm)?;
                if width_mm > length_mm {
                    return Err(src.invalid(
                        f("width_mm"),
                        format!("width {width_mm} mm exceeds the slot's length {length_mm} mm"),
                        "width_mm <= length_mm (length is end to end)",
                    ));
                }
                Shape::Slot { center: point_mm(*center_mm), length: mm(*length_mm), width: mm(*width_mm), angle: angle(*angle_deg) }
            }
            RawHole::Rect { center_mm, size_mm, angle_deg, corner_radius_mm } => {
                finite_points(src, &f("center_mm"), &[*center_mm])?;
                positive(src, &f("size_mm"), size_mm[0])?;
                positive(src, &f("size_mm"), size_mm[1])?;
                let r = corner_radius_mm.unwrap_or(0.0);
                non_negative(src, &f("corner_radius_mm"), r)?;
                if 2.0 * r > size_mm[0].min(size_mm[1]) {
                    return Err(src.invalid(f("corner_radius_mm"), format!("{r} mm is more than half the rectangle's width"), format!("at most {} mm", size_mm[0].min(size_mm[1]) / 2.0)));
                }
                Shape::Rect { center: point_mm(*center_mm), size: [mm(size_mm[0]), mm(size_mm[1])], angle: angle(*angle_deg), corner_radius: mm(r) }
            }
            RawHole::Polygon { points_mm } => polygon(src, &f("points_mm"), points_mm)?,
        };
        if let Some((problem, expected)) = hole_problem(&shape) {
            let field = match hole {
                RawHole::Circle { .. } => "radius_mm",
                RawHole::Slot { .. } => "width_mm",
                RawHole::Rect { .. } => "size_mm",
                RawHole::Polygon { .. } => "points_mm",
            };
            return Err(src.invalid(f(field), problem, expected));
        }
        holes.push(shape);
    }
    check_webs(src, &outline, &holes, mm(min_web_mm))?;

    Ok(FrameModel {
        name: raw.name,
        source: src.path.to_path_buf(),
        thickness_m: mm(raw.thickness_mm),
        density_kg_m3: density,
        min_web_m: mm(min_web_mm),
        outline,
        holes,
    })
}

/// Every hole lies inside the outline with at least `min_web` of material to the edge and to
/// every other hole.
pub(super) fn check_webs(src: &SourceText, outline: &Shape, holes: &[Shape], min_web: f64) -> Result<(), InputError> {
    let outline_poly = outline.to_polygon(CHECK_SAGITTA_M);
    let polys: Vec<Polygon> = holes.iter().map(|h| h.to_polygon(CHECK_SAGITTA_M)).collect();
    let boxes: Vec<(P2, P2)> = polys.iter().map(Polygon::bounding_box).collect();
    let web_mm = min_web * 1e3;
    for (i, poly) in polys.iter().enumerate() {
        let field = format!("holes[{i}]");
        let inside = poly.points.iter().all(|&p| outline.contains(p));
        let gap = boundary_gap(poly, &outline_poly);
        if !inside || gap < min_web {
            let problem = if !inside || gap == 0.0 {
                "the hole is not inside the outline".to_string()
            } else {
                format!("only {:.3} mm of material between the hole and the outline's edge", gap * 1e3)
            };
            return Err(src.invalid(field, problem, format!("the hole inside the outline with a web of at least {web_mm} mm")));
        }
        for j in 0..i {
            let (a, b) = (boxes[i], boxes[j]);
            let apart = a.0.x - b.1.x > min_web || b.0.x - a.1.x > min_web || a.0.y - b.1.y > min_web || b.0.y - a.1.y > min_web;
            if apart {
                continue;
            }
            let gap = boundary_gap(poly, &polys[j]);
            let nested = polys[j].contains(poly.points[0]) || poly.contains(polys[j].points[0]);
            if gap < min_web || nested {
                let problem = if gap == 0.0 || nested {
                    format!("the hole overlaps holes[{j}]")
                } else {
                    format!("only {:.3} mm of material between the hole and holes[{j}]", gap * 1e3)
                };
                return Err(src.invalid(field, problem, format!("holes at least {web_mm} mm apart")));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "frame-a"
thickness_mm = 1.5
[outline]
kind = "rounded_rect"
length_mm = 145.3
width_mm = 70.8
corner_radius_mm = 6.0
[[holes]]
kind = "circle"
center_mm = [-55.0, 20.0]
radius_mm = 2.4
[[holes]]
kind = "slot"
center_mm = [10.0, -5.0]
length_mm = 12.0
width_mm = 4.0
angle_deg = 0.0
[[holes]]
kind = "rect"
center_mm = [40.0, 0.0]
size_mm = [30.0, 20.0]
angle_deg = 0.0
[[holes]]
kind = "polygon"
points_mm = [[60.0, 20.0], [66.0, 20.0], [63.0, 26.0]]
"#;

    fn parse(text: &str) -> Result<FrameModel, InputError> {
        FrameModel::parse(Path::new("frame.toml"), text)
    }

    #[test]
    fn the_issue_example_parses_with_real_mass() {
        let m = parse(GOOD).unwrap();
        assert_eq!(m.holes.len(), 4);
        let outline = 0.1453 * 0.0708 - (4.0 - std::f64::consts::PI) * 0.006f64.powi(2);
        let holes = std::f64::consts::PI * 0.0024f64.powi(2)
            + (0.008 * 0.004 + std::f64::consts::PI * 0.002f64.powi(2))
            + 0.03 * 0.02
            + 0.5 * 0.006 * 0.006;
        assert!((m.material_area_m2() - (outline - holes)).abs() < 1e-10);
        assert!((m.mass_kg() - (outline - holes) * 0.0015 * 2700.0).abs() < 1e-9);
        assert!(!m.is_material(P2::new(0.040, 0.0)));
        assert!(m.is_material(P2::new(-0.030, 0.0)));
    }

    #[test]
    fn a_hole_too_close_to_another_names_both() {
        let text = GOOD.replace("center_mm = [40.0, 0.0]", "center_mm = [20.0, 0.0]");
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains("holes[2]") && e.contains("holes[1]"), "{e}");
        assert!(e.starts_with("frame.toml:"), "{e}");
    }

    #[test]
    fn sizes_beyond_any_phone_frame_and_unmachinable_holes_name_the_field_and_the_range() {
        let cases = [
            (GOOD.replace("length_mm = 145.3", "length_mm = 1e300"), "outline.length_mm", "from 10 to 400"),
            (GOOD.replace("width_mm = 70.8", "width_mm = 0.5"), "outline.width_mm", "from 10 to 400"),
            (GOOD.replace("radius_mm = 2.4", "radius_mm = 1e-9"), "holes[0].radius_mm", "at least 0.1 mm across"),
            (GOOD.replace("width_mm = 4.0", "width_mm = 0.05"), "holes[1].width_mm", "at least 0.1 mm across"),
            (GOOD.replace("thickness_mm = 1.5", "thickness_mm = 1e300"), "thickness_mm", "from 0.1 to 50"),
            (GOOD.replace("name = \"frame-a\"", "name = \"frame-a\"\ndensity_kg_m3 = 1e9"), "density_kg_m3", "from 100 to 25000"),
            (GOOD.replace("points_mm = [[60.0, 20.0], [66.0, 20.0], [63.0, 26.0]]", "points_mm = [[60.0, 20.0], [66.0, 20.0], [63.0, 20.00001]]"), "holes[3].points_mm", "at least 0.1 mm across"),
        ];
        for (text, field, expected) in cases {
            let e = parse(&text).unwrap_err();
            let message = e.to_string();
            let InputError::Invalid { field: f, .. } = &e else { panic!("{message}") };
            assert_eq!(f, field, "{message}");
            assert!(message.contains(expected), "{message}");
        }
        let polygon = "name = \"p\"\nthickness_mm = 1.5\n[outline]\nkind = \"polygon\"\npoints_mm = [[0.0, 0.0], [1e300, 0.0], [0.0, 50.0]]\n";
        let e = parse(polygon).unwrap_err().to_string();
        assert!(e.contains("outline.points_mm") && e.contains("beyond any phone frame"), "{e}");
    }

    #[test]
    fn the_error_line_is_the_offending_hole() {
        let text = GOOD.replace("radius_mm = 2.4", "radius_mm = -2.4");
        let e = parse(&text).unwrap_err();
        let InputError::Invalid { at, field, .. } = e else { panic!("{e}") };
        assert_eq!(field, "holes[0].radius_mm");
        let line = text.lines().position(|l| l.contains("radius_mm = -2.4")).unwrap() + 1;
        assert_eq!(at.line, Some(line));
    }
}
