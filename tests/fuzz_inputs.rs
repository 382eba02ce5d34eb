//! Fuzzing (property-based, proptest) of every parser and entry point that takes a user's bytes:
//! frame-model TOML, scenario TOML and `--set` values, DXF drawings (ASCII and binary), the
//! calibration CSV, the PNG and template inputs of `analyze`/`locate`, and a sweep directory's
//! `trials.jsonl`/`sweep.json` for merge, resume and report.
//!
//! Inputs are generated from valid files (the shipped frame models, scenarios, fixture drawings,
//! calibration table, rendered frames, a real sweep) mutated field by field — a value replaced by a
//! hostile one (NaN, inf, huge, negative, empty, another type), a key removed or added, a DXF group
//! replaced, deleted, duplicated or invented, a PNG header field changed with its checksum fixed, a
//! record torn — and byte by byte. Every case runs on a thread of its own with a time and a heap
//! limit (`fuzz_common`): zero panics, zero hangs, bounded memory; an error must name its file.
//!
//! CI runs the case counts below (about a minute on 2 cores); a longer run sets `PROPTEST_CASES`
//! (see docs/sweeps.md): `PROPTEST_CASES=20000 cargo test --release --test fuzz_inputs`.

mod fuzz_common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use celltwin::calib::{OutlierRule, fit_nine_point, parse_pairs_csv};
use celltwin::scenario::dxf::{DxfOptions, parse_bytes};
use celltwin::scenario::{FrameModel, Scenario};
use celltwin::sweep::{self, Axis, Plan, RunnerError, ScenarioSource, Shard, SweepOptions, TrialOutcome, TrialRunner, files};
use celltwin::vision::{self, LocateParams, OfflineParams, Template};
use fuzz_common::*;
use proptest::prelude::*;

#[global_allocator]
static HEAP: CountingHeap = CountingHeap;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read_dir_files(dir: &Path, ext: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    out.sort();
    out
}

/// Fail the case with `r`'s error (a panic, a hang), else give its value.
fn finished<T>(r: Result<Bounded<T>, String>) -> Result<T, TestCaseError> {
    r.map(|b| b.value).map_err(TestCaseError::fail)
}

// ---------------------------------------------------------------------------------------------
// Field-by-field mutation of TOML and JSON documents.

/// A hostile TOML value.
fn hostile_toml() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), Just(1e308), Just(-1e308), Just(0.0), Just(-1.0), Just(1e-300), -1e4..1e4f64].prop_map(toml::Value::Float),
        prop_oneof![Just(i64::MAX), Just(i64::MIN), Just(0i64), Just(-1), Just(u32::MAX as i64 + 1), 0..10_000i64].prop_map(toml::Value::Integer),
        "[a-zA-Z0-9_./<>&\" -]{0,16}".prop_map(toml::Value::String),
        any::<bool>().prop_map(toml::Value::Boolean),
        Just(toml::Value::Array(Vec::new())),
        Just(toml::Value::Table(toml::Table::new())),
        // A long array of pairs: polygons past their limits, many holes.
        (1usize..6000).prop_map(|n| toml::Value::Array((0..n).map(|i| toml::Value::Array(vec![toml::Value::Float((i as f64 * 0.37).sin() * 50.0), toml::Value::Float((i as f64 * 0.23).cos() * 30.0)])).collect())),
    ]
}

/// What one duplication may add to a document, bytes of TOML.
const MAX_GROWTH_BYTES: usize = 1 << 20;

/// One change to a TOML document, at its `pick`-th leaf (modulo the number of leaves).
#[derive(Debug, Clone)]
enum TomlMutation {
    Replace(usize, toml::Value),
    Remove(usize),
    AddUnknownKey(usize),
    /// Repeat an array of tables' element (another hole, another procedure).
    DuplicateElement(usize, usize),
}

fn toml_mutation() -> impl Strategy<Value = TomlMutation> {
    prop_oneof![
        4 => (any::<usize>(), hostile_toml()).prop_map(|(k, v)| TomlMutation::Replace(k, v)),
        1 => any::<usize>().prop_map(TomlMutation::Remove),
        1 => any::<usize>().prop_map(TomlMutation::AddUnknownKey),
        1 => (any::<usize>(), 1usize..600).prop_map(|(k, n)| TomlMutation::DuplicateElement(k, n)),
    ]
}

