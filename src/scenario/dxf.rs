//! DXF drawings as frame models: how a new frame model arrives from design.
//!
//! An ASCII DXF is a list of (group code, value) line pairs. The reader takes the `ENTITIES`
//! section's closed `LWPOLYLINE` / `POLYLINE` loops (bulges become arcs), `CIRCLE`s, and `ARC`s and
//! `LINE`s joined end to end into loops, in millimetres (or the unit `$INSUNITS` names). The
//! loop enclosing the largest area is the outline, every other loop a hole; the model is moved
//! to the outline's centre and turned so that x runs along its length. A drawing carries no
//! thickness, so [`DxfOptions`] supplies it. The model is validated like a TOML model (webs,
//! holes inside the outline); every error names the file and the line.

use std::f64::consts::TAU;
use std::path::Path;

use super::error::{InputError, Location, SourceText, read_text};
use super::frame_model::{DEFAULT_DENSITY_KG_M3, DEFAULT_MIN_WEB_MM, FrameModel, MAX_HOLES, MAX_POLYGON_VERTICES, check_webs, hole_problem, outline_extent_mm, outline_problem, DENSITY_RANGE_KG_M3, MIN_WEB_RANGE_MM, THICKNESS_RANGE_MM};
use crate::geom::{P2, Polygon, Shape, arc_segments};

/// Plate thickness assumed for a drawing when none is given, mm.
pub const DEFAULT_DXF_THICKNESS_MM: f64 = 1.5;
/// Chord error of tessellated arcs and bulges, mm.
const SAGITTA_MM: f64 = 1e-3;
/// Loop ends closer than this join, mm.
const JOIN_TOLERANCE_MM: f64 = 1e-3;
/// Entities that carry no outline geometry and are skipped.
const ANNOTATIONS: [&str; 10] = ["TEXT", "MTEXT", "DIMENSION", "POINT", "LEADER", "MLEADER", "HATCH", "ATTDEF", "VIEWPORT", "TOLERANCE"];

/// What a DXF drawing does not say about the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DxfOptions {
    /// Plate thickness, mm.
    pub thickness_mm: f64,
    /// Density, kg/m³.
    pub density_kg_m3: f64,
    /// Minimum web between holes and to the edge, mm.
    pub min_web_mm: f64,
}

impl Default for DxfOptions {
    fn default() -> Self {
        DxfOptions { thickness_mm: DEFAULT_DXF_THICKNESS_MM, density_kg_m3: DEFAULT_DENSITY_KG_M3, min_web_mm: DEFAULT_MIN_WEB_MM }
    }
}

/// Read a DXF drawing as a frame model named after the file's stem.
pub fn load(path: &Path, options: &DxfOptions) -> Result<FrameModel, InputError> {
    let text = read_text(path)?;
    parse(path, &text, options)
}

/// Parse DXF text as a frame model; `path` names it in errors and gives the model its name.
pub fn parse(path: &Path, text: &str, options: &DxfOptions) -> Result<FrameModel, InputError> {
    let reader = Reader { path, groups: groups(path, text)? };
    let ranges = [("thickness_mm", options.thickness_mm, THICKNESS_RANGE_MM), ("density_kg_m3", options.density_kg_m3, DENSITY_RANGE_KG_M3), ("min_web_mm", options.min_web_mm, MIN_WEB_RANGE_MM)];
    for (field, v, [lo, hi]) in ranges {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            return Err(reader.invalid(None, field, format!("{v} is not plausible"), format!("a number from {lo} to {hi}")));
        }
    }
    let (scale_mm, entities) = reader.sections()?;
    let mut loops = Vec::new();
    let mut pieces = Vec::new();
    for (index, e) in entities.iter().enumerate() {
        reader.entity(index, e, scale_mm, &mut loops, &mut pieces)?;
    }
    join(&reader, pieces, &mut loops)?;
    build(&reader, text, loops, options)
}

/// One group: its code, its value and the value's 1-based line.
#[derive(Debug, Clone, Copy)]
struct Group<'a> {
    code: i32,
    value: &'a str,
    line: usize,
}

/// An entity of the ENTITIES section: its type's group and the groups that follow it.
struct Entity<'a> {
    kind: Group<'a>,
    groups: &'a [Group<'a>],
}

/// A closed loop found in the drawing, in metres.
struct Loop {
    shape: Shape,
    line: usize,
    index: usize,
}

/// An open curve (ARC, LINE or open polyline) waiting to be joined, in metres.
struct Piece {
    points: Vec<P2>,
    line: usize,
    index: usize,
}

