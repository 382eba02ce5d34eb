//! The bodies the cell handles: in-process pallets with a pocket, phone frames with their real
//! holes (a trimesh of the extruded outline, so a ray over a hole misses), the place fixture, and
//! the seeded placement of a frame in its pocket.

use nalgebra::{Isometry3, Matrix3, Point2, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use spade::{ConstrainedDelaunayTriangulation, Triangulation};

use super::{WorldError, to_iso, to_pose};
use crate::geom::Polygon;
use crate::scenario::{FrameModel, Pallet, Placement, ScenarioFile};

/// Tessellation tolerance of the frame collider's curved edges (chord error), m.
const FRAME_SAGITTA_M: f64 = 2e-5;
/// Friction between a frame and what it lies on.
const FRAME_FRICTION: Real = 0.5;
/// Thickness of the place fixture's plate, m.
const FIXTURE_THICKNESS_M: f64 = 0.01;
/// Pallets and frames sleep below this speed (in `length_unit`s per second, i.e. 0.5 mm/s): far
/// below the slowest belt, so a carried pallet never dozes off, while a stopped one rests.
const SLEEP_THRESHOLD: Real = 0.005;
/// Clearance kept between a placed frame and the pocket's walls, m.
pub const POCKET_CLEARANCE_M: f64 = 1e-4;
/// A frame that does not fit its pocket is let go this far above the rim's top, m.
const RIM_DROP_M: f64 = 2e-4;

/// A pallet body and its geometry.
pub(crate) struct PalletBody {
    pub(crate) body: RigidBodyHandle,
    pub(crate) collider: ColliderHandle,
    /// Height of the pocket floor above the pallet's bottom face, m.
    floor_m: f64,
    /// Taken out of the cell ([`super::World::take_away_pallet`]): its body is disabled.
    pub(crate) gone: bool,
}

impl PalletBody {
    /// A pallet whose bottom face's centre is at `pose`: a base plate and four rims around the
    /// pocket (a compound of cuboids), with the scenario's mass.
    pub(crate) fn spawn(phys: &mut PhysicsWorld, p: &Pallet, pose: Isometry3<f64>) -> PalletBody {
        let [l, w, h] = p.size_mm.map(|v| v * 1e-3);
        let [pl, pw] = p.pocket_mm.map(|v| v * 1e-3);
        let d = p.pocket_depth_mm * 1e-3;
        let floor = h - d;
        let cub = |hx: f64, hy: f64, hz: f64| SharedShape::cuboid(hx as Real, hy as Real, hz as Real);
        let at = |x: f64, y: f64, z: f64| Pose::from_translation(Vector::new(x as Real, y as Real, z as Real));
        let mut parts = vec![(at(0.0, 0.0, floor / 2.0), cub(l / 2.0, w / 2.0, floor / 2.0))];
        if d > 0.0 {
            let (rim_w, rim_l) = ((w - pw) / 2.0, (l - pl) / 2.0);
            for s in [-1.0, 1.0] {
                parts.push((at(0.0, s * (pw + rim_w) / 2.0, floor + d / 2.0), cub(l / 2.0, rim_w / 2.0, d / 2.0)));
                parts.push((at(s * (pl + rim_l) / 2.0, 0.0, floor + d / 2.0), cub(rim_l / 2.0, pw / 2.0, d / 2.0)));
            }
        }
        let m = p.mass_kg;
        let inertia = Vector::new(
            (m * (w * w + h * h) / 12.0) as Real,
            (m * (l * l + h * h) / 12.0) as Real,
            (m * (l * l + w * w) / 12.0) as Real,
        );
        let rb = RigidBodyBuilder::dynamic()
            .pose(to_pose(&pose))
            .additional_mass_properties(MassProperties::new(Vector::new(0.0, 0.0, (h / 2.0) as Real), m as Real, inertia));
        let body = phys.insert_body(rb);
        phys.bodies[body].activation_mut().normalized_linear_threshold = SLEEP_THRESHOLD;
        let co = ColliderBuilder::compound(parts).density(0.0).friction(0.8);
        let collider = phys.insert_collider(co, Some(body));
        PalletBody { body, collider, floor_m: floor, gone: false }
    }

    /// The pocket floor's centre: the pallet's pose raised to the floor.
    pub(crate) fn pocket_floor(&self, phys: &PhysicsWorld) -> Isometry3<f64> {
        to_iso(phys.bodies[self.body].position()) * Translation3::new(0.0, 0.0, self.floor_m)
    }
}

/// A phone frame body.
pub(crate) struct FrameBody {
    pub(crate) body: RigidBodyHandle,
    pub(crate) collider: ColliderHandle,
    /// Index of its model in the scenario's list.
    pub(crate) model: usize,
    /// Mass, kg.
    pub(crate) mass_kg: f64,
    /// Centre of mass in the frame-local frame, m.
    pub(crate) com_local: Vector3<f64>,
    /// Taken out of the cell ([`super::World::take_away_frame`]): its body is disabled.
    pub(crate) gone: bool,
}

impl FrameBody {
    /// A frame of `model` whose frame-local origin (outline centre, bottom face) is at `pose`.
    pub(crate) fn spawn(phys: &mut PhysicsWorld, model: &FrameModel, index: usize, pose: Isometry3<f64>) -> Result<FrameBody, WorldError> {
        let mesh = FrameMesh::build(model)?;
        let err = |reason: String| WorldError::FrameMesh { model: model.name.clone(), reason };
        let (mass, com, inertia) = mesh.mass_properties(model);
        let i = inertia.map(|v| v as Real);
        let inertia_glam = Matrix::from_cols(
            Vector::new(i[(0, 0)], i[(1, 0)], i[(2, 0)]),
            Vector::new(i[(0, 1)], i[(1, 1)], i[(2, 1)]),
            Vector::new(i[(0, 2)], i[(1, 2)], i[(2, 2)]),
        );
        // CCD: a dropped or flung 1.5 mm plate must not tunnel through what it falls on.
        let rb = RigidBodyBuilder::dynamic().pose(to_pose(&pose)).ccd_enabled(true).additional_mass_properties(MassProperties::with_inertia_matrix(
            Vector::new(com.x as Real, com.y as Real, com.z as Real),
            mass as Real,
            inertia_glam,
        ));
        let body = phys.insert_body(rb);
        phys.bodies[body].activation_mut().normalized_linear_threshold = SLEEP_THRESHOLD;
        let co = ColliderBuilder::trimesh(mesh.vertices, mesh.triangles).map_err(|e| err(format!("the collider mesh is invalid: {e}")))?;
        let collider = phys.insert_collider(co.density(0.0).friction(FRAME_FRICTION), Some(body));
        Ok(FrameBody { body, collider, model: index, mass_kg: mass, com_local: com, gone: false })
    }
}

/// The extruded frame plate: a closed triangle mesh with the holes as real openings.
pub(crate) struct FrameMesh {
    pub(crate) vertices: Vec<Vector>,
    pub(crate) triangles: Vec<[u32; 3]>,
    /// The material's 2D triangles (frame-local, m), for the mass properties.
    pub(crate) faces: Vec<[Point2<f64>; 3]>,
}

impl FrameMesh {
    /// Triangulate the outline with its holes as constraints (constrained Delaunay), keep the
    /// triangles on material, and extrude them by the thickness with side walls on every edge.
    pub(crate) fn build(model: &FrameModel) -> Result<FrameMesh, WorldError> {
        let err = |reason: String| WorldError::FrameMesh { model: model.name.clone(), reason };
        let outline = model.outline.to_polygon(FRAME_SAGITTA_M).counter_clockwise();
        let holes: Vec<Polygon> = model.holes.iter().map(|h| h.to_polygon(FRAME_SAGITTA_M).counter_clockwise()).collect();
        let mut cdt = ConstrainedDelaunayTriangulation::<spade::Point2<f64>>::new();
        // Each loop's vertex indices in the triangulation, in order.
        let mut loops: Vec<(Vec<usize>, bool)> = Vec::with_capacity(1 + holes.len());
        for (poly, is_hole) in std::iter::once((&outline, false)).chain(holes.iter().map(|h| (h, true))) {
            let mut ids = Vec::with_capacity(poly.points.len());
            for p in &poly.points {
                let h = cdt.insert(spade::Point2::new(p.x, p.y)).map_err(|e| err(format!("cannot triangulate: {e:?}")))?;
                ids.push(h);
            }
            for i in 0..ids.len() {
                let (a, b) = (ids[i], ids[(i + 1) % ids.len()]);
                if a != b && !cdt.can_add_constraint(a, b) {
                    return Err(err("an outline or hole edge crosses another: holes must not overlap".into()));
                }
                if a != b {
                    cdt.add_constraint(a, b);
                }
            }
            loops.push((ids.iter().map(|h| h.index()).collect(), is_hole));
        }
        let n = cdt.num_vertices();
        let mut vertices = vec![Vector::ZERO; 2 * n];
        for v in cdt.vertices() {
            let p = v.position();
            let i = v.fix().index();
            vertices[i] = Vector::new(p.x as Real, p.y as Real, 0.0);
            vertices[i + n] = Vector::new(p.x as Real, p.y as Real, model.thickness_m as Real);
        }
        let is_material = |c: Point2<f64>| outline.contains(c) && !holes.iter().any(|h| h.contains(c));
        let mut triangles = Vec::new();
        let mut faces = Vec::new();
        for f in cdt.inner_faces() {
            let vs = f.vertices();
            let pts = vs.map(|v| Point2::new(v.position().x, v.position().y));
            let c = Point2::from((pts[0].coords + pts[1].coords + pts[2].coords) / 3.0);
            if !is_material(c) {
                continue;
            }
            let [a, b, cc] = vs.map(|v| v.fix().index() as u32);
            triangles.push([a + n as u32, b + n as u32, cc + n as u32]);
            triangles.push([a, cc, b]);
            faces.push(pts);
        }
        if faces.is_empty() {
            return Err(err("no material is left between the holes".into()));
        }
        for (ids, is_hole) in &loops {
            for i in 0..ids.len() {
                let (mut p, mut q) = (ids[i] as u32, ids[(i + 1) % ids.len()] as u32);
                if p == q {
                    continue;
                }
                if *is_hole {
                    std::mem::swap(&mut p, &mut q);
                }
                let nn = n as u32;
                triangles.push([p, q, q + nn]);
                triangles.push([p, q + nn, p + nn]);
            }
        }
        Ok(FrameMesh { vertices, triangles, faces })
    }

    /// Mass (the model's), centre of mass and inertia tensor about it (frame-local), from the
    /// material triangles of the plate.
    pub(crate) fn mass_properties(&self, model: &FrameModel) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let (mut a, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for [p1, p2, p3] in &self.faces {
            let ar = ((p2 - p1).perp(&(p3 - p1)) / 2.0).abs();
            let (x, y) = ([p1.x, p2.x, p3.x], [p1.y, p2.y, p3.y]);
            a += ar;
            sx += ar * (x[0] + x[1] + x[2]) / 3.0;
            sy += ar * (y[0] + y[1] + y[2]) / 3.0;
            sxx += ar / 6.0 * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[0] * x[1] + x[1] * x[2] + x[2] * x[0]);
            syy += ar / 6.0 * (y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[0] * y[1] + y[1] * y[2] + y[2] * y[0]);
            sxy += ar / 12.0
                * (2.0 * (x[0] * y[0] + x[1] * y[1] + x[2] * y[2]) + x[0] * y[1] + x[1] * y[0] + x[0] * y[2] + x[2] * y[0] + x[1] * y[2] + x[2] * y[1]);
        }
        let t = model.thickness_m;
        let m = model.mass_kg();
        let sigma = m / a; // areal density, kg/m²
        let (cx, cy) = (sx / a, sy / a);
        let (ixx_a, iyy_a, ixy_a) = (syy - a * cy * cy, sxx - a * cx * cx, sxy - a * cx * cy);
        let plate = m * t * t / 12.0;
        let inertia = Matrix3::new(
            sigma * ixx_a + plate,
            -sigma * ixy_a,
            0.0,
            -sigma * ixy_a,
            sigma * iyy_a + plate,
            0.0,
            0.0,
            0.0,
            sigma * (ixx_a + iyy_a),
        );
        (m, Vector3::new(cx, cy, t / 2.0), inertia)
    }
}

