//! Triangle meshes built on the CPU: a frame model extruded into a solid with through-holes, and
//! the boxes of the belt, the pallet and the offline stand.
//!
//! Meshes are model-local, in metres, with z up from the bottom face (the frame-model
//! convention). Every face has its own vertices (flat normals), triangles are counter-clockwise
//! seen from outside the solid.

use bytemuck::{Pod, Zeroable};

use super::RenderError;
use crate::geom::{P2, Polygon, Shape};
use crate::scenario::{FrameModel, Pallet};

/// Chord error of tessellated curves, m. 2 µm is 0.024 px for the default offline camera
/// (0.0844 mm/px), half the 0.05 px silhouette budget.
pub const MESH_SAGITTA_M: f64 = 2e-6;

/// Relative area mismatch above which a triangulation counts as failed.
const AREA_TOLERANCE: f64 = 1e-6;

/// A vertex as the GPU reads it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Vertex {
    /// Model-local position, m.
    pub position: [f32; 3],
    /// Outward unit normal.
    pub normal: [f32; 3],
}

/// An indexed triangle mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Triangles, three indices each, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
    /// The creases an image can show as a step (model-local end points, m), which the renderer
    /// anti-aliases analytically: for an extrusion, every ring at its top and the vertical edges
    /// where a ring turns by more than [`FEATURE_ANGLE_RAD`] (see `push_ring_edges`). When empty, the renderer
    /// finds them from the triangles ([`Mesh::fold_edges`]).
    pub feature_edges: Vec<[[f32; 3]; 2]>,
}

impl Mesh {
    /// The solid of a frame model: top and bottom faces with the holes cut out, the outline's
    /// wall and every hole's wall, from z = 0 to the thickness.
    pub fn frame(model: &FrameModel) -> Result<Mesh, RenderError> {
        let outline = model.outline.to_polygon(MESH_SAGITTA_M);
        let holes: Vec<Polygon> = model.holes.iter().map(|h| h.to_polygon(MESH_SAGITTA_M)).collect();
        Mesh::extruded(&model.name, &outline, &holes, 0.0, model.thickness_m)
    }

    /// A box of `size` (m) centred on the origin in x/y, from z = 0 to `size[2]`.
    pub fn cuboid(size: [f64; 3]) -> Result<Mesh, RenderError> {
        let rect = rectangle(size[0], size[1]);
        Mesh::extruded("box", &rect, &[], 0.0, size[2])
    }

    /// The in-process pallet: a slab with a shallow rectangular pocket in its top, centred on the
    /// origin, from z = 0 to its height. The pocket floor is at `height − pocket_depth`.
    pub fn pallet(pallet: &Pallet) -> Result<Mesh, RenderError> {
        let [l, w, h] = pallet.size_mm.map(|v| v * 1e-3);
        let floor = h - pallet.pocket_depth_mm * 1e-3;
        let outer = rectangle(l, w);
        let mut mesh = Mesh::extruded("pallet", &outer, &[], 0.0, floor)?;
        if floor < h {
            let pocket = rectangle(pallet.pocket_mm[0] * 1e-3, pallet.pocket_mm[1] * 1e-3);
            mesh.append(Mesh::extruded("pallet rim", &outer, &[pocket], floor, h)?);
        }
        Ok(mesh)
    }