fn groups<'a>(path: &Path, text: &'a str) -> Result<Vec<Group<'a>>, InputError> {
    let mut lines: Vec<&str> = text.lines().map(str::trim).collect();
    while lines.last().is_some_and(|l| l.is_empty()) {
        lines.pop();
    }
    let syntax = |line: usize, message: String| InputError::Syntax { at: Location { path: path.to_path_buf(), line: Some(line) }, message };
    if lines.is_empty() {
        return Err(syntax(1, "the file is empty; expected an ASCII DXF drawing".into()));
    }
    if lines.len() % 2 == 1 {
        return Err(syntax(lines.len(), "the last group code has no value line".into()));
    }
    lines
        .chunks(2)
        .enumerate()
        .map(|(i, pair)| {
            let line = 2 * i + 1;
            let code = pair[0].parse::<i32>().map_err(|_| {
                syntax(line, format!("`{}` is not a group code; expected an integer (is this an ASCII DXF file?)", pair[0]))
            })?;
            Ok(Group { code, value: pair[1], line: line + 1 })
        })
        .collect()
}

/// The groups of one file, with the file for errors.
struct Reader<'a> {
    path: &'a Path,
    groups: Vec<Group<'a>>,
}

impl<'a> Reader<'a> {
    fn at(&self, line: Option<usize>) -> Location {
        Location { path: self.path.to_path_buf(), line }
    }

    fn invalid(&self, line: Option<usize>, field: impl Into<String>, problem: impl Into<String>, expected: impl Into<String>) -> InputError {
        InputError::Invalid { at: self.at(line), field: field.into(), problem: problem.into(), expected: expected.into() }
    }

