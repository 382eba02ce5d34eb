//! DXF drawings as frame models: how a new frame model arrives from design.
//!
//! The drawing is read by the `dxf` crate (ASCII and binary DXF, R12 to R2018). The reader takes
//! the model space's curves — `LINE`, `ARC`, `CIRCLE`, `ELLIPSE` (and elliptical arcs), `SPLINE`,
//! `LWPOLYLINE` and `POLYLINE` (bulges become arcs), and the contents of blocks placed by `INSERT`
//! (scaled, rotated, mirrored, nested, arrayed) — joins open curves end to end into loops and
//! tessellates every curve to a chord error of [`SAGITTA_MM`], as `geom` does for arcs. Text,
//! dimensions, hatches, leaders, points, images and construction lines (`XLINE`, `RAY`) are not
//! geometry and are skipped, as is paper space. With [`DxfOptions::layers`] only the entities on
//! the named layers count (an entity on layer `0` inside a block takes the layer of its
//! `INSERT`). Drawing units come from `$INSUNITS` (a unitless drawing is taken as mm).
//!
//! The loop enclosing the largest area is the outline, every other loop a hole; the model is moved
//! to the outline's centre and turned so that x runs along its length. A drawing carries no
//! thickness, so [`DxfOptions`] supplies it. The model is validated like a TOML model (webs, holes
//! inside the outline).
//!
//! Errors name the file and, in an ASCII drawing, the line. The library gives lines only for its
//! own parse errors and swallows some (a bad value inside an entity ends the entity list without
//! an error), so an ASCII file is first scanned group by group here: every group code and value is
//! checked against the type DXF gives its code, and the line of every entity is recorded, to name
//! the entity that an open loop or a thin web starts from. The library panics on a few values it
//! does not check (header dates far out of range); the scan refuses those in an ASCII file, and a
//! panic in the library (a binary file) is caught and reported as an error naming the file.

use std::collections::{BTreeSet, HashMap};
use std::f64::consts::TAU;
use std::path::Path;

use dxf::entities::{Entity, EntityType};
use dxf::enums::Units;
use dxf::{Drawing, DxfError, ExpectedType};
use nalgebra::{Matrix2, Vector2};

use super::error::{InputError, Location, SourceText, read_bytes};
use super::frame_model::{DEFAULT_DENSITY_KG_M3, DEFAULT_MIN_WEB_MM, FrameModel, MAX_HOLES, MAX_POLYGON_VERTICES, check_webs};
use crate::geom::{P2, Polygon, Shape, arc_segments, point_segment_distance};

/// Plate thickness assumed for a drawing when none is given, mm.
pub const DEFAULT_DXF_THICKNESS_MM: f64 = 1.5;
/// Chord error of tessellated arcs, ellipses, splines and bulges, mm.
pub const SAGITTA_MM: f64 = 1e-3;
/// Loop ends closer than this join, mm.
const JOIN_TOLERANCE_MM: f64 = 1e-3;
/// Blocks nest at most this deep.
const MAX_BLOCK_DEPTH: usize = 16;
/// At most this many entities after the blocks are expanded.
const MAX_ENTITY_INSTANCES: usize = 200_000;
/// At most this many tessellated points in all (every loop a frame model can hold).
const MAX_POINTS: usize = (MAX_HOLES + 1) * MAX_POLYGON_VERTICES;
/// Coordinates beyond this (in metres, either axis) are not a phone frame's.
const MAX_COORDINATE_M: f64 = 1000.0;
/// Halvings of a spline's knot span at most, while tessellating it.
const MAX_SPLINE_DEPTH: u32 = 30;
/// The header's date variables (Julian days), and the largest the reader passes to the library.
const DATE_VARIABLES: [&str; 4] = ["$TDCREATE", "$TDUCREATE", "$TDUPDATE", "$TDUUPDATE"];
const MAX_JULIAN_DAY: f64 = 1e7;

/// What a DXF drawing does not say about the frame, and which of its layers are the part.
#[derive(Debug, Clone, PartialEq)]
pub struct DxfOptions {
    /// Plate thickness, mm.
    pub thickness_mm: f64,
    /// Density, kg/m³.
    pub density_kg_m3: f64,
    /// Minimum web between holes and to the edge, mm.
    pub min_web_mm: f64,
    /// The layers whose entities are the part (compared without case); empty: every layer.
    pub layers: Vec<String>,
}

impl Default for DxfOptions {
    fn default() -> Self {
        DxfOptions { thickness_mm: DEFAULT_DXF_THICKNESS_MM, density_kg_m3: DEFAULT_DENSITY_KG_M3, min_web_mm: DEFAULT_MIN_WEB_MM, layers: Vec::new() }
    }
}

/// Read a DXF drawing (ASCII or binary) as a frame model named after the file's stem.
pub fn load(path: &Path, options: &DxfOptions) -> Result<FrameModel, InputError> {
    parse_bytes(path, &read_bytes(path)?, options)
}

/// Parse ASCII DXF text as a frame model; `path` names it in errors and gives the model its name.
pub fn parse(path: &Path, text: &str, options: &DxfOptions) -> Result<FrameModel, InputError> {
    parse_bytes(path, text.as_bytes(), options)
}

/// Parse a DXF file's bytes (ASCII or binary) as a frame model.
pub fn parse_bytes(path: &Path, bytes: &[u8], options: &DxfOptions) -> Result<FrameModel, InputError> {
    let at = |line: Option<usize>| Location { path: path.to_path_buf(), line };
    let invalid = |line, field: &str, problem: String, expected: &str| InputError::Invalid { at: at(line), field: field.into(), problem, expected: expected.into() };
    for (field, v) in [("thickness_mm", options.thickness_mm), ("density_kg_m3", options.density_kg_m3)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(None, field, format!("{v} is not positive"), "a finite number > 0"));
        }
    }
    if !(options.min_web_mm.is_finite() && options.min_web_mm >= 0.0) {
        return Err(invalid(None, "min_web_mm", format!("{} is negative", options.min_web_mm), "a finite number >= 0"));
    }
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(InputError::Syntax { at: at(Some(1)), message: "the file is empty; expected a DXF drawing".into() });
    }
    let binary = bytes.starts_with(b"AutoCAD Binary DXF");
    let scan = if binary || bytes.starts_with(b"AutoCAD DXB") { None } else { Some(Scan::new(path, bytes)?) };
    let drawing = load_drawing(bytes).map_err(|panic| InputError::Syntax { at: at(None), message: format!("the DXF library could not read the drawing ({panic})") })?.map_err(|e| library_error(path, binary, e))?;
    if scan.as_ref().is_some_and(|s| !s.has_entities) {
        return Err(invalid(None, "ENTITIES", "the drawing has no ENTITIES section".into(), "a DXF drawing with an ENTITIES section"));
    }
    let mm_per_unit = units_mm(drawing.header.default_drawing_units);
    let entities: Vec<&Entity> = drawing.entities().collect();
    let lines = scan.as_ref().map_or_else(|| vec![None; entities.len()], |s| s.align(&entities));
    let mut walk = Walk::new(path, &drawing, options)?;
    let to_metres = Affine::scale(mm_per_unit * 1e-3);
    for (index, e) in entities.iter().enumerate() {
        let origin = Origin { line: lines[index], index, what: type_name(&e.specific).to_string() };
        walk.entity(e, &to_metres, None, &mut Vec::new(), &origin)?;
    }
    let hint = walk.layer_hint();
    let Walk { loops, pieces, .. } = walk;
    let mut loops = loops;
    join(path, pieces, &mut loops, &hint)?;
    build(path, loops, options, &hint)
}