    /// A prism between `z0` and `z1` whose cross-section is `outline` minus `holes`. `name` labels
    /// a triangulation failure.
    pub fn extruded(name: &str, outline: &Polygon, holes: &[Polygon], z0: f64, z1: f64) -> Result<Mesh, RenderError> {
        let invalid = |problem: String| RenderError::InvalidMesh { name: name.to_string(), problem };
        if z1.partial_cmp(&z0) != Some(std::cmp::Ordering::Greater) {
            return Err(invalid(format!("height {z0}..{z1} m is empty")));
        }
        let rings: Vec<Polygon> = std::iter::once(outline).chain(holes).map(Polygon::counter_clockwise).collect();
        if let Some(ring) = rings.iter().find(|r| r.points.len() < 3 || r.area() <= 0.0) {
            return Err(invalid(format!("a boundary of {} points has no area", ring.points.len())));
        }
        let flat: Vec<[f64; 2]> = rings.iter().flat_map(|r| r.points.iter().map(|p| [p.x, p.y])).collect();
        let mut hole_starts = Vec::with_capacity(holes.len());
        let mut start = rings[0].points.len() as u32;
        for r in &rings[1..] {
            hole_starts.push(start);
            start += r.points.len() as u32;
        }
        let mut triangles: Vec<u32> = Vec::new();
        earcut::Earcut::new().earcut(flat.iter().copied(), &hole_starts, &mut triangles);
        delaunay_flips(&flat, &mut triangles);

        let mut mesh = Mesh::default();
        let expected = rings[0].area() - rings[1..].iter().map(Polygon::area).sum::<f64>();
        let mut covered = 0.0;
        for z in [z1, z0] {
            let up = z == z1;
            let base = mesh.vertices.len() as u32;
            let normal = [0.0, 0.0, if up { 1.0 } else { -1.0 }];
            mesh.vertices.extend(flat.iter().map(|p| vertex([p[0], p[1], z], normal)));
            for t in triangles.chunks_exact(3) {
                let [a, b, c] = [t[0], t[1], t[2]];
                let area = signed_area(flat[a as usize], flat[b as usize], flat[c as usize]);
                if up {
                    covered += area.abs();
                }
                // Counter-clockwise seen from outside: from above for the top, from below for the bottom.
                let (b, c) = if (area > 0.0) == up { (b, c) } else { (c, b) };
                mesh.indices.extend([base + a, base + b, base + c]);
            }
        }
        if (covered - expected).abs() > AREA_TOLERANCE * expected {
            return Err(invalid(format!("triangulated area {covered:.3e} m² differs from the cross-section's {expected:.3e} m²")));
        }
        // The outline's wall faces out of the ring, a hole's wall into the hole.
        for (i, ring) in rings.iter().enumerate() {
            mesh.push_wall(ring, z0, z1, i == 0);
            mesh.push_ring_edges(ring, z0, z1);
        }
        Ok(mesh)
    }

