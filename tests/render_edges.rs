//! Anti-aliasing turns an edge into an area-coverage ramp, so that sub-pixel positions mean
//! something: the edge position recovered from the coverage summed across a straight edge
//! must match the true position, per image row and for a line fitted along the edge.

use celltwin::render::{Antialiasing, Camera, Instance, Intrinsics, Mesh, Renderer, RingLight, Scene};
use nalgebra::{Isometry3, Vector3};

const WIDTH: u32 = 200;
const HEIGHT: u32 = 100;
/// Sub-pixel phases of the edge tried per angle.
const PHASES: usize = 16;

/// Per-row edge errors (max |e|) and the error of the line fitted through them at the middle row,
/// px, over phases, for an edge at `angle_deg` from the image's v axis.
fn edge_errors(renderer: &Renderer, angle_deg: f64) -> (f64, f64) {
    // 1 mm = 1 px: fx = 1000 px at 1 m.
    let intrinsics = Intrinsics { width: WIDTH, height: HEIGHT, fx: 1000.0, fy: 1000.0, cx: 99.5, cy: 49.5, k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 };
    let camera = Camera::looking_down(intrinsics, Vector3::new(0.0, 0.0, 1.0), 0.0);
    let plate = renderer.upload(&Mesh::cuboid([0.4, 0.4, 1e-6]).unwrap()).unwrap();
    let light = RingLight { intensity: 0.0, radius_m: 0.0, ambient: 1.0, working_distance_m: 1.0 };
    let tan = angle_deg.to_radians().tan();
    let (mut worst_row, mut worst_line) = (0.0f64, 0.0f64);
    for phase in 0..PHASES {
        // The plate's left edge passes through pixel u0 at the middle row (v = 49.5), tilted.
        let u0 = 100.0 + phase as f64 / PHASES as f64;
        let angle = angle_deg.to_radians();
        // Edge through (u0 − 99.5, 0) mm in the cell frame (v runs along −y), plate to its right.
        let edge_x = (u0 - 99.5) * 1e-3;
        let centre = Vector3::new(edge_x + 0.2 * angle.cos(), 0.2 * angle.sin(), 0.0);
        let pose = Isometry3::new(centre, Vector3::z() * angle);
        let scene = Scene { instances: vec![Instance { mesh: plate, pose_world_from_model: pose, albedo: 1.0 }], light };
        let image = renderer.render_ideal(&scene, &camera, 1.0, false).unwrap().image;
        let (mut n, mut sv, mut se, mut svv, mut sve) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for v in 20..80u32 {
            // True edge position at this row's centre: u = u0 + (v − 49.5)·tan (v runs along −y).
            let truth = u0 + (v as f64 - 49.5) * tan;
            let coverage: f64 = (0..WIDTH).map(|u| image.get_pixel(u, v).0[0] as f64 / 255.0).sum();
            let found = WIDTH as f64 - 0.5 - coverage;
            worst_row = worst_row.max((found - truth).abs());
            let dv = v as f64 - 49.5;
            (n, sv, se, svv, sve) = (n + 1.0, sv + dv, se + found, svv + dv * dv, sve + dv * found);
        }
        let slope = (n * sve - sv * se) / (n * svv - sv * sv);
        let at_middle = (se - slope * sv) / n;
        worst_line = worst_line.max((at_middle - u0).abs());
    }
    (worst_row, worst_line)
}

/// Anti-aliasing settings compared, with the worst error (px) an axis-aligned edge may have: half
/// the spacing of the distinct sample positions along the axis (1 sample: 1/2 px; MSAA 4's
/// rotated grid or 4 ordered supersamples: 1/8 px; MSAA 4 × 2² supersamples: 1/16 px; ...).
const SETTINGS: [(u32, u32, f64); 6] = [(1, 1, 0.5), (4, 1, 0.125), (1, 2, 0.25), (4, 2, 0.0625), (1, 4, 0.125), (4, 4, 0.03125)];

#[test]
fn edge_positions_follow_the_area_coverage_of_each_antialiasing_setting() {
    for (msaa, supersample, pattern_limit) in SETTINGS {
        let renderer = Renderer::new(Antialiasing::sampled(msaa, supersample)).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
        for angle in [0.0, 0.5, 3.0, 20.0] {
            let (row, line) = edge_errors(&renderer, angle);
            println!("{} msaa {msaa} × supersample {supersample}, edge at {angle:4.1}°: max row error {row:.4} px, line error {line:.4} px", renderer.backend());
            if angle == 0.0 {
                // 1/255 grey-level quantisation adds up to ~0.005 px over the summed window.
                assert!(row <= pattern_limit + 0.005, "msaa {msaa} × {supersample}: axis-aligned edge error {row} px");
            } else if msaa * supersample * supersample >= 4 {
                // A tilted edge sweeps the sample pattern: its fitted line is far finer.
                assert!(line < 0.015, "msaa {msaa} × {supersample}: line error {line} px at {angle}°");
            }
        }
    }
}

/// The default, analytic coverage along feature edges over a one-sample render: no sample
/// pattern, so every angle and phase, the axis-aligned edge included, is exact up to the 8-bit
/// quantisation of the coverage (≤ 1/510 per pixel; a few thousandths of a pixel over a row).
#[test]
fn analytic_edges_are_exact_at_every_angle_and_phase() {
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    for angle in [0.0, 0.5, 3.0, 20.0, 44.0, 46.0] {
        let (row, line) = edge_errors(&renderer, angle);
        println!("{} analytic edges, edge at {angle:4.1}°: max row error {row:.4} px, line error {line:.4} px", renderer.backend());
        // Past 45° the edge's coverage is exact per column, not per row: the row sums measured
        // here spread it over two rows, but the fitted line is still exact.
        let row_limit = if angle < 45.0 { 0.005 } else { 0.05 };
        assert!(row <= row_limit && line <= 0.005, "analytic edges at {angle}°: row error {row} px, line error {line} px");
    }
}