thread_local! {
    /// Whether this thread is inside the library, where a panic is caught and reported as an error.
    static IN_LIBRARY: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The library's reading of `bytes`, or the message of a panic in it. The library panics on some
/// hostile values it does not check (such as a header date of 1e300 days); the panic is caught
/// here, and kept from the panic hook's output, so that it becomes an error naming the file.
fn load_drawing(bytes: &[u8]) -> Result<Result<Drawing, DxfError>, String> {
    static QUIET_HOOK: std::sync::Once = std::sync::Once::new();
    QUIET_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !IN_LIBRARY.with(std::cell::Cell::get) {
                previous(info);
            }
        }));
    });
    IN_LIBRARY.with(|f| f.set(true));
    let result = std::panic::catch_unwind(|| Drawing::load(&mut &bytes[..]));
    IN_LIBRARY.with(|f| f.set(false));
    result.map_err(|p| p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_else(|| "a panic".into()))
}

/// Millimetres per drawing unit (`$INSUNITS`; unitless drawings are taken as mm).
fn units_mm(units: Units) -> f64 {
    match units {
        Units::Unitless | Units::Millimeters => 1.0,
        Units::Inches => 25.4,
        Units::Feet => 304.8,
        Units::Miles => 1_609_344.0,
        Units::Centimeters => 10.0,
        Units::Meters => 1000.0,
        Units::Kilometers => 1e6,
        Units::Microinches => 25.4e-6,
        Units::Mils => 0.0254,
        Units::Yards => 914.4,
        Units::Angstroms => 1e-7,
        Units::Nanometers => 1e-6,
        Units::Microns => 1e-3,
        Units::Decimeters => 100.0,
        Units::Decameters => 1e4,
        Units::Hectometers => 1e5,
        Units::Gigameters => 1e12,
        Units::AstronomicalUnits => 1.495_978_707e14,
        Units::LightYears => 9.460_730_472_580_8e18,
        Units::Parsecs => 3.085_677_581_491_367e19,
        Units::USSurveyFeet => 1_200_000.0 / 3937.0,
        Units::USSurveyInch => 100_000.0 / 3937.0,
        Units::USSurveyYard => 3_600_000.0 / 3937.0,
        Units::USSurveyMile => 6_336_000_000.0 / 3937.0,
    }
}

/// The library's error as an [`InputError`]: ASCII offsets are lines, binary ones bytes.
fn library_error(path: &Path, binary: bool, e: DxfError) -> InputError {
    let offset = match &e {
        DxfError::IoError(_) => None,
        DxfError::ParseFloatError(_, o)
        | DxfError::ParseIntError(_, o)
        | DxfError::ParseError(o)
        | DxfError::UnexpectedCode(_, o)
        | DxfError::UnexpectedByte(_, o)
        | DxfError::UnexpectedEnumValue(o)
        | DxfError::ExpectedTableType(o)
        | DxfError::WrongValueType(o) => Some(*o),
        DxfError::UnexpectedCodePair(pair, _) => Some(pair.offset),
        _ => None,
    };
    let message = match e {
        DxfError::IoError(error) => return InputError::Io { path: path.to_path_buf(), error },
        DxfError::UnexpectedCodePair(pair, expected) => format!("the group {} `{}` is out of place; {expected}", pair.code, pair.value),
        DxfError::UnexpectedEndOfInput => "the file ends inside the drawing (is it cut short?)".to_string(),
        DxfError::InvalidBinaryFile => "not a binary DXF file: its header is damaged".to_string(),
        other => {
            let text = other.to_string();
            text.split(" at line/offset").next().unwrap_or(&text).to_string()
        }
    };
    let (line, message) = match (binary, offset) {
        (false, Some(o)) => (Some(o), message),
        (true, Some(o)) => (None, format!("{message} (byte {o})")),
        (_, None) => (None, message),
    };
    InputError::Syntax { at: Location { path: path.to_path_buf(), line }, message }
}

/// What the group-by-group scan of an ASCII file found: whether it has an ENTITIES section and
/// each entity's type and line (of its type name) there and in each block.
struct Scan {
    has_entities: bool,
    entities: Vec<(String, usize)>,
}