    /// The side wall of a counter-clockwise ring, facing away from its inside when `outward`,
    /// towards it otherwise.
    fn push_wall(&mut self, ring: &Polygon, z0: f64, z1: f64, outward: bool) {
        for (a, b) in ring.edges() {
            let (a, b) = if outward { (a, b) } else { (b, a) };
            let d = b - a;
            let len = d.norm();
            if len == 0.0 {
                continue;
            }
            // Going counter-clockwise along the boundary, the outside is on the right.
            let normal = [(d.y / len) as f32, (-d.x / len) as f32, 0.0];
            let base = self.vertices.len() as u32;
            for (p, z) in [(a, z0), (b, z0), (b, z1), (a, z1)] {
                self.vertices.push(vertex([p.x, p.y, z], normal));
            }
            self.indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
    }

    /// A solid of revolution about z: `profile` is its outline `(r, z)` from the bottom pole
    /// (r = 0) to the top pole (r = 0), m, turned in `segments` steps. Shared vertices with
    /// smooth normals (a curved surface shows no crease, so it has no feature edges).
    pub fn revolved(name: &str, profile: &[[f64; 2]], segments: usize) -> Result<Mesh, RenderError> {
        let invalid = |problem: String| RenderError::InvalidMesh { name: name.to_string(), problem };
        if profile.len() < 3 || segments < 3 || profile.first().is_none_or(|p| p[0] != 0.0) || profile.last().is_none_or(|p| p[0] != 0.0) {
            return Err(invalid(format!("a profile of {} points from pole to pole in {segments} segments is needed", profile.len())));
        }
        let mut mesh = Mesh::default();
        let n = profile.len();
        for (i, p) in profile.iter().enumerate() {
            // The profile's tangent from its neighbours; the outward normal is it turned by −90°.
            let (a, b) = (profile[i.saturating_sub(1)], profile[(i + 1).min(n - 1)]);
            let (dr, dz) = (b[0] - a[0], b[1] - a[1]);
            let len = dr.hypot(dz).max(1e-300);
            let (nr, nz) = (dz / len, -dr / len);
            for k in 0..segments {
                let t = std::f64::consts::TAU * k as f64 / segments as f64;
                let normal = if p[0] == 0.0 { [0.0, 0.0, nz.signum() as f32] } else { [(nr * t.cos()) as f32, (nr * t.sin()) as f32, nz as f32] };
                mesh.vertices.push(vertex([p[0] * t.cos(), p[0] * t.sin(), p[1]], normal));
            }
        }
        let at = |i: usize, k: usize| (i * segments + k % segments) as u32;
        for i in 0..n - 1 {
            for k in 0..segments {
                // Counter-clockwise seen from outside (the profile runs upwards, k turns anticlockwise).
                let (a, b, c, d) = (at(i, k), at(i, k + 1), at(i + 1, k + 1), at(i + 1, k));
                if profile[i][0] > 0.0 {
                    mesh.indices.extend([a, b, c]);
                }
                if profile[i + 1][0] > 0.0 {
                    mesh.indices.extend([a, c, d]);
                }
            }
        }
        if mesh.indices.is_empty() {
            return Err(invalid("the profile encloses nothing".into()));
        }
        Ok(mesh)
    }

    /// A sphere of `radius_m` centred at z = `radius_m` (resting on z = 0).
    pub fn sphere(radius_m: f64) -> Result<Mesh, RenderError> {
        Mesh::capsule(radius_m, 0.0)
    }

    /// A capsule along z: a cylinder of `radius_m` and `length_m` between two hemispheres,
    /// resting on z = 0 (its total height `length_m + 2 radius_m`).
    pub fn capsule(radius_m: f64, length_m: f64) -> Result<Mesh, RenderError> {
        let rings = revolved_rings(radius_m);
        let mut profile = Vec::with_capacity(2 * rings + 2);
        for k in 0..=rings {
            let a = -std::f64::consts::FRAC_PI_2 + std::f64::consts::FRAC_PI_2 * k as f64 / rings as f64;
            profile.push([radius_m * a.cos(), radius_m * (1.0 + a.sin())]);
        }
        for k in 0..=rings {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 / rings as f64;
            profile.push([radius_m * a.cos(), length_m + radius_m * (1.0 + a.sin())]);
        }
        let first = profile.first_mut().expect("rings");
        first[0] = 0.0;
        let last = profile.last_mut().expect("rings");
        last[0] = 0.0;
        if length_m == 0.0 {
            // The two equators coincide.
            profile.remove(rings + 1);
        }
        Mesh::revolved("capsule", &profile, 4 * rings)
    }

    /// Add another mesh's triangles to this one.
    pub fn append(&mut self, other: Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend(other.vertices);
        self.indices.extend(other.indices.into_iter().map(|i| i + base));
        self.feature_edges.extend(other.feature_edges);
    }

    /// The edges of `ring` at the top `z`, and the vertical edges from `z0` to `z` where it turns
    /// by more than [`FEATURE_ANGLE_RAD`]. The bottom rim at `z0` is left out: the prisms stand on
    /// a surface, so where it shows (a hole's far wall, a wall turned to the camera) it parts a dim
    /// wall from the dim surface below, and whenever the wall is thin in the image it lies within
    /// a pixel of the top rim, where its analytic coverage would mix the pixels across the top
    /// rim (against a 64-sample render of frame-b at 2592×1944: 580 pixels 24–132 grey levels off
    /// next to its holes with it, 3 without, at the ends of rim segments).
    fn push_ring_edges(&mut self, ring: &Polygon, z0: f64, z: f64) {
        let p = &ring.points;
        let n = p.len();
        let cos_max = FEATURE_ANGLE_RAD.cos();
        for i in 0..n {
            let (a, b, c) = (p[(i + n - 1) % n], p[i], p[(i + 1) % n]);
            self.feature_edges.push([[b.x, b.y, z], [c.x, c.y, z]].map(|q| q.map(|v| v as f32)));
            let (d0, d1) = (b - a, c - b);
            let (l0, l1) = (d0.norm(), d1.norm());
            if l0 > 0.0 && l1 > 0.0 && d0.dot(&d1) / (l0 * l1) < cos_max {
                self.feature_edges.push([[b.x, b.y, z0], [b.x, b.y, z]].map(|q| q.map(|v| v as f32)));
            }
        }
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// The edges where the surface folds by more than [`FEATURE_ANGLE_RAD`] or
    /// ends (an edge of one triangle only): the creases an image can show as a step, such as a
    /// frame's rims, a box's edges and hole outlines; not the small folds between the facets of a
    /// tessellated curve nor the diagonals inside a flat face. Vertices are matched by exact
    /// position; the edges come sorted, so the list is the same run to run. A triangulation with
    /// T-junctions or zero-area triangles (as ear clipping makes along tessellated curves) shows
    /// spurious edges inside flat faces: builders should fill [`Mesh::feature_edges`] instead.
    pub fn fold_edges(&self) -> Vec<[[f32; 3]; 2]> {
        use std::collections::BTreeMap;
        let key = |i: u32| self.vertices[i as usize].position.map(f32::to_bits);
        let mut ids: BTreeMap<[u32; 3], u32> = BTreeMap::new();
        let mut positions: Vec<[f32; 3]> = Vec::new();
        let mut id_of = |i: u32| {
            *ids.entry(key(i)).or_insert_with(|| {
                positions.push(self.vertices[i as usize].position);
                positions.len() as u32 - 1
            })
        };
        let mut faces: BTreeMap<(u32, u32), Vec<[f64; 3]>> = BTreeMap::new();
        for t in self.indices.chunks_exact(3) {
            // The face's stated normal: a sliver's recomputed one may flip in f32.
            let n = self.vertices[t[0] as usize].normal.map(f64::from);
            let v = [t[0], t[1], t[2]].map(&mut id_of);
            for (a, b) in [(v[0], v[1]), (v[1], v[2]), (v[2], v[0])] {
                if a != b {
                    faces.entry((a.min(b), a.max(b))).or_default().push(n);
                }
            }
        }
        let cos_max = FEATURE_ANGLE_RAD.cos();
        faces
            .into_iter()
            .filter(|(_, n)| n.len() != 2 || n[0][0] * n[1][0] + n[0][1] * n[1][1] + n[0][2] * n[1][2] < cos_max)
            .map(|((a, b), _)| [positions[a as usize], positions[b as usize]])
            .collect()
    }
}

/// Fold angle above which a mesh edge is a feature edge (see [`Mesh::feature_edges`]).
pub const FEATURE_ANGLE_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;

/// Rings per quarter turn of a revolved surface of `radius_m`: chords within [`MESH_SAGITTA_M`]
/// × 25 (a smooth silhouette has no crease to hold to the analytic budget), 8–64.
fn revolved_rings(radius_m: f64) -> usize {
    let step = 2.0 * (1.0 - 25.0 * MESH_SAGITTA_M / radius_m.max(1e-9)).clamp(-1.0, 1.0).acos();
    ((std::f64::consts::FRAC_PI_2 / step.max(1e-9)).ceil() as usize).clamp(8, 64)
}

fn vertex(p: [f64; 3], normal: [f32; 3]) -> Vertex {
    Vertex { position: p.map(|v| v as f32), normal }
}

/// Lawson's edge flips: turn a triangulation of a polygon with holes into its constrained
/// Delaunay triangulation (boundary edges are never flipped). Ear clipping leaves long slivers
/// across the face, each of which a tiled rasteriser (llvmpipe) bins into every tile it crosses;
/// Delaunay triangles are as fat as the boundary allows. Area and boundary are unchanged.
fn delaunay_flips(points: &[[f64; 2]], triangles: &mut [u32]) {
    let p = |i: u32| points[i as usize];
    for t in triangles.chunks_exact_mut(3) {
        if signed_area(p(t[0]), p(t[1]), p(t[2])) < 0.0 {
            t.swap(1, 2);
        }
    }
    let count = triangles.len() / 3;
    // Passes until no flip; each pass flips each triangle at most once. Capped against cycles
    // among nearly cocircular points.
    for _ in 0..200 {
        let mut edges: std::collections::HashMap<(u32, u32), (usize, usize)> = std::collections::HashMap::with_capacity(3 * count);
        for t in 0..count {
            for k in 0..3 {
                let (a, b) = (triangles[3 * t + k], triangles[3 * t + (k + 1) % 3]);
                edges.insert((a, b), (t, k));
            }
        }
        let mut keys: Vec<(u32, u32)> = edges.keys().copied().filter(|&(a, b)| a < b).collect();
        keys.sort_unstable();
        let mut touched = vec![false; count];
        let mut flipped = false;
        for (a, b) in keys {
            let (Some(&(t1, k1)), Some(&(t2, k2))) = (edges.get(&(a, b)), edges.get(&(b, a))) else { continue };
            if touched[t1] || touched[t2] {
                continue;
            }
            // t1 = (a, b, c), t2 = (b, a, d), both counter-clockwise.
            let c = triangles[3 * t1 + (k1 + 2) % 3];
            let d = triangles[3 * t2 + (k2 + 2) % 3];
            if !in_circle(p(a), p(b), p(c), p(d)) || signed_area(p(a), p(d), p(c)) <= 0.0 || signed_area(p(b), p(c), p(d)) <= 0.0 {
                continue;
            }
            triangles[3 * t1..3 * t1 + 3].copy_from_slice(&[a, d, c]);
            triangles[3 * t2..3 * t2 + 3].copy_from_slice(&[b, c, d]);
            (touched[t1], touched[t2], flipped) = (true, true, true);
        }
        if !flipped {
            break;
        }
    }
}

/// Whether `d` lies strictly inside the circle through the counter-clockwise `a`, `b`, `c`, by a
/// margin relative to the determinant's terms (so that cocircular points never flip back and forth).
fn in_circle(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let r = |q: [f64; 2]| {
        let (x, y) = (q[0] - d[0], q[1] - d[1]);
        [x, y, x * x + y * y]
    };
    let (a, b, c) = (r(a), r(b), r(c));
    let terms = [a[0] * (b[1] * c[2] - b[2] * c[1]), a[1] * (b[2] * c[0] - b[0] * c[2]), a[2] * (b[0] * c[1] - b[1] * c[0])];
    let det: f64 = terms.iter().sum();
    let scale: f64 = terms.iter().map(|t| t.abs()).sum();
    det > 1e-9 * scale
}

fn signed_area(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])) / 2.0
}