    fn number(&self, g: &Group) -> Result<f64, InputError> {
        match g.value.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(InputError::Syntax {
                at: self.at(Some(g.line)),
                message: format!("`{}` is not a number (group code {}); expected a finite number", g.value, g.code),
            }),
        }
    }

    fn integer(&self, g: &Group) -> Result<i64, InputError> {
        g.value.parse::<i64>().map_err(|_| InputError::Syntax {
            at: self.at(Some(g.line)),
            message: format!("`{}` is not an integer (group code {}); expected an integer", g.value, g.code),
        })
    }

    /// The drawing unit in mm (from `$INSUNITS`) and the ENTITIES section's entities.
    fn sections(&'a self) -> Result<(f64, Vec<Entity<'a>>), InputError> {
        let g = &self.groups;
        let mut scale_mm = 1.0;
        let mut entities = None;
        let mut i = 0;
        while i < g.len() {
            if g[i].code == 0 && g[i].value == "EOF" {
                break;
            }
            if !(g[i].code == 0 && g[i].value == "SECTION") {
                return Err(InputError::Syntax {
                    at: self.at(Some(g[i].line)),
                    message: format!("`{}` where a SECTION should start; expected `0` / `SECTION`", g[i].value),
                });
            }
            let end = (i + 1..g.len()).find(|&j| g[j].code == 0 && g[j].value == "ENDSEC").ok_or_else(|| InputError::Syntax {
                at: self.at(Some(g[i].line)),
                message: "the SECTION has no ENDSEC".into(),
            })?;
            let body = &g[i + 1..end];
            match body.first().map(|n| (n.code, n.value)) {
                Some((2, "HEADER")) => scale_mm = self.units(body)?,
                Some((2, "ENTITIES")) => entities = Some(split_entities(&body[1..])),
                _ => {}
            }
            i = end + 1;
        }
        let entities = entities.ok_or_else(|| self.invalid(None, "ENTITIES", "the drawing has no ENTITIES section", "an ASCII DXF with an ENTITIES section"))?;
        Ok((scale_mm, entities))
    }

    /// `$INSUNITS` as millimetres per drawing unit (unitless drawings are taken as mm).
    fn units(&self, header: &[Group]) -> Result<f64, InputError> {
        let Some(k) = header.iter().position(|g| g.code == 9 && g.value == "$INSUNITS") else { return Ok(1.0) };
        let Some(g) = header.get(k + 1).filter(|g| g.code == 70) else { return Ok(1.0) };
        match self.integer(g)? {
            0 | 4 => Ok(1.0),
            1 => Ok(25.4),
            2 => Ok(304.8),
            5 => Ok(10.0),
            6 => Ok(1000.0),
            u => Err(self.invalid(Some(g.line), "$INSUNITS", format!("unit code {u}"), "0 (unitless: mm), 1 (in), 2 (ft), 4 (mm), 5 (cm) or 6 (m)")),
        }
    }

    /// The value of the first group with `code`, as a number.
    fn required(&self, e: &Entity, code: i32, what: &str) -> Result<f64, InputError> {
        match e.groups.iter().find(|g| g.code == code) {
            Some(g) => self.number(g),
            None => Err(self.invalid(Some(e.kind.line), e.kind.value, format!("no group {code} ({what})"), format!("a {} with its {what}", e.kind.value))),
        }
    }

    /// The flags (group 70) among `groups`, 0 when absent.
    fn flags(&self, groups: &[Group]) -> Result<i64, InputError> {
        groups.iter().find(|g| g.code == 70).map_or(Ok(0), |g| self.integer(g))
    }

    /// A polyline's vertices `(point, bulge)` from `groups`, a new vertex starting at each group
    /// that `starts` accepts.
    fn vertices(&self, index: usize, e: &Entity, groups: &[Group], starts: impl Fn(&Group) -> bool) -> Result<Vec<(P2, f64)>, InputError> {
        let field = || format!("entities[{index}] ({})", e.kind.value);
        let mut vertices: Vec<(P2, f64)> = Vec::new();
        for g in groups {
            if starts(g) {
                vertices.push((P2::new(f64::NAN, f64::NAN), 0.0));
            }
            if !matches!(g.code, 10 | 20 | 42) {
                continue;
            }
            let value = self.number(g)?;
            let Some(v) = vertices.last_mut() else {
                return Err(self.invalid(Some(g.line), field(), format!("group {} before any vertex", g.code), "vertices of groups 10 (x), 20 (y), 42 (bulge)"));
            };
            match g.code {
                10 => v.0.x = value,
                20 => v.0.y = value,
                _ => v.1 = value,
            }
        }
        if let Some(k) = vertices.iter().position(|(p, _)| p.x.is_nan() || p.y.is_nan()) {
            return Err(self.invalid(Some(e.kind.line), field(), format!("vertex {k} lacks x (group 10) or y (group 20)"), "both coordinates for every vertex"));
        }
        Ok(vertices)
    }

    /// Turn one entity into a loop or a piece (in metres); skip annotations.
    fn entity(&self, index: usize, e: &Entity, scale_mm: f64, loops: &mut Vec<Loop>, pieces: &mut Vec<Piece>) -> Result<(), InputError> {
        let m = scale_mm * 1e-3;
        let line = e.kind.line;
        let field = || format!("entities[{index}] ({})", e.kind.value);
        let positive = |v: f64, what: &str| {
            if v > 0.0 { Ok(v) } else { Err(self.invalid(Some(line), field(), format!("{what} {v} is not positive"), format!("a {what} > 0"))) }
        };
        match e.kind.value {
            "CIRCLE" => {
                let center = P2::new(self.required(e, 10, "centre x")?, self.required(e, 20, "centre y")?) * m;
                let radius = positive(self.required(e, 40, "radius")?, "radius")? * m;
                loops.push(Loop { shape: Shape::Circle { center, radius }, line, index });
            }
            "ARC" => {
                let c = P2::new(self.required(e, 10, "centre x")?, self.required(e, 20, "centre y")?);
                let r = positive(self.required(e, 40, "radius")?, "radius")?;
                let start = self.required(e, 50, "start angle")?.to_radians();
                let mut sweep = (self.required(e, 51, "end angle")?.to_radians() - start).rem_euclid(TAU);
                if sweep < 1e-12 {
                    sweep = TAU;
                }
                let n = arc_segments(r, sweep, SAGITTA_MM);
                let points = (0..=n).map(|k| polar(c, r, start + sweep * k as f64 / n as f64) * m).collect();
                pieces.push(Piece { points, line, index });
            }
            "LINE" => {
                let a = P2::new(self.required(e, 10, "start x")?, self.required(e, 20, "start y")?) * m;
                let b = P2::new(self.required(e, 11, "end x")?, self.required(e, 21, "end y")?) * m;
                pieces.push(Piece { points: vec![a, b], line, index });
            }
            "LWPOLYLINE" | "POLYLINE" => {
                // A POLYLINE's header (flags, an elevation point) precedes its VERTEX entities.
                let lw = e.kind.value == "LWPOLYLINE";
                let head = if lw { e.groups.len() } else { e.groups.iter().position(|g| g.code == 0).unwrap_or(e.groups.len()) };
                let flags = self.flags(&e.groups[..head])?;
                if flags & (16 | 64) != 0 {
                    return Err(self.invalid(Some(line), field(), "a polygon mesh or polyface", "a 2D polyline"));
                }
                let vertices = if lw {
                    self.vertices(index, e, e.groups, |g| g.code == 10)?
                } else {
                    self.vertices(index, e, &e.groups[head..], |g| g.code == 0 && g.value == "VERTEX")?
                };
                let closed = flags & 1 == 1;
                let points = polyline_points(&vertices, closed, m);
                if closed {
                    loops.push(Loop { shape: Shape::Polygon(Polygon::new(points)), line, index });
                } else {
                    pieces.push(Piece { points, line, index });
                }
            }
            "VERTEX" | "SEQEND" => {
                return Err(self.invalid(Some(line), field(), "a polyline part outside a POLYLINE", "POLYLINE, its VERTEX entities, then SEQEND"));
            }
            kind if ANNOTATIONS.contains(&kind) => {}
            kind => {
                return Err(self.invalid(
                    Some(line),
                    field(),
                    format!("unsupported entity {kind}"),
                    "LWPOLYLINE, POLYLINE, CIRCLE, ARC or LINE (explode blocks, convert splines and ellipses to polylines)",
                ));
            }
        }
        Ok(())
    }

}

