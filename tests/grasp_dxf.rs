//! DXF drawings as frame models (issue 5): a drawing of frame-a gives frame-a's areas, and bad
//! drawings give errors that name the file, the line and the problem.

use std::path::Path;

use celltwin::geom::{P2, Shape};
use celltwin::scenario::dxf::{DxfOptions, parse};
use celltwin::scenario::{ASSETS_DIR, FrameModel, InputError};

/// Builds DXF text group by group.
#[derive(Default)]
struct Dxf(String);

impl Dxf {
    fn g(mut self, code: i32, value: impl std::fmt::Display) -> Self {
        self.0 += &format!("{code:>3}\n{value}\n");
        self
    }

    fn circle(self, c: [f64; 2], r: f64) -> Self {
        self.g(0, "CIRCLE").g(8, "0").g(10, c[0]).g(20, c[1]).g(30, 0.0).g(40, r)
    }

    fn arc(self, c: [f64; 2], r: f64, start_deg: f64, end_deg: f64) -> Self {
        self.g(0, "ARC").g(10, c[0]).g(20, c[1]).g(40, r).g(50, start_deg).g(51, end_deg)
    }

    fn line(self, a: [f64; 2], b: [f64; 2]) -> Self {
        self.g(0, "LINE").g(10, a[0]).g(20, a[1]).g(11, b[0]).g(21, b[1])
    }

    /// A closed LWPOLYLINE of `(x, y, bulge)` vertices.
    fn lwpolyline(self, v: &[(f64, f64, f64)]) -> Self {
        let mut d = self.g(0, "LWPOLYLINE").g(90, v.len()).g(70, 1);
        for &(x, y, b) in v {
            d = d.g(10, x).g(20, y);
            if b != 0.0 {
                d = d.g(42, b);
            }
        }
        d
    }

    /// A closed old-style POLYLINE with VERTEX entities and SEQEND.
    fn polyline(self, v: &[[f64; 2]]) -> Self {
        let mut d = self.g(0, "POLYLINE").g(66, 1).g(10, 0.0).g(20, 0.0).g(30, 0.0).g(70, 1);
        for p in v {
            d = d.g(0, "VERTEX").g(10, p[0]).g(20, p[1]).g(30, 0.0);
        }
        d.g(0, "SEQEND")
    }

    fn entities(body: Dxf) -> String {
        Dxf::default().g(0, "SECTION").g(2, "HEADER").g(9, "$INSUNITS").g(70, 4).g(0, "ENDSEC").0
            + &Dxf::default().g(0, "SECTION").g(2, "ENTITIES").0
            + &body.0
            + &Dxf::default().g(0, "ENDSEC").g(0, "EOF").0
    }
}

/// A rounded rectangle as an LWPOLYLINE with quarter-circle bulges, centred at `c`.
fn rounded_rect(d: Dxf, c: [f64; 2], l: f64, w: f64, r: f64) -> Dxf {
    let q = (std::f64::consts::PI / 8.0).tan();
    let (hx, hy) = (l / 2.0, w / 2.0);
    let (x, y) = (c[0], c[1]);
    d.lwpolyline(&[
        (x - hx + r, y - hy, 0.0),
        (x + hx - r, y - hy, q),
        (x + hx, y - hy + r, 0.0),
        (x + hx, y + hy - r, q),
        (x + hx - r, y + hy, 0.0),
        (x - hx + r, y + hy, q),
        (x - hx, y + hy - r, 0.0),
        (x - hx, y - hy + r, q),
    ])
}

/// frame-a drawn the ways a CAD export draws it, shifted by (100, 50) mm.
fn frame_a_drawing() -> String {
    let o = [100.0, 50.0];
    let at = |x: f64, y: f64| [o[0] + x, o[1] + y];
    let mut d = rounded_rect(Dxf::default(), o, 145.3, 70.8, 6.0);
    d = d.circle(at(-55.0, 20.0), 2.4);
    // The flex slot: two bulges of 1 (half circles) at its ends.
    d = d.lwpolyline(&[(o[0] + 6.0, o[1] - 7.0, 0.0), (o[0] + 14.0, o[1] - 7.0, 1.0), (o[0] + 14.0, o[1] - 3.0, 0.0), (o[0] + 6.0, o[1] - 3.0, 1.0)]);
    d = d.polyline(&[at(25.0, -10.0), at(55.0, -10.0), at(55.0, 10.0), at(25.0, 10.0)]);
    // The antenna break as three LINEs, one of them reversed.
    d = d.line(at(60.0, 20.0), at(66.0, 20.0)).line(at(63.0, 26.0), at(66.0, 20.0)).line(at(63.0, 26.0), at(60.0, 20.0));
    // A screw hole as two half ARCs.
    d = d.arc(at(18.0, 18.0), 1.5, 0.0, 180.0).arc(at(18.0, 18.0), 1.5, 180.0, 360.0);
    d = d.circle(at(-18.0, -18.0), 2.0).circle(at(-60.0, -25.0), 0.35).circle(at(-40.0, 28.0), 0.5);
    // The speaker slot: two LINEs and two ARCs, with a TEXT label that is skipped.
    d = d.line(at(-31.5, -8.5), at(-31.5, 8.5)).arc(at(-30.0, 8.5), 1.5, 0.0, 180.0);
    d = d.line(at(-28.5, 8.5), at(-28.5, -8.5)).arc(at(-30.0, -8.5), 1.5, 180.0, 0.0);
    d = d.g(0, "TEXT").g(10, 0.0).g(20, 0.0).g(40, 2.5).g(1, "frame-a");
    Dxf::entities(d)
}