impl Scan {
    /// Check every group of ASCII DXF `bytes`: an integer code that DXF knows, and a value of the
    /// code's type (numbers finite); the first bad group is the error.
    fn new(path: &Path, bytes: &[u8]) -> Result<Scan, InputError> {
        let syntax = |line: usize, message: String| InputError::Syntax { at: Location { path: path.to_path_buf(), line: Some(line) }, message };
        let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        let mut lines: Vec<&[u8]> = bytes.split(|&b| b == b'\n').map(|l| l.strip_suffix(b"\r").unwrap_or(l)).collect();
        while lines.last().is_some_and(|l| l.iter().all(u8::is_ascii_whitespace)) {
            lines.pop();
        }
        if lines.len() % 2 == 1 {
            return Err(syntax(lines.len(), "the last group code has no value line".into()));
        }
        let mut scan = Scan { has_entities: false, entities: Vec::new() };
        let mut section: Option<String> = None;
        let mut previous: Option<(i32, String)> = None;
        for (i, pair) in lines.chunks(2).enumerate() {
            let (code_line, value_line) = (2 * i + 1, 2 * i + 2);
            let code_text = String::from_utf8_lossy(pair[0]);
            let code_text = code_text.trim();
            if code_text.is_empty() {
                return Err(syntax(code_line, "an empty line where a group code should be".into()));
            }
            let code = code_text.parse::<i32>().map_err(|_| syntax(code_line, format!("`{}` is not a group code; expected an integer (is this a DXF file?)", clip(code_text))))?;
            let value = String::from_utf8_lossy(pair[1]);
            let v = value.trim();
            let bad = |what: &str| syntax(value_line, format!("`{}` is not {what} (group code {code}); expected {what}", clip(v)));
            match ExpectedType::new(code) {
                None => return Err(syntax(code_line, format!("{code} is not a DXF group code"))),
                Some(ExpectedType::Double) if !v.parse::<f64>().is_ok_and(f64::is_finite) => {
                    return Err(syntax(value_line, format!("`{}` is not a number (group code {code}); expected a finite number", clip(v))));
                }
                Some(ExpectedType::Short | ExpectedType::Boolean) if v.parse::<i16>().is_err() => return Err(bad("a 16-bit integer")),
                Some(ExpectedType::Integer) if v.parse::<i32>().is_err() => return Err(bad("a 32-bit integer")),
                Some(ExpectedType::Long) if v.parse::<i64>().is_err() => return Err(bad("a 64-bit integer")),
                Some(ExpectedType::Binary) if v.len() % 2 == 1 || !v.bytes().all(|b| b.is_ascii_hexdigit()) => return Err(bad("hexadecimal bytes")),
                _ => {}
            }
            match (&previous, code) {
                (Some((0, p)), 2) if p == "SECTION" => {
                    scan.has_entities |= v == "ENTITIES";
                    section = Some(v.to_string());
                }
                // The library turns these dates into calendar times and panics far out of range.
                (Some((9, p)), 40) if DATE_VARIABLES.contains(&p.as_str()) && !(v.parse::<f64>().is_ok_and(|d| d.abs() <= MAX_JULIAN_DAY)) => {
                    return Err(InputError::Invalid {
                        at: Location { path: path.to_path_buf(), line: Some(value_line) },
                        field: p.clone(),
                        problem: format!("the date {v} (days)"),
                        expected: format!("a Julian day number of at most {MAX_JULIAN_DAY}"),
                    });
                }
                (Some((9, p)), 70) if p == "$INSUNITS" && !(0..=24).contains(&v.parse::<i16>().unwrap_or(-1)) => {
                    return Err(InputError::Invalid {
                        at: Location { path: path.to_path_buf(), line: Some(value_line) },
                        field: "$INSUNITS".into(),
                        problem: format!("unit code {v}"),
                        expected: "a unit code from 0 to 24 (0 unitless: taken as mm, 1 in, 2 ft, 4 mm, 5 cm, 6 m, ...)".into(),
                    });
                }
                _ => {}
            }
            if code == 0 {
                if v == "ENDSEC" {
                    section = None;
                } else if section.as_deref() == Some("ENTITIES") {
                    scan.entities.push((v.to_string(), value_line));
                }
            }
            previous = Some((code, v.to_string()));
        }
        Ok(scan)
    }

    /// The line of each of the library's entities: the next scanned entity of the same type (the
    /// library folds VERTEX, ATTRIB and SEQEND into their POLYLINE or INSERT and drops entity
    /// types it does not know).
    fn align(&self, entities: &[&Entity]) -> Vec<Option<usize>> {
        let mut next = 0;
        entities
            .iter()
            .map(|e| {
                let name = type_name(&e.specific);
                let k = (next..self.entities.len()).find(|&k| self.entities[k].0 == name)?;
                next = k + 1;
                Some(self.entities[k].1)
            })
            .collect()
    }
}

/// A value shortened for an error message.
fn clip(v: &str) -> String {
    if v.chars().count() > 40 { format!("{}…", v.chars().take(40).collect::<String>()) } else { v.to_string() }
}

/// The DXF name of an entity type.
fn type_name(e: &EntityType) -> &'static str {
    match e {
        EntityType::Face3D(_) => "3DFACE",
        EntityType::Solid3D(_) => "3DSOLID",
        EntityType::ProxyEntity(_) => "ACAD_PROXY_ENTITY",
        EntityType::Arc(_) => "ARC",
        EntityType::ArcAlignedText(_) => "ARCALIGNEDTEXT",
        EntityType::AttributeDefinition(_) => "ATTDEF",
        EntityType::Attribute(_) => "ATTRIB",
        EntityType::Body(_) => "BODY",
        EntityType::Circle(_) => "CIRCLE",
        EntityType::RotatedDimension(_)
        | EntityType::RadialDimension(_)
        | EntityType::DiameterDimension(_)
        | EntityType::AngularThreePointDimension(_)
        | EntityType::OrdinateDimension(_) => "DIMENSION",
        EntityType::Ellipse(_) => "ELLIPSE",
        EntityType::Helix(_) => "HELIX",
        EntityType::Image(_) => "IMAGE",
        EntityType::Insert(_) => "INSERT",
        EntityType::Leader(_) => "LEADER",
        EntityType::Light(_) => "LIGHT",
        EntityType::Line(_) => "LINE",
        EntityType::LwPolyline(_) => "LWPOLYLINE",
        EntityType::MLine(_) => "MLINE",
        EntityType::MText(_) => "MTEXT",
        EntityType::OleFrame(_) => "OLEFRAME",
        EntityType::Ole2Frame(_) => "OLE2FRAME",
        EntityType::ModelPoint(_) => "POINT",
        EntityType::Polyline(_) => "POLYLINE",
        EntityType::Ray(_) => "RAY",
        EntityType::Region(_) => "REGION",
        EntityType::RText(_) => "RTEXT",
        EntityType::Section(_) => "SECTION",
        EntityType::Seqend(_) => "SEQEND",
        EntityType::Shape(_) => "SHAPE",
        EntityType::Solid(_) => "SOLID",
        EntityType::Spline(_) => "SPLINE",
        EntityType::Text(_) => "TEXT",
        EntityType::Tolerance(_) => "TOLERANCE",
        EntityType::Trace(_) => "TRACE",
        EntityType::DgnUnderlay(_) => "DGNUNDERLAY",
        EntityType::DwfUnderlay(_) => "DWFUNDERLAY",
        EntityType::PdfUnderlay(_) => "PDFUNDERLAY",
        EntityType::Vertex(_) => "VERTEX",
        EntityType::Wipeout(_) => "WIPEOUT",
        EntityType::XLine(_) => "XLINE",
    }
}

/// Where a loop or a piece came from, to name it in errors: the top-level entity's line (in an
/// ASCII file), its index and what it is, e.g. `INSERT `HOLE` › CIRCLE` for a block's circle.
#[derive(Debug, Clone)]
struct Origin {
    line: Option<usize>,
    index: usize,
    what: String,
}

impl Origin {
    /// The field an error names, e.g. `entities[3] (INSERT `HOLE` › CIRCLE)`.
    fn field(&self) -> String {
        format!("entities[{}] ({})", self.index, self.what)
    }
}