fn rectangle(length: f64, width: f64) -> Polygon {
    Shape::Rect { center: P2::origin(), size: [length, width], angle: 0.0, corner_radius: 0.0 }.to_polygon(f64::INFINITY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// Twice the volume enclosed by a closed mesh (divergence theorem); its sign says whether the
    /// triangles face outwards.
    fn volume(mesh: &Mesh) -> f64 {
        mesh.indices
            .chunks_exact(3)
            .map(|t| {
                let [a, b, c] = [t[0], t[1], t[2]].map(|i| nalgebra::Vector3::from(mesh.vertices[i as usize].position.map(f64::from)));
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn frame_solid_encloses_the_material_volume_facing_outwards() {
        let s = Scenario::default_embedded().unwrap();
        let model = &s.frames[0];
        let mesh = Mesh::frame(model).unwrap();
        let expected = model.material_area_m2() * model.thickness_m;
        let v = volume(&mesh);
        assert!((v - expected).abs() < 1e-4 * expected, "volume {v} vs {expected}");
        assert!(mesh.triangle_count() < 20_000, "{} triangles", mesh.triangle_count());
    }

    #[test]
    fn curves_are_tessellated_within_a_twentieth_of_an_offline_pixel() {
        let s = Scenario::default_embedded().unwrap();
        let limit_m = 0.05 * s.spec.cameras.offline.mm_per_px() * 1e-3;
        for name in ["frame-a", "frame-b", "frame-c", "frame-d"] {
            let path = crate::scenario::resolve_frame(name, std::path::Path::new(crate::scenario::ASSETS_DIR));
            let model = FrameModel::load(&path).unwrap();
            for shape in std::iter::once(&model.outline).chain(&model.holes) {
                let worst = shape
                    .to_polygon(MESH_SAGITTA_M)
                    .edges()
                    .map(|(a, b)| shape.signed_distance(P2::from((a.coords + b.coords) / 2.0)).abs())
                    .fold(0.0, f64::max);
                assert!(worst < limit_m, "{name}: chord error {worst} m ≥ {limit_m} m in {shape:?}");
            }
        }
    }

    #[test]
    fn a_box_has_its_top_and_side_edges_and_a_frame_its_top_rims_and_corners() {
        let cuboid = Mesh::cuboid([0.4, 0.3, 0.02]).unwrap();
        assert_eq!(cuboid.feature_edges.len(), 8, "four at the top, four upright");
        assert_eq!(cuboid.fold_edges().len(), 12);
        let scenario = Scenario::default_embedded().unwrap();
        let model = &scenario.frames[0];
        let mesh = Mesh::frame(model).unwrap();
        let edges = &mesh.feature_edges;
        // Rims at the top only: as long together as every ring's perimeter.
        assert!(edges.iter().filter(|[a, b]| a[2] == b[2]).all(|[a, _]| a[2] == model.thickness_m as f32), "a rim below the top");
        let rims: f64 = edges
            .iter()
            .filter(|[a, b]| a[2] == b[2])
            .map(|[a, b]| (((a[0] - b[0]) as f64).powi(2) + ((a[1] - b[1]) as f64).powi(2)).sqrt())
            .sum();
        let rings = std::iter::once(model.outline.to_polygon(MESH_SAGITTA_M)).chain(model.holes.iter().map(|h| h.to_polygon(MESH_SAGITTA_M)));
        let perimeter: f64 = rings
            .map(|p| p.edges().map(|(a, b)| (b - a).norm()).sum::<f64>())
            .sum();
        assert!((rims - perimeter).abs() < 1e-6 * perimeter, "rims {rims} m, perimeter {perimeter} m");
        // Vertical edges only where a ring turns sharply: not along the tessellated arcs.
        let verticals = edges.iter().filter(|[a, b]| a[2] != b[2]).count();
        assert!(verticals < 100, "{verticals} vertical edges");
    }

    #[test]
    fn the_faces_are_delaunay_not_slivers() {
        let scenario = Scenario::default_embedded().unwrap();
        let mesh = Mesh::frame(&scenario.frames[0]).unwrap();
        // Top-face triangles: their summed bounding-box perimeter, a proxy for the tiles a tiled
        // rasteriser bins them into; ear clipping gave 68 m for frame-a, the flips 37 m.
        let top: f64 = mesh
            .indices
            .chunks_exact(3)
            .filter(|t| mesh.vertices[t[0] as usize].normal[2] > 0.5)
            .map(|t| {
                let q = t.iter().map(|&i| mesh.vertices[i as usize].position).collect::<Vec<_>>();
                let ext = |k: usize| q.iter().map(|v| v[k]).fold(f32::MIN, f32::max) - q.iter().map(|v| v[k]).fold(f32::MAX, f32::min);
                2.0 * (ext(0) + ext(1)) as f64
            })
            .sum();
        println!("summed bounding-box perimeter of the top face's triangles: {top:.3} m");
        assert!(top < 45.0, "{top} m");
    }

    #[test]
    fn pallet_volume_is_the_slab_minus_the_pocket() {
        let p = Pallet::default();
        let mesh = Mesh::pallet(&p).unwrap();
        let [l, w, h] = p.size_mm.map(|v| v * 1e-3);
        let pocket = p.pocket_mm[0] * p.pocket_mm[1] * p.pocket_depth_mm * 1e-9;
        assert!((volume(&mesh) - (l * w * h - pocket)).abs() < 1e-9);
    }
}