/// Draw a frame's pose in the pocket (relative to the pocket floor's centre): uniform within the
/// scenario's play, or within the misplaced tail's for a `misplaced_fraction` of draws, turned
/// by a further 180° for a `turned_fraction` of draws; the offset is then clamped so that the
/// rotated outline stays inside the pocket. A frame that does not fit the pocket at its drawn
/// turn along an axis is laid as a real one falls: its lower end in the pocket against the wall
/// on the side of its drawn offset, the other end over the rim, let go just above the rim's top
/// so that it comes to rest tilted on it.
pub(crate) fn draw_placement(rng: &mut ChaCha8Rng, placement: &Placement, pallet: &Pallet, model: &FrameModel) -> Isometry3<f64> {
    let misplaced = rng.random::<f64>() < placement.misplaced_fraction;
    let (off_mm, ang_deg) =
        if misplaced { (placement.misplaced_offset_mm, placement.misplaced_angle_deg) } else { (placement.offset_mm, placement.angle_deg) };
    let dx = rng.random_range(-1.0..=1.0) * off_mm * 1e-3;
    let dy = rng.random_range(-1.0..=1.0) * off_mm * 1e-3;
    let mut th = rng.random_range(-1.0..=1.0) * ang_deg.to_radians();
    // Drawn only where asked for, so that the other draws stay what they were.
    if placement.turned_fraction > 0.0 && rng.random::<f64>() < placement.turned_fraction {
        th += std::f64::consts::PI;
    }
    let (c, s) = (th.cos(), th.sin());
    let outline = model.outline.to_polygon(1e-4);
    let (mut hx, mut hy) = (0.0f64, 0.0f64);
    for p in &outline.points {
        hx = hx.max((c * p.x - s * p.y).abs());
        hy = hy.max((s * p.x + c * p.y).abs());
    }
    let room_x = pallet.pocket_mm[0] * 1e-3 / 2.0 - hx - POCKET_CLEARANCE_M;
    let room_y = pallet.pocket_mm[1] * 1e-3 / 2.0 - hy - POCKET_CLEARANCE_M;
    // Within the room the drawn offset, clamped to it; without room, against the wall.
    let lay = |d: f64, room: f64| if room >= 0.0 { d.clamp(-room, room) } else { -room * if d < 0.0 { -1.0 } else { 1.0 } };
    let lift = if room_x < 0.0 || room_y < 0.0 { pallet.pocket_depth_mm * 1e-3 + RIM_DROP_M } else { 0.0 };
    Isometry3::from_parts(Translation3::new(lay(dx, room_x), lay(dy, room_y), lift), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), th))
}