/// A closed loop found in the drawing, in metres; `seq` orders the loops as the drawing does.
struct Loop {
    shape: Shape,
    origin: Origin,
    seq: usize,
}

/// An open curve waiting to be joined, in metres.
struct Piece {
    points: Vec<P2>,
    origin: Origin,
    seq: usize,
}

/// A 2D affine map `p ↦ m p + t`.
#[derive(Debug, Clone, Copy)]
struct Affine {
    m: Matrix2<f64>,
    t: Vector2<f64>,
}

impl Affine {
    fn scale(s: f64) -> Affine {
        Affine { m: Matrix2::identity() * s, t: Vector2::zeros() }
    }

    fn apply(&self, p: P2) -> P2 {
        P2::from(self.m * p.coords + self.t)
    }

    /// `self ∘ other`: `other` first.
    fn then_after(&self, other: &Affine) -> Affine {
        Affine { m: self.m * other.m, t: self.m * other.t + self.t }
    }

    /// The scale factor when the map is a similarity (rotation, uniform scale, maybe a mirror).
    fn similarity_scale(&self) -> Option<f64> {
        let (a, b) = (self.m.column(0), self.m.column(1));
        let (la, lb) = (a.norm(), b.norm());
        ((la - lb).abs() <= 1e-12 * la.max(lb) && a.dot(&b).abs() <= 1e-12 * la * lb).then_some(la)
    }
}

/// The largest singular value of a 2×2 matrix.
fn max_stretch(m: &Matrix2<f64>) -> f64 {
    let g = m.transpose() * m;
    let (a, b, c) = (g[(0, 0)], g[(0, 1)], g[(1, 1)]);
    ((a + c) / 2.0 + (((a - c) / 2.0).powi(2) + b * b).sqrt()).sqrt()
}

/// Expands the drawing's entities (through its blocks) into loops and pieces.
struct Walk<'a> {
    path: &'a Path,
    blocks: HashMap<String, &'a dxf::Block>,
    layers: Option<BTreeSet<String>>,
    loops: Vec<Loop>,
    pieces: Vec<Piece>,
    /// Layers that gave geometry (upper case), for the hint in errors.
    used_layers: BTreeSet<String>,
    instances: usize,
    points: usize,
    /// Loops and pieces made so far.
    seq: usize,
}