fn parse_text(text: &str) -> Result<FrameModel, InputError> {
    parse(Path::new("frame.dxf"), text, &DxfOptions::default())
}

#[test]
fn a_drawing_of_frame_a_has_the_toml_models_areas() {
    let dxf = parse_text(&frame_a_drawing()).unwrap();
    let toml = FrameModel::load(&Path::new(ASSETS_DIR).join("frames/frame-a.toml")).unwrap();
    assert_eq!(dxf.name, "frame");
    assert_eq!(dxf.holes.len(), toml.holes.len());
    assert!((dxf.outline.area() - toml.outline.area()).abs() / toml.outline.area() < 1e-5, "outline area");
    for (i, (a, b)) in dxf.holes.iter().zip(&toml.holes).enumerate() {
        // Arcs are chords within 1 µm: the polygon loses about ⅔ · 1 µm · perimeter of area.
        assert!((a.area() - b.area()).abs() / b.area() < 2e-3, "holes[{i}]: {} vs {} m²", a.area(), b.area());
        assert!((a.center() - b.center()).norm() < 1e-7, "holes[{i}] centre {} vs {}", a.center(), b.center());
    }
    assert!(matches!(dxf.holes[0], Shape::Circle { .. }), "a CIRCLE stays a circle");
    assert!((dxf.material_area_m2() - toml.material_area_m2()).abs() / toml.material_area_m2() < 1e-4);
    assert!((dxf.thickness_m - 0.0015).abs() < 1e-12);
}

#[test]
fn a_dxf_path_loads_through_frame_model_load_and_a_portrait_drawing_is_turned() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tall.dxf");
    let text = Dxf::entities(rounded_rect(Dxf::default(), [0.0, 0.0], 70.0, 140.0, 5.0).circle([0.0, 40.0], 2.0));
    std::fs::write(&path, text).unwrap();
    let m = FrameModel::load(&path).unwrap();
    let (lo, hi) = m.outline.bounding_box();
    assert!((hi.x - lo.x - 0.140).abs() < 1e-9 && (hi.y - lo.y - 0.070).abs() < 1e-9, "x along the length");
    assert!((m.holes[0].center() - P2::new(0.040, 0.0)).norm() < 1e-12);
    let thick = parse(&path, &std::fs::read_to_string(&path).unwrap(), &DxfOptions { thickness_mm: 2.0, ..DxfOptions::default() }).unwrap();
    assert!((thick.mass_kg() / m.mass_kg() - 2.0 / 1.5).abs() < 1e-12, "the thickness option");
}

/// The error's line, and its text.
fn error(text: &str) -> (Option<usize>, String) {
    let e = parse_text(text).unwrap_err();
    let line = match &e {
        InputError::Syntax { at, .. } | InputError::Invalid { at, .. } => at.line,
        InputError::Io { .. } => None,
    };
    let message = e.to_string();
    assert!(message.starts_with("frame.dxf"), "{message}");
    (line, message)
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l == needle).unwrap() + 1
}

#[test]
fn an_open_loop_names_its_first_entity_and_line() {
    let text = Dxf::entities(rounded_rect(Dxf::default(), [0.0, 0.0], 140.0, 70.0, 5.0).arc([10.0, 0.0], 3.0, 0.0, 180.0).line([7.0, 0.0], [10.0, -2.0]));
    let (line, message) = error(&text);
    assert_eq!(line, Some(line_of(&text, "ARC")), "{message}");
    assert!(message.contains("open") && message.contains("entities[1]"), "{message}");
}