/// A polyline's vertices `(point, bulge)` (drawing units) as points in metres (`m` per unit),
/// its bulges tessellated; a closed polyline's repeated first vertex is dropped.
fn polyline_points(vertices: &[(P2, f64)], closed: bool, m: f64) -> Vec<P2> {
    let n = vertices.len();
    let segments = if closed { n } else { n.saturating_sub(1) };
    let mut points = Vec::with_capacity(n);
    for i in 0..segments {
        let ((a, bulge), (b, _)) = (vertices[i], vertices[(i + 1) % n]);
        points.push(a * m);
        points.extend(bulge_points(a, b, bulge).into_iter().map(|p| p * m));
    }
    if closed {
        if points.len() > 1 && (points[0] - points[points.len() - 1]).norm() <= JOIN_TOLERANCE_MM * 1e-3 {
            points.pop();
        }
    } else if let Some((last, _)) = vertices.last() {
        points.push(last * m);
    }
    points
}

fn polar(c: P2, r: f64, a: f64) -> P2 {
    P2::new(c.x + r * a.cos(), c.y + r * a.sin())
}

/// The interior points of the arc from `a` to `b` with DXF bulge `bulge` (tan of a quarter of
/// the included angle, positive counter-clockwise), none for a straight segment.
fn bulge_points(a: P2, b: P2, bulge: f64) -> Vec<P2> {
    let chord = b - a;
    let d = chord.norm();
    if bulge.abs() < 1e-12 || d == 0.0 {
        return Vec::new();
    }
    let sweep = 4.0 * bulge.atan();
    let r = d * (1.0 + bulge * bulge) / (4.0 * bulge.abs());
    // The centre lies on the chord's left for a counter-clockwise arc.
    let left = nalgebra::Vector2::new(-chord.y, chord.x) / d;
    let center = P2::from((a.coords + b.coords) / 2.0) + left * (d / 2.0) * (1.0 - bulge * bulge) / (2.0 * bulge);
    let start = (a.y - center.y).atan2(a.x - center.x);
    let n = arc_segments(r, sweep.abs(), SAGITTA_MM);
    (1..n).map(|k| polar(center, r, start + sweep * k as f64 / n as f64)).collect()
}