impl<'a> Walk<'a> {
    fn new(path: &'a Path, drawing: &'a Drawing, options: &DxfOptions) -> Result<Walk<'a>, InputError> {
        let blocks = drawing.blocks().map(|b| (b.name.to_uppercase(), b)).collect();
        let layers = if options.layers.is_empty() {
            None
        } else {
            let mut known: BTreeSet<String> = drawing.layers().map(|l| l.name.to_uppercase()).collect();
            known.extend(drawing.entities().map(|e| e.common.layer.to_uppercase()));
            known.extend(drawing.blocks().flat_map(|b| b.entities.iter().map(|e| e.common.layer.to_uppercase())));
            if let Some(missing) = options.layers.iter().find(|l| !known.contains(&l.to_uppercase())) {
                return Err(InputError::Invalid {
                    at: Location { path: path.to_path_buf(), line: None },
                    field: "layers".into(),
                    problem: format!("the drawing has no layer `{missing}`"),
                    expected: format!("layers of the drawing: {}", known.iter().cloned().collect::<Vec<_>>().join(", ")),
                });
            }
            Some(options.layers.iter().map(|l| l.to_uppercase()).collect())
        };
        Ok(Walk { path, blocks, layers, loops: Vec::new(), pieces: Vec::new(), used_layers: BTreeSet::new(), instances: 0, points: 0, seq: 0 })
    }

    fn invalid(&self, origin: &Origin, problem: impl Into<String>, expected: impl Into<String>) -> InputError {
        InputError::Invalid { at: Location { path: self.path.to_path_buf(), line: origin.line }, field: origin.field(), problem: problem.into(), expected: expected.into() }
    }

    /// Without a layer filter, when geometry came from several layers: which, to suggest one.
    fn layer_hint(&self) -> String {
        if self.layers.is_some() || self.used_layers.len() < 2 {
            return String::new();
        }
        format!(" (the drawing has geometry on layers {}: name the part's with --layer or the frame model's `layers`)", self.used_layers.iter().cloned().collect::<Vec<_>>().join(", "))
    }

    /// Turn one entity, placed by `t` (drawing units to metres, through the blocks around it),
    /// into loops and pieces. `parent_layer` is the layer of the INSERT around it, `stack` the
    /// blocks it is inside.
    fn entity(&mut self, e: &Entity, t: &Affine, parent_layer: Option<&str>, stack: &mut Vec<String>, origin: &Origin) -> Result<(), InputError> {
        if e.common.is_in_paper_space {
            return Ok(());
        }
        self.instances += 1;
        if self.instances > MAX_ENTITY_INSTANCES {
            return Err(self.invalid(origin, format!("the blocks expand to more than {MAX_ENTITY_INSTANCES} entities"), "a drawing of one frame"));
        }
        let layer = match parent_layer {
            Some(p) if e.common.layer == "0" => p.to_string(),
            _ => e.common.layer.clone(),
        };
        if let EntityType::Insert(insert) = &e.specific {
            return self.insert(insert, t, &layer, stack, origin);
        }
        if !is_geometry(&e.specific) {
            return Ok(());
        }
        if self.layers.as_ref().is_some_and(|l| !l.contains(&layer.to_uppercase())) {
            return Ok(());
        }
        self.used_layers.insert(layer.to_uppercase());
        match &e.specific {
            EntityType::Line(l) => {
                let points = vec![t.apply(P2::new(l.p1.x, l.p1.y)), t.apply(P2::new(l.p2.x, l.p2.y))];
                self.piece(points, origin)
            }
            EntityType::Circle(c) => {
                let total = t.then_after(&self.ocs(&c.normal, origin)?);
                let radius = self.positive(c.radius, "radius", origin)?;
                let center = P2::new(c.center.x, c.center.y);
                match total.similarity_scale() {
                    Some(s) => {
                        let center = total.apply(center);
                        self.check_point(center, origin)?;
                        self.add_points(1, origin)?;
                        self.push_loop(Shape::Circle { center, radius: radius * s }, origin);
                        Ok(())
                    }
                    None => {
                        let points = self.conic(center, Matrix2::identity() * radius, 0.0, TAU, &total, origin)?;
                        self.piece(points, origin)
                    }
                }
            }
            EntityType::Arc(a) => {
                let total = t.then_after(&self.ocs(&a.normal, origin)?);
                let radius = self.positive(a.radius, "radius", origin)?;
                let start = a.start_angle.to_radians();
                let sweep = full_turn_if_zero((a.end_angle.to_radians() - start).rem_euclid(TAU));
                let points = self.conic(P2::new(a.center.x, a.center.y), Matrix2::identity() * radius, start, sweep, &total, origin)?;
                self.piece(points, origin)
            }
            EntityType::Ellipse(el) => {
                let n = self.plane_normal(&el.normal, origin)?;
                let major = Vector2::new(el.major_axis.x, el.major_axis.y);
                if !(major.norm() > 0.0) {
                    return Err(self.invalid(origin, "the major axis has no length", "an ELLIPSE with a major axis"));
                }
                let ratio = self.positive(el.minor_axis_ratio, "minor axis ratio", origin)?;
                // The minor axis is the normal × the major axis: counter-clockwise seen along +z.
                let minor = Vector2::new(-major.y, major.x) * (ratio * n);
                let (start, end) = (el.start_parameter, el.end_parameter);
                if !(start.is_finite() && end.is_finite()) {
                    return Err(self.invalid(origin, "a parameter is not finite", "finite start and end parameters"));
                }
                let sweep = full_turn_if_zero((end - start).rem_euclid(TAU));
                let m = Matrix2::from_columns(&[major, minor]);
                let points = self.conic(P2::new(el.center.x, el.center.y), m, start, sweep, t, origin)?;
                self.piece(points, origin)
            }
            EntityType::Spline(s) => {
                let points = self.spline(s, t, origin)?;
                self.piece(points, origin)
            }
            EntityType::LwPolyline(p) => {
                let total = t.then_after(&self.ocs(&p.extrusion_direction, origin)?);
                let vertices: Vec<(P2, f64)> = p.vertices.iter().map(|v| (P2::new(v.x, v.y), v.bulge)).collect();
                self.polyline(&vertices, p.flags & 1 == 1, &total, origin)
            }
            EntityType::Polyline(p) => {
                if p.flags & (16 | 64) != 0 {
                    return Err(self.invalid(origin, "a polygon mesh or polyface", "a 2D polyline"));
                }
                // A 3D polyline is in world coordinates; a 2D one in its entity's.
                let total = if p.flags & 8 != 0 { *t } else { t.then_after(&self.ocs(&p.normal, origin)?) };
                // A spline-fit polyline's frame (control) vertices are not on the curve.
                let spline_fit = p.flags & 4 != 0;
                let vertices: Vec<(P2, f64)> = p.vertices().filter(|v| !(spline_fit && v.flags & 16 != 0)).map(|v| (P2::new(v.location.x, v.location.y), v.bulge)).collect();
                self.polyline(&vertices, p.flags & 1 == 1, &total, origin)
            }
            EntityType::Vertex(_) | EntityType::Seqend(_) => Err(self.invalid(origin, "a polyline part outside a POLYLINE", "POLYLINE, its VERTEX entities, then SEQEND")),
            other => Err(self.invalid(
                origin,
                format!("unsupported entity {}", type_name(other)),
                "LINE, ARC, CIRCLE, ELLIPSE, SPLINE, LWPOLYLINE, POLYLINE or INSERT (explode solids and regions to curves; put other geometry on its own layer and name the part's with --layer or `layers`)",
            )),
        }
    }

    /// An INSERT: its block's entities, placed (and arrayed) by it.
    fn insert(&mut self, insert: &dxf::entities::Insert, t: &Affine, layer: &str, stack: &mut Vec<String>, origin: &Origin) -> Result<(), InputError> {
        let key = insert.name.to_uppercase();
        let Some(&block) = self.blocks.get(&key) else {
            return Err(self.invalid(origin, format!("INSERT of block `{}`, which the drawing does not define", insert.name), "an INSERT of a block in the BLOCKS section"));
        };
        if stack.contains(&key) {
            return Err(self.invalid(origin, format!("block `{}` inserts itself", insert.name), "blocks that do not contain themselves"));
        }
        if stack.len() >= MAX_BLOCK_DEPTH {
            return Err(self.invalid(origin, format!("blocks nest more than {MAX_BLOCK_DEPTH} deep"), "fewer nested blocks"));
        }
        let values = [insert.location.x, insert.location.y, insert.x_scale_factor, insert.y_scale_factor, insert.rotation, insert.column_spacing, insert.row_spacing, block.base_point.x, block.base_point.y];
        if values.iter().any(|v| !v.is_finite()) {
            return Err(self.invalid(origin, "a placement value is not finite", "finite insertion point, scales, rotation and spacings"));
        }
        if insert.x_scale_factor == 0.0 || insert.y_scale_factor == 0.0 {
            return Err(self.invalid(origin, "a scale factor is 0", "non-zero scale factors"));
        }
        let placed = t.then_after(&self.ocs(&insert.extrusion_direction, origin)?);
        let (sin, cos) = insert.rotation.to_radians().sin_cos();
        let rotation = Matrix2::new(cos, -sin, sin, cos);
        let scale = Matrix2::new(insert.x_scale_factor, 0.0, 0.0, insert.y_scale_factor);
        let base = Vector2::new(block.base_point.x, block.base_point.y);
        let (columns, rows) = (i64::from(insert.column_count.max(1)), i64::from(insert.row_count.max(1)));
        if (columns * rows) as usize > MAX_ENTITY_INSTANCES {
            return Err(self.invalid(origin, format!("an array of {columns} × {rows} inserts"), format!("at most {MAX_ENTITY_INSTANCES} entities in all")));
        }
        stack.push(key);
        for row in 0..rows {
            for column in 0..columns {
                let shift = Vector2::new(column as f64 * insert.column_spacing, row as f64 * insert.row_spacing);
                let local = Affine { m: rotation * scale, t: Vector2::new(insert.location.x, insert.location.y) + rotation * shift - rotation * scale * base };
                let total = placed.then_after(&local);
                for child in &block.entities {
                    let inner = Origin { line: origin.line, index: origin.index, what: format!("{} `{}` › {}", origin.what, insert.name, type_name(&child.specific)) };
                    self.entity(child, &total, Some(layer), stack, &inner)?;
                }
            }
        }
        stack.pop();
        Ok(())
    }

    /// The map from an entity's coordinate system (its extrusion direction, DXF's arbitrary axis
    /// algorithm) to the drawing's: the identity for +z, a mirror in x for -z.
    fn ocs(&self, normal: &dxf::Vector, origin: &Origin) -> Result<Affine, InputError> {
        let n = self.plane_normal(normal, origin)?;
        Ok(Affine { m: Matrix2::new(n, 0.0, 0.0, 1.0), t: Vector2::zeros() })
    }

    /// +1 for an entity whose normal is +z, -1 for -z; an error for one out of the plane.
    fn plane_normal(&self, n: &dxf::Vector, origin: &Origin) -> Result<f64, InputError> {
        let len = (n.x * n.x + n.y * n.y + n.z * n.z).sqrt();
        if len.is_finite() && len > 0.0 && n.x.hypot(n.y) <= 1e-9 * len {
            return Ok(n.z.signum());
        }
        Err(self.invalid(origin, format!("the extrusion direction is ({}, {}, {}): the entity is not in the drawing's plane", n.x, n.y, n.z), "entities in the XY plane (extrusion direction (0, 0, ±1))"))
    }

    fn positive(&self, v: f64, what: &str, origin: &Origin) -> Result<f64, InputError> {
        if v.is_finite() && v > 0.0 { Ok(v) } else { Err(self.invalid(origin, format!("{what} {v} is not positive"), format!("a {what} > 0"))) }
    }

    fn check_point(&self, p: P2, origin: &Origin) -> Result<(), InputError> {
        if p.x.is_finite() && p.y.is_finite() && p.x.abs() <= MAX_COORDINATE_M && p.y.abs() <= MAX_COORDINATE_M {
            return Ok(());
        }
        Err(self.invalid(origin, format!("the point ({:e}, {:e}) mm is out of range", p.x * 1e3, p.y * 1e3), format!("coordinates within ±{} m", MAX_COORDINATE_M)))
    }

    /// Count `n` more points against the drawing's budget.
    fn add_points(&mut self, n: usize, origin: &Origin) -> Result<(), InputError> {
        self.points += n;
        if n > MAX_POLYGON_VERTICES || self.points > MAX_POINTS {
            return Err(self.invalid(origin, "the curves tessellate to more points than a frame model holds", format!("at most {MAX_POLYGON_VERTICES} vertices per loop and {MAX_HOLES} holes")));
        }
        Ok(())
    }

    /// An open curve (or a closed one that [`join`] closes); one of no length is dropped.
    fn piece(&mut self, points: Vec<P2>, origin: &Origin) -> Result<(), InputError> {
        for &p in &points {
            self.check_point(p, origin)?;
        }
        self.add_points(points.len(), origin)?;
        let tol = JOIN_TOLERANCE_MM * 1e-3;
        if points.iter().all(|p| (p - points[0]).norm() <= tol) {
            return Ok(());
        }
        self.seq += 1;
        self.pieces.push(Piece { points, origin: origin.clone(), seq: self.seq });
        Ok(())
    }

    fn push_loop(&mut self, shape: Shape, origin: &Origin) {
        self.seq += 1;
        self.loops.push(Loop { shape, origin: origin.clone(), seq: self.seq });
    }

    /// The points of `center + m (cos θ, sin θ)` for θ from `start` through `sweep` (the image of
    /// a unit-circle arc: arcs, ellipses, circles under a non-uniform scale), placed by `t`,
    /// within the chord error.
    fn conic(&mut self, center: P2, m: Matrix2<f64>, start: f64, sweep: f64, t: &Affine, origin: &Origin) -> Result<Vec<P2>, InputError> {
        let placed = t.m * m;
        // A linear map stretches a chord's distance from its arc by at most its largest singular
        // value, so the circle's bound at that radius holds for the image.
        let n = arc_segments(max_stretch(&placed), sweep, SAGITTA_MM * 1e-3);
        if n > MAX_POLYGON_VERTICES {
            return Err(self.invalid(origin, "the curve tessellates to more points than a frame model's loop holds", format!("at most {MAX_POLYGON_VERTICES} vertices per loop")));
        }
        let c = t.apply(center);
        Ok((0..=n)
            .map(|k| {
                let a = start + sweep * k as f64 / n as f64;
                c + placed * Vector2::new(a.cos(), a.sin())
            })
            .collect())
    }

    /// A polyline of `(vertex, bulge)` in its own coordinates, placed by `t`.
    fn polyline(&mut self, vertices: &[(P2, f64)], closed: bool, t: &Affine, origin: &Origin) -> Result<(), InputError> {
        if vertices.iter().any(|(p, b)| !(p.x.is_finite() && p.y.is_finite() && b.is_finite())) {
            return Err(self.invalid(origin, "a vertex is not finite", "finite vertices and bulges"));
        }
        let n = vertices.len();
        if n < 2 {
            return Err(self.invalid(origin, format!("{n} vertices"), "a polyline of at least 2 vertices"));
        }
        let segments = if closed { n } else { n - 1 };
        let mut points = Vec::with_capacity(n);
        for i in 0..segments {
            let ((a, bulge), (b, _)) = (vertices[i], vertices[(i + 1) % n]);
            points.push(t.apply(a));
            if let Some((center, radius, start, sweep)) = bulge_arc(a, b, bulge) {
                let arc = self.conic(center, Matrix2::identity() * radius, start, sweep, t, origin)?;
                points.extend_from_slice(&arc[1..arc.len() - 1]);
            }
            if points.len() > MAX_POLYGON_VERTICES {
                return Err(self.invalid(origin, format!("the polyline tessellates to more than {MAX_POLYGON_VERTICES} vertices"), format!("a loop of 3 to {MAX_POLYGON_VERTICES} vertices")));
            }
        }
        points.push(t.apply(vertices[if closed { 0 } else { n - 1 }].0));
        if !closed {
            return self.piece(points, origin);
        }
        for &p in &points {
            self.check_point(p, origin)?;
        }
        self.add_points(points.len(), origin)?;
        points.pop();
        points.dedup_by(|a, b| (*a - *b).norm() <= 1e-12);
        self.push_loop(Shape::Polygon(Polygon::new(points)), origin);
        Ok(())
    }

    /// A SPLINE (a NURBS curve by control points, knots and weights), placed by `t`.
    fn spline(&mut self, s: &dxf::entities::Spline, t: &Affine, origin: &Origin) -> Result<Vec<P2>, InputError> {
        let bad = |problem: String| self.invalid(origin, problem, "a SPLINE with degree ≥ 1, control points, non-decreasing knots (control points + degree + 1 of them) and positive weights");
        if s.control_points.is_empty() && !s.fit_points.is_empty() {
            return Err(self.invalid(origin, "a SPLINE given by fit points only", "a SPLINE with its control points (save it again from CAD, or as a polyline)"));
        }
        let degree = usize::try_from(s.degree_of_curve).ok().filter(|&d| (1..=25).contains(&d)).ok_or_else(|| bad(format!("degree {}", s.degree_of_curve)))?;
        let n = s.control_points.len();
        if n <= degree {
            return Err(bad(format!("{n} control points for degree {degree}")));
        }
        if s.knot_values.len() != n + degree + 1 {
            return Err(bad(format!("{} knots for {n} control points of degree {degree}", s.knot_values.len())));
        }
        let knots = &s.knot_values;
        if knots.iter().any(|k| !k.is_finite()) || knots.windows(2).any(|w| w[1] < w[0]) || !(knots[n] > knots[degree]) {
            return Err(bad("the knots are not finite and non-decreasing over a span".into()));
        }
        let weights = if s.weight_values.is_empty() { vec![1.0; n] } else { s.weight_values.clone() };
        if weights.len() != n || weights.iter().any(|w| !(w.is_finite() && *w > 0.0)) {
            return Err(bad(format!("{} weights for {n} control points", weights.len())));
        }
        let control: Vec<P2> = s.control_points.iter().map(|p| t.apply(P2::new(p.x, p.y))).collect();
        for &p in &control {
            self.check_point(p, origin)?;
        }
        let curve = Nurbs { degree, knots, control: &control, weights: &weights };
        let mut points = vec![curve.point(knots[degree])];
        let spans: Vec<(f64, f64)> = knots[degree..=n].windows(2).filter(|w| w[1] > w[0]).map(|w| (w[0], w[1])).collect();
        for (a, b) in spans {
            let (pa, pb) = (curve.point(a), curve.point(b));
            if !curve.refine(a, pa, b, pb, 0, &mut points) {
                return Err(self.invalid(origin, "the spline tessellates to more points than a frame model holds", format!("at most {MAX_POLYGON_VERTICES} vertices per loop")));
            }
        }
        Ok(points)
    }
}