#[test]
fn a_non_numeric_value_names_its_line() {
    let text = Dxf::entities(rounded_rect(Dxf::default(), [0.0, 0.0], 140.0, 70.0, 5.0).circle([10.0, 0.0], 3.0)).replace("\n3\n", "\nthree\n");
    let (line, message) = error(&text);
    assert_eq!(line, Some(line_of(&text, "three")), "{message}");
    assert!(message.contains("`three` is not a number"), "{message}");
}

#[test]
fn empty_unknown_and_unsupported_content_are_errors() {
    assert!(error("").1.contains("empty"));
    assert!(error("hello\nworld\n").1.contains("not a group code"));
    let no_entities = Dxf::default().g(0, "SECTION").g(2, "HEADER").g(0, "ENDSEC").g(0, "EOF").0;
    assert!(error(&no_entities).1.contains("no ENTITIES section"));
    assert!(error(&Dxf::entities(Dxf::default())).1.contains("no closed loop"));
    let solid = Dxf::entities(rounded_rect(Dxf::default(), [0.0, 0.0], 140.0, 70.0, 5.0).g(0, "SOLID").g(10, 1.0).g(20, 2.0));
    let (line, message) = error(&solid);
    assert_eq!(line, Some(line_of(&solid, "SOLID")));
    assert!(message.contains("unsupported entity SOLID") && message.contains("--layer"), "{message}");
    // A SPLINE with one control point and no knots names its line and what it lacks.
    let spline = Dxf::entities(rounded_rect(Dxf::default(), [0.0, 0.0], 140.0, 70.0, 5.0).g(0, "SPLINE").g(71, 3).g(10, 1.0).g(20, 2.0).g(30, 0.0));
    let (line, message) = error(&spline);
    assert_eq!(line, Some(line_of(&spline, "SPLINE")));
    assert!(message.contains("1 control points for degree 3"), "{message}");
    let radius = Dxf::entities(rounded_rect(Dxf::default(), [0.0, 0.0], 140.0, 70.0, 5.0).circle([0.0, 0.0], -1.0));
    assert!(error(&radius).1.contains("radius -1 is not positive"));
}

#[test]
fn a_hole_too_close_to_the_edge_names_its_entity_and_line() {
    let text = Dxf::entities(rounded_rect(Dxf::default(), [0.0, 0.0], 140.0, 70.0, 5.0).circle([0.0, 0.0], 2.0).circle([0.0, 33.0], 1.9));
    let (line, message) = error(&text);
    let second = text.lines().enumerate().filter(|(_, l)| *l == "CIRCLE").nth(1).unwrap().0 + 1;
    assert_eq!(line, Some(second), "{message}");
    assert!(message.contains("entities[2]") && message.contains("outline"), "{message}");
}

#[test]
fn a_drawing_in_inches_is_scaled_to_millimetres() {
    let body = rounded_rect(Dxf::default(), [0.0, 0.0], 6.0, 3.0, 0.25).circle([1.0, 0.0], 0.25);
    let text = Dxf::default().g(0, "SECTION").g(2, "HEADER").g(9, "$INSUNITS").g(70, 1).g(0, "ENDSEC").g(0, "SECTION").g(2, "ENTITIES").0
        + &body.0
        + &Dxf::default().g(0, "ENDSEC").g(0, "EOF").0;
    let m = parse_text(&text).unwrap();
    let (lo, hi) = m.outline.bounding_box();
    assert!((hi.x - lo.x - 0.1524).abs() < 1e-9, "6 in = 152.4 mm");
    assert!((m.holes[0].area() - std::f64::consts::PI * 0.00635f64.powi(2)).abs() < 1e-12);
    let bad = text.replace("$INSUNITS\n 70\n1\n", "$INSUNITS\n 70\n99\n");
    assert!(error(&bad).1.contains("unit code 99"), "{}", error(&bad).1);
    // Code 13 is micrometres.
    let microns = rounded_rect(Dxf::default(), [0.0, 0.0], 60_000.0, 30_000.0, 2_000.0).circle([10_000.0, 0.0], 1_000.0);
    let text = Dxf::default().g(0, "SECTION").g(2, "HEADER").g(9, "$INSUNITS").g(70, 13).g(0, "ENDSEC").g(0, "SECTION").g(2, "ENTITIES").0
        + &microns.0
        + &Dxf::default().g(0, "ENDSEC").g(0, "EOF").0;
    let m = parse_text(&text).unwrap();
    let (lo, hi) = m.outline.bounding_box();
    assert!((hi.x - lo.x - 0.060).abs() < 1e-9, "60 000 µm = 60 mm");
}