/// The paths of a document's leaves (and of its arrays), depth first.
fn toml_leaves(v: &toml::Value, path: &mut Vec<TomlStep>, out: &mut Vec<Vec<TomlStep>>) {
    match v {
        toml::Value::Table(t) => {
            for (k, child) in t {
                path.push(TomlStep::Key(k.clone()));
                toml_leaves(child, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) => {
            out.push(path.clone());
            for (i, child) in a.iter().enumerate().take(8) {
                path.push(TomlStep::Index(i));
                toml_leaves(child, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

#[derive(Debug, Clone)]
enum TomlStep {
    Key(String),
    Index(usize),
}

fn toml_at<'a>(v: &'a mut toml::Value, path: &[TomlStep]) -> Option<&'a mut toml::Value> {
    path.iter().try_fold(v, |v, step| match (v, step) {
        (toml::Value::Table(t), TomlStep::Key(k)) => t.get_mut(k),
        (toml::Value::Array(a), TomlStep::Index(i)) => a.get_mut(*i),
        _ => None,
    })
}

/// Apply `m` to the TOML text `text` (which must parse), giving new text.
fn mutate_toml(text: &str, mutations: &[TomlMutation]) -> String {
    let mut doc = toml::Value::Table(toml::from_str::<toml::Table>(text).unwrap());
    for m in mutations {
        let mut leaves = Vec::new();
        toml_leaves(&doc, &mut Vec::new(), &mut leaves);
        if leaves.is_empty() {
            continue;
        }
        let pick = |k: usize| leaves[k % leaves.len()].clone();
        match m {
            TomlMutation::Replace(k, v) => {
                if let Some(slot) = toml_at(&mut doc, &pick(*k)) {
                    *slot = v.clone();
                }
            }
            TomlMutation::Remove(k) | TomlMutation::AddUnknownKey(k) => {
                let path = pick(*k);
                let Some((last, parent)) = path.split_last() else { continue };
                match (toml_at(&mut doc, parent), last, m) {
                    (Some(toml::Value::Table(t)), TomlStep::Key(key), TomlMutation::Remove(_)) => {
                        t.remove(key);
                    }
                    (Some(toml::Value::Array(a)), TomlStep::Index(i), TomlMutation::Remove(_)) if *i < a.len() => {
                        a.remove(*i);
                    }
                    (Some(toml::Value::Table(t)), _, TomlMutation::AddUnknownKey(_)) => {
                        t.insert("unknown_key_mm".into(), toml::Value::Float(1.0));
                    }
                    _ => {}
                }
            }
            TomlMutation::DuplicateElement(k, n) => {
                let path = pick(*k);
                if let Some(toml::Value::Array(a)) = toml_at(&mut doc, &path)
                    && let Some(first) = a.first().cloned()
                {
                    // Keep a case's file within a few MB (the readers' memory grows with it).
                    let n = (*n).min(MAX_GROWTH_BYTES / first.to_string().len().max(1));
                    a.extend(std::iter::repeat_n(first, n));
                }
            }
        }
    }
    toml::to_string(&doc).unwrap_or_default()
}

/// A text input: the valid file mutated field by field, or byte by byte.
#[derive(Debug, Clone)]
enum TextMutations {
    Fields(Vec<TomlMutation>),
    Bytes(Vec<ByteMutation>),
}

fn text_mutations() -> impl Strategy<Value = TextMutations> {
    prop_oneof![
        3 => prop::collection::vec(toml_mutation(), 1..4).prop_map(TextMutations::Fields),
        1 => prop::collection::vec(byte_mutation(), 1..4).prop_map(TextMutations::Bytes),
    ]
}

fn apply_text(text: &str, m: &TextMutations) -> String {
    match m {
        TextMutations::Fields(f) => mutate_toml(text, f),
        TextMutations::Bytes(b) => {
            let mut bytes = text.as_bytes().to_vec();
            for m in b {
                mutate_bytes(&mut bytes, m);
            }
            String::from_utf8_lossy(&bytes).into_owned()
        }
    }
}

/// Every error of a scenario or frame-model file names it.
fn names_file(e: &celltwin::scenario::InputError, file: &str) -> Result<(), TestCaseError> {
    let message = e.to_string();
    prop_assert!(message.contains(file) || message.contains(".dxf") || message.contains("assets"), "the error does not name {file}: {message}");
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Frame-model TOML.

fn frame_seeds() -> &'static Vec<(PathBuf, String)> {
    static S: OnceLock<Vec<(PathBuf, String)>> = OnceLock::new();
    S.get_or_init(|| {
        let mut seeds: Vec<(PathBuf, String)> = read_dir_files(&root().join("assets/frames"), "toml").into_iter().map(|(p, b)| (p, String::from_utf8(b).unwrap())).collect();
        // A frame model that names a drawing and its layers.
        let reference = root().join("tests/fixtures/dxf/titleblock-part.toml");
        seeds.push((reference.clone(), std::fs::read_to_string(reference).unwrap()));
        seeds
    })
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn frame_model_toml_gives_a_model_or_an_error_naming_the_file(seed in any::<usize>(), m in text_mutations()) {
        let (path, text) = &frame_seeds()[seed % frame_seeds().len()];
        let (path, text) = (path.clone(), apply_text(text, &m));
        let result = finished(bounded(move || FrameModel::parse(&path, &text).map(|m| (m.holes.len(), m.thickness_m, m.material_area_m2()))))?;
        match result {
            Ok((holes, thickness, area)) => {
                prop_assert!(holes <= 500 && thickness.is_finite() && thickness > 0.0 && area.is_finite() && area > 0.0, "{holes} holes, {thickness} m, {area} m²");
            }
            Err(e) => names_file(&e, ".toml")?,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Scenario TOML and `--set` values.

fn scenario_seeds() -> &'static Vec<(PathBuf, String)> {
    static S: OnceLock<Vec<(PathBuf, String)>> = OnceLock::new();
    S.get_or_init(|| read_dir_files(&root().join("scenarios"), "toml").into_iter().map(|(p, b)| (p, String::from_utf8(b).unwrap())).collect())
}

/// The dotted keys of the default scenario's numbers, strings and booleans (what `--set` takes).
fn scenario_keys() -> &'static Vec<String> {
    static K: OnceLock<Vec<String>> = OnceLock::new();
    K.get_or_init(|| {
        let doc = toml::Value::Table(toml::from_str(&std::fs::read_to_string(root().join("scenarios/default.toml")).unwrap()).unwrap());
        let mut leaves = Vec::new();
        toml_leaves(&doc, &mut Vec::new(), &mut leaves);
        leaves
            .iter()
            .filter(|p| p.iter().all(|s| matches!(s, TomlStep::Key(_))))
            .map(|p| p.iter().map(|s| if let TomlStep::Key(k) = s { k.as_str() } else { "" }).collect::<Vec<_>>().join("."))
            .collect()
    })
}

/// A `--set` argument: a real key (or a mangled one) and hostile values.
fn set_arg() -> impl Strategy<Value = String> {
    (any::<usize>(), prop::collection::vec(hostile_number(), 0..4), prop::bool::weighted(0.1), prop::bool::weighted(0.1)).prop_map(|(k, values, mangle, no_equals)| {
        let keys = scenario_keys();
        let mut key = keys[k % keys.len()].clone();
        if mangle {
            key.push('x');
        }
        if no_equals { key } else { format!("{key}={}", values.join(",")) }
    })
}

proptest! {
    #![proptest_config(config(96))]

    #[test]
    fn scenario_toml_gives_a_scenario_or_an_error_naming_the_file(seed in any::<usize>(), m in text_mutations()) {
        let (path, text) = &scenario_seeds()[seed % scenario_seeds().len()];
        let (path, text) = (path.clone(), apply_text(text, &m));
        let base = root().join("scenarios");
        let result = finished(bounded(move || Scenario::parse(&path, &text, &base).map(|s| s.frames.len())))?;
        if let Err(e) = result {
            names_file(&e, ".toml")?;
        }
    }

    #[test]
    fn set_values_give_a_plan_or_an_error(seed in any::<usize>(), sets in prop::collection::vec(set_arg(), 0..4), seeds in 0u32..4) {
        let (path, _) = &scenario_seeds()[seed % scenario_seeds().len()];
        let path = path.clone();
        let result = finished(bounded(move || -> Result<usize, String> {
            let source = ScenarioSource::read(&path).map_err(|e| e.to_string())?;
            let axes = sets.iter().map(|s| s.parse::<Axis>()).collect::<Result<Vec<_>, _>>().map_err(|e| e.to_string())?;
            let plan = Plan::new(vec![source], axes, seeds).map_err(|e| e.to_string())?;
            plan.scenarios().map(|s| s.len()).map_err(|e| e.to_string())
        }))?;
        if let Err(e) = result {
            prop_assert!(!e.is_empty());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// DXF drawings.

fn dxf_seeds() -> &'static Vec<(PathBuf, Vec<u8>)> {
    static S: OnceLock<Vec<(PathBuf, Vec<u8>)>> = OnceLock::new();
    S.get_or_init(|| read_dir_files(&root().join("tests/fixtures/dxf"), "dxf"))
}

/// One change to an ASCII DXF drawing, at its `pick`-th group.
#[derive(Debug, Clone)]
enum GroupMutation {
    Value(usize, String),
    Code(usize, i32),
    Delete(usize),
    Duplicate(usize),
    /// A new entity of a type, with groups of hostile values.
    Entity(usize, &'static str, Vec<(i32, String)>),
    /// Cut the file after a group.
    Truncate(usize),
}

const ENTITY_TYPES: [&str; 14] = ["LINE", "ARC", "CIRCLE", "ELLIPSE", "SPLINE", "LWPOLYLINE", "POLYLINE", "VERTEX", "SEQEND", "INSERT", "TEXT", "SOLID", "HATCH", "DIMENSION"];
const GROUP_CODES: [i32; 24] = [2, 8, 10, 20, 30, 11, 21, 40, 41, 42, 43, 44, 45, 50, 51, 70, 71, 72, 73, 74, 90, 210, 220, 230];

fn group_mutation() -> impl Strategy<Value = GroupMutation> {
    let hostile_group = (prop::sample::select(&GROUP_CODES[..]), prop_oneof![hostile_number(), Just("0".to_string()), Just("SCREW".to_string()), Just("PART".to_string())]);
    prop_oneof![
        4 => (any::<usize>(), hostile_number()).prop_map(|(k, v)| GroupMutation::Value(k, v)),
        1 => (any::<usize>(), -10i32..1100).prop_map(|(k, c)| GroupMutation::Code(k, c)),
        1 => any::<usize>().prop_map(GroupMutation::Delete),
        1 => any::<usize>().prop_map(GroupMutation::Duplicate),
        2 => (any::<usize>(), prop::sample::select(&ENTITY_TYPES[..]), prop::collection::vec(hostile_group, 0..24)).prop_map(|(k, t, g)| GroupMutation::Entity(k, t, g)),
        1 => any::<usize>().prop_map(GroupMutation::Truncate),
    ]
}

fn mutate_dxf(bytes: &[u8], mutations: &[GroupMutation]) -> Vec<u8> {
    let text = String::from_utf8_lossy(bytes);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for m in mutations {
        let pairs = lines.len() / 2;
        if pairs == 0 {
            break;
        }
        let at = |k: usize| 2 * (k % pairs);
        match m {
            GroupMutation::Value(k, v) => lines[at(*k) + 1] = v.clone(),
            GroupMutation::Code(k, c) => lines[at(*k)] = c.to_string(),
            GroupMutation::Delete(k) => {
                let i = at(*k);
                lines.drain(i..i + 2);
            }
            GroupMutation::Duplicate(k) => {
                let i = at(*k);
                let pair = lines[i..i + 2].to_vec();
                lines.splice(i..i, pair);
            }
            GroupMutation::Entity(k, kind, groups) => {
                let i = at(*k);
                let mut new = vec!["0".to_string(), kind.to_string()];
                for (c, v) in groups {
                    new.push(c.to_string());
                    new.push(v.clone());
                }
                lines.splice(i..i, new);
            }
            GroupMutation::Truncate(k) => lines.truncate(at(*k)),
        }
    }
    (lines.join("\r\n") + "\r\n").into_bytes()
}

#[derive(Debug, Clone)]
enum DxfMutations {
    Groups(Vec<GroupMutation>),
    Bytes(Vec<ByteMutation>),
}

fn dxf_mutations() -> impl Strategy<Value = DxfMutations> {
    prop_oneof![
        3 => prop::collection::vec(group_mutation(), 1..5).prop_map(DxfMutations::Groups),
        1 => prop::collection::vec(byte_mutation(), 1..5).prop_map(DxfMutations::Bytes),
    ]
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn dxf_gives_a_model_or_an_error_naming_the_file(seed in any::<usize>(), m in dxf_mutations(), layers in prop::sample::select(vec![vec![], vec!["PART"], vec!["0"], vec!["nope"]])) {
        let (path, bytes) = &dxf_seeds()[seed % dxf_seeds().len()];
        let binary = bytes.starts_with(b"AutoCAD Binary DXF");
        let bytes = match &m {
            DxfMutations::Groups(g) if !binary => mutate_dxf(bytes, g),
            DxfMutations::Groups(_) => bytes.clone(),
            DxfMutations::Bytes(b) => {
                let mut bytes = bytes.clone();
                for m in b {
                    mutate_bytes(&mut bytes, m);
                }
                bytes
            }
        };
        let path = path.clone();
        let options = DxfOptions { layers: layers.iter().map(|l| l.to_string()).collect(), ..DxfOptions::default() };
        let result = finished(bounded(move || parse_bytes(&path, &bytes, &options).map(|m| (m.holes.len(), m.material_area_m2()))))?;
        match result {
            Ok((holes, area)) => prop_assert!(holes <= 500 && area.is_finite() && area > 0.0),
            Err(e) => names_file(&e, ".dxf")?,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The calibration CSV.

#[derive(Debug, Clone)]
enum CsvMutation {
    Cell(usize, usize, String),
    Row(usize, String),
    DropLine(usize),
}

fn csv_mutation() -> impl Strategy<Value = CsvMutation> {
    prop_oneof![
        4 => (any::<usize>(), 0usize..5, hostile_number()).prop_map(|(r, c, v)| CsvMutation::Cell(r, c, v)),
        1 => (any::<usize>(), "[0-9a-z,.# \u{feff}-]{0,30}").prop_map(|(r, v)| CsvMutation::Row(r, v)),
        1 => any::<usize>().prop_map(CsvMutation::DropLine),
    ]
}

proptest! {
    #![proptest_config(config(512))]

    #[test]
    fn calibration_csv_gives_a_fit_or_an_error_naming_the_file(m in prop::collection::vec(csv_mutation(), 1..5), bytes in prop::collection::vec(byte_mutation(), 0..2)) {
        let path = root().join("assets/calib/table9.csv");
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        for m in &m {
            let n = lines.len().max(1);
            match m {
                CsvMutation::Cell(r, c, v) => {
                    if let Some(line) = lines.get_mut(r % n) {
                        let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
                        if *c < cells.len() { cells[*c] = v.clone() } else { cells.push(v.clone()) }
                        *line = cells.join(",");
                    }
                }
                CsvMutation::Row(r, v) => lines.insert(r % n, v.clone()),
                CsvMutation::DropLine(r) => {
                    if !lines.is_empty() {
                        lines.remove(r % n);
                    }
                }
            }
        }
        let mut raw = lines.join("\n").into_bytes();
        for b in &bytes {
            mutate_bytes(&mut raw, b);
        }
        let text = String::from_utf8_lossy(&raw).into_owned();
        let result = finished(bounded(move || -> Result<(f64, f64), String> {
            let pairs = parse_pairs_csv(&text, &path).map_err(|e| e.to_string())?;
            let fit = fit_nine_point(&pairs, &OutlierRule::default()).map_err(|e| e.to_string())?;
            Ok((fit.rms_mm, fit.max_mm))
        }))?;
        match result {
            Ok((rms, max)) => prop_assert!(rms.is_finite() && max.is_finite()),
            Err(e) => prop_assert!(!e.is_empty()),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// PNG input of `analyze` and `locate`, and `locate`'s template.

/// Rendered frames (an online view, an offline view scaled down) and small images of other pixel
/// formats, as PNG bytes; and a template made from the offline analysis.
fn png_seeds() -> &'static (Vec<Vec<u8>>, Template) {
    static S: OnceLock<(Vec<Vec<u8>>, Template)> = OnceLock::new();
    S.get_or_init(|| {
        use celltwin::vision::synth::{OFFLINE_MM_PER_PX, ONLINE_MM_PER_PX, offline_scene, online_scene};
        let encode = |img: image::DynamicImage| {
            let mut png = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
            png
        };
        let offline = offline_scene([1296.0, 972.0], -4.0, 0.0, 77).render();
        let template = Template::from_outline(&vision::analyze(&offline, &OfflineParams::default()).unwrap().outline, OFFLINE_MM_PER_PX, ONLINE_MM_PER_PX, 900.0).unwrap();
        let online = online_scene([500.3, 380.7], 5.0, 0.0, 1).render();
        let small = image::imageops::resize(&offline, 648, 486, image::imageops::FilterType::Triangle);
        let rgba = image::DynamicImage::ImageRgba8(image::RgbaImage::from_fn(40, 30, |u, v| image::Rgba([(u * 6) as u8, (v * 8) as u8, 128, 200])));
        let gray16 = image::DynamicImage::ImageLuma16(image::ImageBuffer::from_fn(33, 17, |u, v| image::Luma([(u * 2000 + v * 300) as u16])));
        let seeds = vec![encode(online.into()), encode(small.into()), encode(rgba), encode(gray16)];
        (seeds, template)
    })
}

/// The online view of [`png_seeds`] as a PNG file, for the command line.
fn online_png() -> &'static Path {
    static P: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, path) = P.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("online.png");
        std::fs::write(&path, &png_seeds().0[0]).unwrap();
        (dir, path)
    });
    path
}

/// One change to a PNG: a field of its header (with the checksum fixed so that a decoder
/// believes it), or bytes.
#[derive(Debug, Clone)]
enum PngMutation {
    Width(u32),
    Height(u32),
    BitDepth(u8),
    ColorType(u8),
    Bytes(ByteMutation),
}

fn png_mutation() -> impl Strategy<Value = PngMutation> {
    let dims = prop_oneof![Just(0u32), Just(1), Just(60_000), Just(u32::MAX), Just(0x7FFF_FFFF), 1u32..4000];
    prop_oneof![
        1 => dims.clone().prop_map(PngMutation::Width),
        1 => dims.prop_map(PngMutation::Height),
        1 => prop::sample::select(vec![0u8, 1, 2, 4, 8, 16, 32]).prop_map(PngMutation::BitDepth),
        1 => prop::sample::select(vec![0u8, 1, 2, 3, 4, 6, 7]).prop_map(PngMutation::ColorType),
        3 => byte_mutation().prop_map(PngMutation::Bytes),
    ]
}

/// CRC-32 (ISO-HDLC) of PNG chunks.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

fn mutate_png(png: &mut Vec<u8>, m: &PngMutation) {
    // The IHDR chunk: 8 signature bytes, length, "IHDR", 13 data bytes, CRC.
    let header = png.len() >= 33 && &png[12..16] == b"IHDR";
    let mut set = |offset: usize, data: &[u8]| {
        if header {
            png[offset..offset + data.len()].copy_from_slice(data);
            let crc = crc32(&png[12..29]);
            png[29..33].copy_from_slice(&crc.to_be_bytes());
        }
    };
    match m {
        PngMutation::Width(w) => set(16, &w.to_be_bytes()),
        PngMutation::Height(h) => set(20, &h.to_be_bytes()),
        PngMutation::BitDepth(d) => set(24, &[*d]),
        PngMutation::ColorType(c) => set(25, &[*c]),
        PngMutation::Bytes(b) => mutate_bytes(png, b),
    }
}

proptest! {
    #![proptest_config(config(48))]

    #[test]
    fn png_input_gives_a_measurement_or_an_error(seed in any::<usize>(), m in prop::collection::vec(png_mutation(), 0..3)) {
        let (seeds, template) = png_seeds();
        let mut png = seeds[seed % seeds.len()].clone();
        for m in &m {
            mutate_png(&mut png, m);
        }
        let template = template.clone();
        let result = finished(bounded(move || -> Result<(), String> {
            let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
            let path = dir.path().join("photo.png");
            std::fs::write(&path, &png).map_err(|e| e.to_string())?;
            let img = vision::load_gray(&path).map_err(|e| e.to_string())?;
            let analysis = vision::analyze(&img, &OfflineParams::default()).map(|_| ()).map_err(|e| e.to_string());
            let location = vision::locate(&img, &template, &LocateParams::default()).map(|_| ()).map_err(|e| e.to_string());
            analysis.and(location)
        }))?;
        if let Err(e) = result {
            prop_assert!(!e.is_empty());
        }
    }

    #[test]
    fn locate_template_json_gives_a_template_or_an_error(m in prop::collection::vec(json_mutation(), 1..4), bytes in prop::collection::vec(byte_mutation(), 0..2)) {
        let (_, template) = png_seeds();
        let mut doc = serde_json::to_value(template).unwrap();
        for m in &m {
            mutate_json(&mut doc, m);
        }
        let mut raw = serde_json::to_vec(&doc).unwrap();
        for b in &bytes {
            mutate_bytes(&mut raw, b);
        }
        // Through `celltwin locate` itself: the command guards what the library does not yet.
        let image = online_png();
        let result = finished(bounded(move || -> std::io::Result<(Option<i32>, String)> {
            let dir = tempfile::tempdir()?;
            let path = dir.path().join("template.json");
            std::fs::write(&path, &raw)?;
            let out = std::process::Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("locate").arg("--image").arg(image).arg("--template").arg(&path).output()?;
            Ok((out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned()))
        }))?;
        let (code, stderr) = result.map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(matches!(code, Some(0 | 2)) && !stderr.contains("panicked"), "exit {code:?}: {stderr}");
        if code == Some(2) {
            prop_assert!(stderr.contains("template.json") || stderr.contains("not found") || stderr.contains("frame"), "{stderr}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// JSON documents (templates, sweep manifests and records), field by field.

/// A hostile JSON value.
fn hostile_json() -> impl Strategy<Value = serde_json::Value> {
    use serde_json::{Value, json};
    prop_oneof![
        Just(Value::Null),
        Just(json!(-1)),
        Just(json!(0)),
        Just(json!(u64::MAX)),
        Just(json!(i64::MIN)),
        Just(json!(1e308)),
        Just(json!(-1e308)),
        Just(json!(0.5)),
        Just(json!("")),
        Just(json!("x")),
        Just(json!(true)),
        Just(json!([])),
        Just(json!({})),
        (0u64..1000).prop_map(|v| json!(v)),
    ]
}

#[derive(Debug, Clone)]
enum JsonMutation {
    Replace(usize, serde_json::Value),
    Remove(usize),
}

fn json_mutation() -> impl Strategy<Value = JsonMutation> {
    prop_oneof![
        4 => (any::<usize>(), hostile_json()).prop_map(|(k, v)| JsonMutation::Replace(k, v)),
        1 => any::<usize>().prop_map(JsonMutation::Remove),
    ]
}

/// The JSON pointers of a document's values (arrays: the first few elements).
fn json_pointers(v: &serde_json::Value, at: String, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Object(o) => {
            for (k, child) in o {
                let p = format!("{at}/{}", k.replace('~', "~0").replace('/', "~1"));
                out.push(p.clone());
                json_pointers(child, p, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, child) in a.iter().enumerate().take(6) {
                let p = format!("{at}/{i}");
                out.push(p.clone());
                json_pointers(child, p, out);
            }
        }
        _ => {}
    }
}

fn mutate_json(doc: &mut serde_json::Value, m: &JsonMutation) {
    let mut pointers = Vec::new();
    json_pointers(doc, String::new(), &mut pointers);
    if pointers.is_empty() {
        return;
    }
    match m {
        JsonMutation::Replace(k, v) => {
            if let Some(slot) = doc.pointer_mut(&pointers[k % pointers.len()]) {
                *slot = v.clone();
            }
        }
        JsonMutation::Remove(k) => {
            let p = &pointers[k % pointers.len()];
            let (parent, key) = p.rsplit_once('/').unwrap();
            match doc.pointer_mut(parent) {
                Some(serde_json::Value::Object(o)) => {
                    o.remove(&key.replace("~1", "/").replace("~0", "~"));
                }
                Some(serde_json::Value::Array(a)) => {
                    if let Ok(i) = key.parse::<usize>()
                        && i < a.len()
                    {
                        a.remove(i);
                    }
                }
                _ => {}
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// A sweep directory for merge, resume and report.

/// A runner that needs no closed loop: trial k fails when k is a multiple of 3.
struct EveryThirdFails;

impl TrialRunner for EveryThirdFails {
    type Prepared = ();

    fn prepare(&self, _: &Scenario) -> Result<(), RunnerError> {
        Ok(())
    }

    fn run(&self, _: &(), trial: u64) -> Result<TrialOutcome, RunnerError> {
        let failed = trial % 3 == 0;
        Ok(TrialOutcome {
            success: !failed,
            failure: failed.then(|| "not_located".to_string()),
            cause: failed.then(|| "no outline".to_string()),
            place_error_mm_x: Some(0.01 * trial as f64),
            place_error_mm_y: Some(-0.02),
            place_error_deg: Some(0.1),
            cycle_s: Some(4.2),
            placement_dx_mm: Some(1.0),
            placement_dy_mm: Some(-1.0),
            placement_angle_deg: Some(3.0),
            extra: serde_json::Map::new(),
            render_png: None,
        })
    }
}

/// A small sweep (2 grid points × 2 seeds × 3 trials) and its directory's files.
fn sweep_seed() -> &'static (Plan, String, String) {
    static S: OnceLock<(Plan, String, String)> = OnceLock::new();
    S.get_or_init(|| {
        let source = ScenarioSource::read(&root().join("scenarios/default.toml")).unwrap();
        let plan = Plan::new(vec![source], vec!["placement.angle_deg=2,5".parse().unwrap(), "trials=3".parse().unwrap()], 2).unwrap();
        let dir = tempfile::tempdir().unwrap();
        sweep::run(&plan, &EveryThirdFails, dir.path(), &SweepOptions { jobs: 1, shard: Shard::ALL, resume: false }, &mut |_| {}).unwrap();
        let read = |f: &str| std::fs::read_to_string(dir.path().join(f)).unwrap();
        (plan, read(files::MANIFEST), read(files::TRIALS))
    })
}

#[derive(Debug, Clone)]
enum SweepMutation {
    /// Cut the records file inside its last line, as a kill in the middle of a write does.
    Torn(f64),
    Record(usize, JsonMutation),
    Manifest(JsonMutation),
    DeleteLine(usize),
    DuplicateLine(usize),
    Bytes(ByteMutation),
}

fn sweep_mutation() -> impl Strategy<Value = SweepMutation> {
    prop_oneof![
        2 => (0.0..1.0f64).prop_map(SweepMutation::Torn),
        3 => (any::<usize>(), json_mutation()).prop_map(|(k, m)| SweepMutation::Record(k, m)),
        2 => json_mutation().prop_map(SweepMutation::Manifest),
        1 => any::<usize>().prop_map(SweepMutation::DeleteLine),
        1 => any::<usize>().prop_map(SweepMutation::DuplicateLine),
        1 => byte_mutation().prop_map(SweepMutation::Bytes),
    ]
}

/// What merge, resume and report made of a sweep directory.
#[derive(Debug)]
struct SweepOutcome {
    records: Result<usize, String>,
    summary: Result<(), String>,
    report: Result<(), String>,
    merged_missing: Result<u64, String>,
    resumed: Result<(u64, u64, usize), String>,
}

fn exercise_sweep_dir(plan: &Plan, manifest: &str, trials: &[u8]) -> SweepOutcome {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("sweep");
    std::fs::create_dir_all(dir.join(files::RENDERS)).unwrap();
    std::fs::write(dir.join(files::MANIFEST), manifest).unwrap();
    std::fs::write(dir.join(files::TRIALS), trials).unwrap();
    let s = |e: sweep::SweepError| e.to_string();
    let records = sweep::read_records(&dir).map(|r| r.len()).map_err(s);
    let summary = sweep::write_summary(&dir).map(|_| ()).map_err(s);
    let report = celltwin::report::report_html(&dir).map(|_| ()).map_err(|e| e.to_string());
    let merged_missing = sweep::merge(std::slice::from_ref(&dir), &root.path().join("merged")).map(|(_, missing)| missing).map_err(s);
    let resumed = sweep::run(plan, &EveryThirdFails, &dir, &SweepOptions { jobs: 2, shard: Shard::ALL, resume: true }, &mut |_| {})
        .map_err(s)
        .and_then(|stats| sweep::read_records(&dir).map(|r| (stats.resumed, stats.ran, r.len())).map_err(s));
    SweepOutcome { records, summary, report, merged_missing, resumed }
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn a_sweep_directory_gives_results_or_an_error_and_a_torn_line_is_a_trial_not_done(m in prop::collection::vec(sweep_mutation(), 1..3)) {
        let (plan, manifest, trials) = sweep_seed();
        let (mut manifest_doc, mut lines): (serde_json::Value, Vec<String>) = (serde_json::from_str(manifest).unwrap(), trials.lines().map(str::to_string).collect());
        let mut torn = None;
        let mut bytes_mutations = Vec::new();
        for m in &m {
            match m {
                SweepMutation::Torn(f) => torn = Some(*f),
                SweepMutation::Record(k, jm) => {
                    let i = k % lines.len().max(1);
                    if let Some(line) = lines.get_mut(i) {
                        let mut doc: serde_json::Value = serde_json::from_str(line).unwrap_or_default();
                        mutate_json(&mut doc, jm);
                        *line = doc.to_string();
                    }
                }
                SweepMutation::Manifest(jm) => mutate_json(&mut manifest_doc, jm),
                SweepMutation::DeleteLine(k) => {
                    if !lines.is_empty() {
                        let i = k % lines.len();
                        lines.remove(i);
                    }
                }
                SweepMutation::DuplicateLine(k) => {
                    if !lines.is_empty() {
                        let i = k % lines.len();
                        lines.insert(i, lines[i].clone());
                    }
                }
                SweepMutation::Bytes(b) => bytes_mutations.push(b.clone()),
            }
        }
        let pristine = m.iter().all(|m| matches!(m, SweepMutation::Torn(_)));
        let mut trials: Vec<u8> = lines.iter().flat_map(|l| l.bytes().chain([b'\n'])).collect();
        for b in &bytes_mutations {
            mutate_bytes(&mut trials, b);
        }
        if let Some(f) = torn {
            // Cut inside the last line: keep its first k bytes, 0 < k < its length with newline.
            let last_start = trials[..trials.len().saturating_sub(1)].iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            let last_len = trials.len() - last_start;
            if last_len > 1 {
                trials.truncate(last_start + 1 + ((f * (last_len - 2) as f64) as usize));
            }
        }
        let manifest = serde_json::to_string_pretty(&manifest_doc).unwrap();
        let plan = plan.clone();
        let planned = plan.trial_count();
        let outcome = finished(bounded(move || exercise_sweep_dir(&plan, &manifest, &trials)))?;
        if pristine {
            // Only a torn last line: every reader takes it as a trial not done, none as an error.
            let n = planned as usize - 1;
            prop_assert_eq!(&outcome.records, &Ok(n), "{:?}", outcome);
            prop_assert!(outcome.summary.is_ok() && outcome.report.is_ok(), "{:?}", outcome);
            prop_assert_eq!(&outcome.merged_missing, &Ok(1), "{:?}", outcome);
            prop_assert_eq!(&outcome.resumed, &Ok((n as u64, 1, planned as usize)), "{:?}", outcome);
        }
        for e in [outcome.records.err(), outcome.summary.err(), outcome.report.err(), outcome.merged_missing.err(), outcome.resumed.err()].into_iter().flatten() {
            prop_assert!(!e.is_empty());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Regressions: what the fuzzing above found, kept as named tests.

/// Found by `calibration_csv_…`: an x_mm of 1e308 parsed as a finite number, and the fit of the
/// pairs overflowed to an infinite RMS instead of an error.
/// Found by `locate_template_json_…`: a template point of 1.8e19 px made `vision::locate`'s pixel
/// offsets overflow (a panic in a debug build). `celltwin locate` now refuses such a template;
/// `Template::load` itself (vision, outside this branch) does not bound its points yet.
#[test]
fn a_template_point_of_1e19_px_is_refused_by_locate_not_a_panic() {
    let (_, template) = png_seeds();
    let mut doc = serde_json::to_value(template).unwrap();
    doc["points"][3] = serde_json::json!([u64::MAX, 0.0]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("template.json");
    std::fs::write(&path, doc.to_string()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("locate").arg("--image").arg(online_png()).arg("--template").arg(&path).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("template.json") && stderr.contains("beyond"), "{stderr}");
}

/// Found while writing the sweep tests: a file that is a device (`/dev/zero`) was read until
/// memory ran out. Frame models, scenarios and drawings must be regular files now.
#[test]
fn a_frame_model_or_drawing_that_is_a_device_is_an_error_not_an_endless_read() {
    let e = FrameModel::load(Path::new("/dev/zero")).unwrap_err().to_string();
    assert!(e.contains("/dev/zero") && e.contains("not a regular file"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let drawing = dir.path().join("zero.dxf");
    std::os::unix::fs::symlink("/dev/zero", &drawing).unwrap();
    let e = celltwin::scenario::dxf::load(&drawing, &DxfOptions::default()).unwrap_err().to_string();
    assert!(e.contains("zero.dxf") && e.contains("not a regular file"), "{e}");
}

/// Found by `dxf_…`: the dxf crate turns the header's dates into calendar times and panics on a
/// date far out of range (`$TDCREATE` of 1e300 days). An ASCII drawing's date is checked first
/// (an error with its line); in a binary drawing the library's panic is caught and reported.
#[test]
fn a_drawing_dated_1e300_days_is_an_error_not_a_panic() {
    let dir = root().join("tests/fixtures/dxf");
    let text = std::fs::read_to_string(dir.join("version-r2018.dxf")).unwrap();
    let at = text.find("$TDCREATE").unwrap();
    let value_start = at + text[at..].find("\n 40\r\n").or_else(|| text[at..].find("\n 40\n")).unwrap();
    let line_end = |from: usize| from + text[from..].find('\n').unwrap() + 1;
    let (value_line_start, value_line_end) = (line_end(value_start + 1), line_end(line_end(value_start + 1)));
    let dated = format!("{}1e300\r\n{}", &text[..value_line_start], &text[value_line_end..]);
    let e = parse_bytes(Path::new("dated.dxf"), dated.as_bytes(), &DxfOptions::default()).unwrap_err().to_string();
    assert!(e.starts_with("dated.dxf:") && e.contains("$TDCREATE") && e.contains("1e300"), "{e}");
    let mut binary = std::fs::read(dir.join("binary-r2018.dxf")).unwrap();
    let name = binary.windows(10).position(|w| w == b"$TDCREATE\0").unwrap();
    // The name, its code 40 (two bytes), then the date as a little-endian f64.
    binary[name + 12..name + 20].copy_from_slice(&1e300f64.to_le_bytes());
    let e = parse_bytes(Path::new("dated-binary.dxf"), &binary, &DxfOptions::default()).unwrap_err().to_string();
    assert!(e.starts_with("dated-binary.dxf") && e.contains("could not read"), "{e}");
}

/// Found by `scenario_toml_…` (nightly): a scenario whose `frames` names a file that does not
/// exist gave an error naming only that file, not the scenario and the line that names it.
#[test]
fn a_scenario_naming_a_missing_frame_model_names_its_own_line() {
    let path = root().join("scenarios/default.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let frames = text.lines().position(|l| l.starts_with("frames")).unwrap();
    let text: String = text.lines().enumerate().map(|(i, l)| if i == frames { "frames = [\"/&\"]\n".to_string() } else { format!("{l}\n") }).collect();
    let e = Scenario::parse(&path, &text, &root().join("scenarios")).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:{}: field `frames[0]`", path.display(), frames + 1)) && e.contains("/&"), "{e}");
}

#[test]
fn a_calibration_cell_of_1e308_is_an_error_naming_its_line_not_an_infinite_fit() {
    let path = root().join("assets/calib/table9.csv");
    let text = std::fs::read_to_string(&path).unwrap().replacen("200.01", "1e308", 1);
    let e = parse_pairs_csv(&text, &path).unwrap_err().to_string();
    assert!(e.contains("table9.csv:4") && e.contains("x_mm") && e.contains("1e308"), "{e}");
}

/// The harness itself: a panic and a runaway loop are failed cases, not a crashed or stuck suite.
#[test]
fn the_harness_turns_a_panic_and_a_hang_into_failures() {
    let panicked = bounded(|| -> u32 { panic!("boom") });
    assert!(panicked.is_err_and(|e| e.contains("boom")));
    let hung = bounded_within(std::time::Duration::from_millis(100), || std::thread::sleep(std::time::Duration::from_secs(2)));
    assert!(hung.is_err_and(|e| e.contains("hang")));
    let fine = bounded(|| vec![1u8; 1 << 20].iter().map(|&b| b as usize).sum::<usize>()).unwrap();
    assert!(fine.peak_heap >= 1 << 20 && fine.value == 1 << 20, "the case's heap is counted");
}