/// Whether an entity is geometry (true), or annotation and construction that is skipped (false).
fn is_geometry(e: &EntityType) -> bool {
    !matches!(
        e,
        EntityType::Text(_)
            | EntityType::MText(_)
            | EntityType::RText(_)
            | EntityType::ArcAlignedText(_)
            | EntityType::AttributeDefinition(_)
            | EntityType::Attribute(_)
            | EntityType::RotatedDimension(_)
            | EntityType::RadialDimension(_)
            | EntityType::DiameterDimension(_)
            | EntityType::AngularThreePointDimension(_)
            | EntityType::OrdinateDimension(_)
            | EntityType::Leader(_)
            | EntityType::Tolerance(_)
            | EntityType::ModelPoint(_)
            | EntityType::Image(_)
            | EntityType::Wipeout(_)
            | EntityType::OleFrame(_)
            | EntityType::Ole2Frame(_)
            | EntityType::DgnUnderlay(_)
            | EntityType::DwfUnderlay(_)
            | EntityType::PdfUnderlay(_)
            | EntityType::Light(_)
            | EntityType::Shape(_)
            | EntityType::XLine(_)
            | EntityType::Ray(_)
            | EntityType::ProxyEntity(_)
            | EntityType::Section(_)
    )
}

fn full_turn_if_zero(sweep: f64) -> f64 {
    if sweep < 1e-12 { TAU } else { sweep }
}