/// The entities of an ENTITIES section body, with POLYLINE … VERTEX … SEQEND merged into one.
fn split_entities<'a>(body: &'a [Group<'a>]) -> Vec<Entity<'a>> {
    let starts: Vec<usize> = (0..body.len()).filter(|&i| body[i].code == 0).collect();
    let mut out = Vec::new();
    let mut k = 0;
    while k < starts.len() {
        let s = starts[k];
        let mut next = k + 1;
        if body[s].value == "POLYLINE" {
            while next < starts.len() && body[starts[next]].value == "VERTEX" {
                next += 1;
            }
            if next < starts.len() && body[starts[next]].value == "SEQEND" {
                next += 1;
            }
        }
        let end = starts.get(next).copied().unwrap_or(body.len());
        out.push(Entity { kind: body[s], groups: &body[s + 1..end] });
        k = next;
    }
    out
}

/// Join open pieces end to end into closed loops.
fn join(reader: &Reader, mut pieces: Vec<Piece>, loops: &mut Vec<Loop>) -> Result<(), InputError> {
    let tol = JOIN_TOLERANCE_MM * 1e-3;
    pieces.reverse();
    while let Some(first) = pieces.pop() {
        let (line, index) = (first.line, first.index);
        let mut chain = first.points;
        loop {
            let (start, end) = (chain[0], chain[chain.len() - 1]);
            if chain.len() > 2 && (end - start).norm() <= tol {
                chain.pop();
                loops.push(Loop { shape: Shape::Polygon(Polygon::new(chain)), line, index });
                break;
            }
            let found = pieces.iter().position(|p| (p.points[0] - end).norm() <= tol || (p.points[p.points.len() - 1] - end).norm() <= tol);
            let Some(k) = found else {
                return Err(reader.invalid(
                    Some(line),
                    format!("entities[{index}]"),
                    format!("the loop starting here is open: its end ({:.4}, {:.4}) mm meets no other entity", end.x * 1e3, end.y * 1e3),
                    format!("closed loops (ends within {JOIN_TOLERANCE_MM} mm)"),
                ));
            };
            let mut next = pieces.remove(k).points;
            if (next[0] - end).norm() > tol {
                next.reverse();
            }
            chain.extend(next.into_iter().skip(1));
        }
    }
    Ok(())
}

/// The frame model from the drawing's loops: the largest is the outline.
fn build(reader: &Reader, text: &str, mut loops: Vec<Loop>, options: &DxfOptions) -> Result<FrameModel, InputError> {
    for l in &loops {
        if let Shape::Polygon(p) = &l.shape {
            let field = format!("entities[{}]", l.index);
            if p.points.len() < 3 || p.points.len() > MAX_POLYGON_VERTICES {
                return Err(reader.invalid(Some(l.line), field, format!("{} vertices", p.points.len()), format!("a loop of 3 to {MAX_POLYGON_VERTICES} vertices")));
            }
            if let Some((i, j)) = p.self_intersection() {
                return Err(reader.invalid(Some(l.line), field, format!("edges {i} and {j} cross"), "a simple loop"));
            }
            if p.area().abs() < 1e-12 {
                return Err(reader.invalid(Some(l.line), field, "the loop has no area", "a loop enclosing an area"));
            }
        }
    }
    let Some(k) = (0..loops.len()).max_by(|&a, &b| loops[a].shape.area().total_cmp(&loops[b].shape.area())) else {
        return Err(reader.invalid(None, "ENTITIES", "no closed loop in the drawing", "a closed outline (LWPOLYLINE, POLYLINE, CIRCLE, or ARCs and LINEs end to end)"));
    };
    let outline = loops.swap_remove(k);
    loops.sort_by_key(|l| l.index);
    if loops.len() > MAX_HOLES {
        return Err(reader.invalid(None, "ENTITIES", format!("{} holes", loops.len()), format!("at most {MAX_HOLES} holes")));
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
    if let Some((problem, expected)) = outline_problem(outline_extent_mm(&outline_shape)) {
        return Err(reader.invalid(Some(outline.line), format!("entities[{}] (the outline)", outline.index), problem, expected));
    }
    for (l, hole) in loops.iter().zip(&holes) {
        if let Some((problem, expected)) = hole_problem(hole) {
            return Err(reader.invalid(Some(l.line), format!("entities[{}] (a hole)", l.index), problem, expected));
        }
    }
    let min_web = options.min_web_mm * 1e-3;
    check_webs(&SourceText { path: reader.path, text }, &outline_shape, &holes, min_web).map_err(|e| match e {
        // The check names holes by index; point at the hole's entity instead.
        InputError::Invalid { field, problem, expected, .. } => {
            let hole = field.strip_prefix("holes[").and_then(|r| r.split(']').next()).and_then(|i| i.parse::<usize>().ok());
            let line = hole.and_then(|i| loops.get(i)).map(|l| l.line);
            let entity = hole.and_then(|i| loops.get(i)).map_or(field.clone(), |l| format!("entities[{}] ({field})", l.index));
            reader.invalid(line, entity, problem, expected)
        }
        other => other,
    })?;
    Ok(FrameModel {
        name: reader.path.file_stem().map_or_else(|| "dxf".to_string(), |s| s.to_string_lossy().into_owned()),
        source: reader.path.to_path_buf(),
        thickness_m: options.thickness_mm * 1e-3,
        density_kg_m3: options.density_kg_m3,
        min_web_m: min_web,
        outline: outline_shape,
        holes,
    })
}