/// The place fixture at P3: a fixed plate whose top is at `layout.fixture_height_mm`; returns its
/// collider.
pub(crate) fn build_fixture(phys: &mut PhysicsWorld, spec: &ScenarioFile, body: RigidBodyHandle) -> ColliderHandle {
    let [pl, pw] = spec.pallet.pocket_mm.map(|v| v * 1e-3);
    let pose = fixture_pose(spec) * Translation3::new(0.0, 0.0, -FIXTURE_THICKNESS_M / 2.0);
    let co = ColliderBuilder::cuboid((pl / 2.0) as Real, (pw / 2.0) as Real, (FIXTURE_THICKNESS_M / 2.0) as Real)
        .position(to_pose(&pose))
        .friction(FRAME_FRICTION);
    phys.insert_collider(co, Some(body))
}

/// The fixture's frame: the centre of its top face, turned by `layout.place_yaw_deg` about z.
pub(crate) fn fixture_pose(spec: &ScenarioFile) -> Isometry3<f64> {
    let l = &spec.layout;
    Isometry3::new(Vector3::new(l.place_station_mm[0] * 1e-3, l.place_station_mm[1] * 1e-3, l.fixture_height_mm * 1e-3), Vector3::z() * l.place_yaw_deg.to_radians())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{ASSETS_DIR, resolve_frame};

    #[test]
    fn a_ray_over_a_hole_misses_the_frame_collider_and_one_over_material_hits_its_top() {
        for name in ["frame-a", "frame-b", "frame-c", "frame-d"] {
            let model = FrameModel::load(&resolve_frame(name, std::path::Path::new(ASSETS_DIR))).unwrap();
            let mesh = FrameMesh::build(&model).unwrap();
            let (mass, com, inertia) = mesh.mass_properties(&model);
            assert!((mass - model.mass_kg()).abs() < 1e-12 && inertia[(2, 2)] > 0.0 && com.z == model.thickness_m / 2.0);
            let shape = SharedShape::trimesh(mesh.vertices, mesh.triangles).unwrap();
            let down = |x: f64, y: f64| Ray::new(Vector::new(x as Real, y as Real, 0.01), Vector::new(0.0, 0.0, -1.0));
            for hole in &model.holes {
                let c = hole.center();
                assert!(shape.cast_ray(&Pose::IDENTITY, &down(c.x, c.y), 1.0, false).is_none(), "{name}: a ray through the hole at {c:?} hits");
            }
            let (lo, hi) = model.outline.bounding_box();
            let mut hits = 0;
            for i in 0..40 {
                for j in 0..20 {
                    let p = Point2::new(lo.x + (hi.x - lo.x) * (i as f64 + 0.5) / 40.0, lo.y + (hi.y - lo.y) * (j as f64 + 0.5) / 20.0);
                    // Skip points within a tessellation chord of an edge.
                    let edge = model.outline.signed_distance(p).abs().min(model.holes.iter().map(|h| h.signed_distance(p).abs()).fold(f64::MAX, f64::min));
                    if edge < 1e-4 {
                        continue;
                    }
                    let hit = shape.cast_ray(&Pose::IDENTITY, &down(p.x, p.y), 1.0, false);
                    assert_eq!(hit.is_some(), model.is_material(p), "{name} at {p:?}");
                    if let Some(t) = hit {
                        assert!((0.01 - t as f64 - model.thickness_m).abs() < 1e-6, "{name}: the top face is at the thickness");
                        hits += 1;
                    }
                }
            }
            assert!(hits > 300, "{name}: {hits}");
        }
    }
}