/// The arc from `a` to `b` with DXF bulge `bulge` (tan of a quarter of the included angle,
/// positive counter-clockwise) as `(centre, radius, start angle, sweep)`; `None` when straight.
fn bulge_arc(a: P2, b: P2, bulge: f64) -> Option<(P2, f64, f64, f64)> {
    let chord = b - a;
    let d = chord.norm();
    if bulge.abs() < 1e-12 || d == 0.0 {
        return None;
    }
    let sweep = 4.0 * bulge.atan();
    let r = d * (1.0 + bulge * bulge) / (4.0 * bulge.abs());
    // The centre lies on the chord's left for a counter-clockwise arc.
    let left = Vector2::new(-chord.y, chord.x) / d;
    let center = P2::from((a.coords + b.coords) / 2.0) + left * (d / 2.0) * (1.0 - bulge * bulge) / (2.0 * bulge);
    let start = (a.y - center.y).atan2(a.x - center.x);
    Some((center, r, start, sweep))
}

/// A NURBS curve in the plane.
struct Nurbs<'a> {
    degree: usize,
    knots: &'a [f64],
    control: &'a [P2],
    weights: &'a [f64],
}

impl Nurbs<'_> {
    /// The point at parameter `u` (de Boor's algorithm in homogeneous coordinates).
    fn point(&self, u: f64) -> P2 {
        let (p, n) = (self.degree, self.control.len());
        // The knot span [knots[k], knots[k + 1]) holding u, within the curve's domain.
        let k = (p..n).rev().find(|&k| self.knots[k] <= u).unwrap_or(p);
        let mut d: Vec<[f64; 3]> = (0..=p)
            .map(|j| {
                let (c, w) = (self.control[j + k - p], self.weights[j + k - p]);
                [c.x * w, c.y * w, w]
            })
            .collect();
        for r in 1..=p {
            for j in (r..=p).rev() {
                let i = j + k - p;
                let denom = self.knots[i + p + 1 - r] - self.knots[i];
                let alpha = if denom > 0.0 { (u - self.knots[i]) / denom } else { 0.0 };
                for c in 0..3 {
                    d[j][c] = (1.0 - alpha) * d[j - 1][c] + alpha * d[j][c];
                }
            }
        }
        P2::new(d[p][0] / d[p][2], d[p][1] / d[p][2])
    }

    /// Push the points after `pa` up to `pb` that keep the curve between parameters `a` and `b`
    /// within the chord error of its polygon (tested at a quarter, half and three quarters of each
    /// segment, halving it until they are); false when more than a loop's vertices are needed.
    fn refine(&self, a: f64, pa: P2, b: f64, pb: P2, depth: u32, out: &mut Vec<P2>) -> bool {
        let deviation = [0.25, 0.5, 0.75].iter().map(|f| point_segment_distance(self.point(a + (b - a) * f), pa, pb)).fold(0.0, f64::max);
        if deviation <= SAGITTA_MM * 1e-3 || depth >= MAX_SPLINE_DEPTH {
            out.push(pb);
            return out.len() <= MAX_POLYGON_VERTICES;
        }
        let m = (a + b) / 2.0;
        let pm = self.point(m);
        self.refine(a, pa, m, pm, depth + 1, out) && self.refine(m, pm, b, pb, depth + 1, out)
    }
}

/// Join open pieces end to end into closed loops: from each piece in drawing order, the chain
/// grows by the first remaining piece with an end within the tolerance of its end.
fn join(path: &Path, pieces: Vec<Piece>, loops: &mut Vec<Loop>, hint: &str) -> Result<(), InputError> {
    let tol = JOIN_TOLERANCE_MM * 1e-3;
    let cell = |p: P2| ((p.x / tol).floor() as i64, (p.y / tol).floor() as i64);
    // Each piece's two ends, by grid cell of the tolerance's size, in drawing order.
    let mut ends: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, p) in pieces.iter().enumerate() {
        ends.entry(cell(p.points[0])).or_default().push(i);
        let last = cell(p.points[p.points.len() - 1]);
        if last != cell(p.points[0]) {
            ends.entry(last).or_default().push(i);
        }
    }
    let mut used = vec![false; pieces.len()];
    for first in 0..pieces.len() {
        if used[first] {
            continue;
        }
        used[first] = true;
        let (origin, seq) = (&pieces[first].origin, pieces[first].seq);
        let mut chain = pieces[first].points.clone();
        loop {
            let (start, end) = (chain[0], chain[chain.len() - 1]);
            if chain.len() > 2 && (end - start).norm() <= tol {
                chain.pop();
                loops.push(Loop { shape: Shape::Polygon(Polygon::new(chain)), origin: origin.clone(), seq });
                break;
            }
            let (cx, cy) = cell(end);
            let meets = |k: usize| {
                let q = &pieces[k].points;
                (q[0] - end).norm() <= tol || (q[q.len() - 1] - end).norm() <= tol
            };
            let mut found: Option<usize> = None;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    let Some(list) = ends.get_mut(&(cx.saturating_add(dx), cy.saturating_add(dy))) else { continue };
                    list.retain(|&k| !used[k]);
                    if let Some(&k) = list.iter().find(|&&k| meets(k)) {
                        found = Some(found.map_or(k, |f| f.min(k)));
                    }
                }
            }
            let Some(k) = found else {
                return Err(InputError::Invalid {
                    at: Location { path: path.to_path_buf(), line: origin.line },
                    field: origin.field(),
                    problem: format!("the loop starting here is open: its end ({:.4}, {:.4}) mm meets no other entity", end.x * 1e3, end.y * 1e3),
                    expected: format!("closed loops (ends within {JOIN_TOLERANCE_MM} mm){hint}"),
                });
            };
            used[k] = true;
            let next = &pieces[k].points;
            if (next[0] - end).norm() <= tol {
                chain.extend(next.iter().skip(1));
            } else {
                chain.extend(next.iter().rev().skip(1));
            }
            if chain.len() > MAX_POLYGON_VERTICES + 1 {
                return Err(InputError::Invalid {
                    at: Location { path: path.to_path_buf(), line: origin.line },
                    field: origin.field(),
                    problem: format!("the loop starting here has more than {MAX_POLYGON_VERTICES} vertices"),
                    expected: format!("a loop of 3 to {MAX_POLYGON_VERTICES} vertices"),
                });
            }
        }
    }
    Ok(())
}

/// The frame model from the drawing's loops: the largest is the outline.
fn build(path: &Path, mut loops: Vec<Loop>, options: &DxfOptions, hint: &str) -> Result<FrameModel, InputError> {
    let invalid = |origin: Option<&Origin>, field: &str, problem: String, expected: String| InputError::Invalid {
        at: Location { path: path.to_path_buf(), line: origin.and_then(|o| o.line) },
        field: origin.map_or(field.to_string(), Origin::field),
        problem,
        expected,
    };
    for l in &loops {
        if let Shape::Polygon(p) = &l.shape {
            let o = Some(&l.origin);
            if p.points.len() < 3 || p.points.len() > MAX_POLYGON_VERTICES {
                return Err(invalid(o, "", format!("{} vertices", p.points.len()), format!("a loop of 3 to {MAX_POLYGON_VERTICES} vertices")));
            }
            if let Some((i, j)) = p.self_intersection() {
                return Err(invalid(o, "", format!("edges {i} and {j} cross"), "a simple loop".into()));
            }
            if p.area().abs() < 1e-12 {
                return Err(invalid(o, "", "the loop has no area".into(), "a loop enclosing an area".into()));
            }
        }
    }
    let Some(k) = (0..loops.len()).max_by(|&a, &b| loops[a].shape.area().total_cmp(&loops[b].shape.area())) else {
        return Err(invalid(None, "ENTITIES", "no closed loop in the drawing".into(), format!("a closed outline (LWPOLYLINE, POLYLINE, CIRCLE, or curves end to end){hint}")));
    };
    let outline = loops.swap_remove(k);
    loops.sort_by_key(|l| l.seq);
    if loops.len() > MAX_HOLES {
        return Err(invalid(None, "ENTITIES", format!("{} holes", loops.len()), format!("at most {MAX_HOLES} holes{hint}")));
    }
    // Frame-local like a TOML model: origin at the outline's centre, x along its length.
    let (lo, hi) = outline.shape.bounding_box();
    let mid = P2::from((lo.coords + hi.coords) / 2.0);
    let portrait = hi.y - lo.y > hi.x - lo.x;
    let local = |p: P2| if portrait { P2::new(p.y - mid.y, mid.x - p.x) } else { P2::from(p - mid) };
    let place = |s: &Shape| match s {
        Shape::Circle { center, radius } => Shape::Circle { center: local(*center), radius: *radius },
        Shape::Polygon(p) => Shape::Polygon(Polygon::new(p.points.iter().map(|&q| local(q)).collect()).counter_clockwise()),
        other => other.clone(),
    };
    let holes: Vec<Shape> = loops.iter().map(|l| place(&l.shape)).collect();
    let outline_shape = place(&outline.shape);
    let min_web = options.min_web_mm * 1e-3;
    check_webs(&SourceText { path, text: "" }, &outline_shape, &holes, min_web).map_err(|e| match e {
        // The check names holes by index; point at the hole's entity instead.
        InputError::Invalid { field, problem, expected, .. } => {
            let hole = field.strip_prefix("holes[").and_then(|r| r.split(']').next()).and_then(|i| i.parse::<usize>().ok());
            match hole.and_then(|i| loops.get(i)) {
                Some(l) => invalid(Some(&Origin { what: format!("{}, {field}", l.origin.what), ..l.origin.clone() }), "", problem, format!("{expected}{hint}")),
                None => invalid(None, &field, problem, format!("{expected}{hint}")),
            }
        }
        other => other,
    })?;
    Ok(FrameModel {
        name: path.file_stem().map_or_else(|| "dxf".to_string(), |s| s.to_string_lossy().into_owned()),
        source: path.to_path_buf(),
        thickness_m: options.thickness_mm * 1e-3,
        density_kg_m3: options.density_kg_m3,
        min_web_m: min_web,
        outline: outline_shape,
        holes,
    })
}
