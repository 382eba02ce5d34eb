//! Acceptance of the grasp search (issue 5): for every shipped frame model placed at random poses
//! in an offline image, the plan's four cups lie on material of the TRUE geometry, d_offline is
//! stable across poses, and a frame without room for the cups is reported as infeasible.

use std::path::Path;

use celltwin::geom::P2;
use celltwin::grasp::area::circle_circle_area;
use celltwin::grasp::{GraspPlan, HoleShape, NozzleSquare, SearchMode, SearchParams, compare_modes, plan_grasp};
use celltwin::scenario::FrameModel;
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod grasp_common;
use grasp_common::*;

/// The smallest distance (m) from any cup's edge to a hole's or the outline's true edge, and
/// whether every sampled point of every cup lies on material.
fn true_clearance(model: &FrameModel, pose: Pose, plan: &GraspPlan) -> (f64, bool) {
    let mut clearance = f64::INFINITY;
    let mut on_material = true;
    for &n in &plan.nozzles {
        let c = pose.frame_of(n);
        clearance = clearance.min(cup_clearance(model, c));
        for ring in 0..=8 {
            for k in 0..64 {
                let a = std::f64::consts::TAU * k as f64 / 64.0;
                let p = c + Vector2::new(a.cos(), a.sin()) * (RADIUS_M * ring as f64 / 8.0);
                on_material &= model.is_material(p);
            }
        }
    }
    (clearance, on_material)
}

/// Distance (m) from the edge of a cup centred at frame-local `c` to the nearest true edge.
fn cup_clearance(model: &FrameModel, c: P2) -> f64 {
    model.holes.iter().map(|h| h.signed_distance(c)).fold(-model.outline.signed_distance(c), f64::min) - RADIUS_M
}

#[test]
fn every_shipped_frame_gets_four_cups_on_material_at_random_poses() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for model in shipped() {
        for i in 0..6 {
            let pose = Pose::random(&mut rng);
            let input = measure(&model, pose, i % 2 == 0);
            let both = compare_modes(&input, &square(), &SearchParams::new(SearchMode::MaxClearance, &square())).unwrap();
            for plan in [&both.paper, &both.max_clearance] {
                assert!(plan.feasible && plan.overlap_area == 0.0, "{} {:?}: S = {} px²", model.name, plan.mode, plan.overlap_area);
                let (clearance, on_material) = true_clearance(&model, pose, plan);
                // The measured polygons are inscribed in the true holes: a cup that touches one
                // may reach into the true hole by at most the chord error.
                assert!(clearance >= -SAGITTA_M, "{} {:?}: true clearance {:.4} mm", model.name, plan.mode, clearance * 1e3);
                assert!(on_material, "{} {:?}: a cup leaves the material", model.name, plan.mode);
                assert!((clearance - plan.clearance / PX_PER_M).abs() < 2.0 * SAGITTA_M, "{}: reported clearance", model.name);
            }
            assert!(both.max_clearance.clearance >= both.paper.clearance - 1e-9, "{}: max-clearance worse than the paper", model.name);
            if i == 0 {
                for p in [&both.paper, &both.max_clearance] {
                    eprintln!(
                        "{} {:?}: S = {} px², clearance {:.3} mm, {} nodes, offset {:.2} mm, gamma {:.2}°",
                        model.name, p.mode, p.overlap_area, p.clearance / PX_PER_M * 1e3, p.nodes_searched,
                        p.offset / PX_PER_M * 1e3, p.gamma.to_degrees()
                    );
                }
            }
        }
    }
}

#[test]
fn d_offline_is_stable_within_half_a_pixel_over_sixteen_noisy_poses() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for model in shipped() {
        for mode in [SearchMode::Paper, SearchMode::MaxClearance] {
            let d: Vec<f64> = (0..16)
                .map(|i| {
                    let mut input = measure(&model, Pose::random(&mut rng), i % 2 == 1);
                    // The vision's error on the frame's centre and angle.
                    input.outline.center += Vector2::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1));
                    input.outline.angle_rad += rng.random_range(-0.01f64..0.01).to_radians();
                    plan_grasp(&input, &square(), &SearchParams::new(mode, &square())).unwrap().d_offline
                })
                .collect();
            let spread = d.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - d.iter().cloned().fold(f64::INFINITY, f64::min);
            eprintln!("{} {mode:?}: d_offline {:.2} px, spread {spread:.3} px", model.name, d[0]);
            assert!(spread <= 0.5, "{} {mode:?}: d_offline spread {spread} px", model.name);
        }
    }
}

#[test]
fn vartheta_and_d_offline_locate_the_grasp_from_the_lower_right_corner() {
    let model = &shipped()[0];
    let pose = Pose { center: P2::new(1296.0, 972.0), theta: 10f64.to_radians() };
    let plan = plan_grasp(&measure(model, pose, true), &square(), &SearchParams::new(SearchMode::MaxClearance, &square())).unwrap();
    let (_, hi) = model.outline.bounding_box();
    let p4 = pose.image_of(hi);
    let back = p4 - Vector2::new(plan.vartheta.cos(), plan.vartheta.sin()) * plan.d_offline;
    assert!((back - plan.center).norm() < 1e-9, "p4 − d·(cos ϑ, sin ϑ) is O_j");
    let centre = P2::from(plan.nozzles.iter().fold(Vector2::zeros(), |s, n| s + n.coords) / 4.0);
    assert!((centre - plan.center).norm() < 1e-9, "O_j is the nozzles' centre");
}

/// A frame whose middle is a dense grid of small holes: no cup of 8 mm fits between them.
const SIEVE: &str = r#"
name = "sieve"
thickness_mm = 1.5
[outline]
kind = "rounded_rect"
length_mm = 145.0
width_mm = 70.0
corner_radius_mm = 6.0
"#;

#[test]
fn a_frame_without_room_for_the_cups_is_infeasible_with_its_least_overlap_node() {
    let mut text = SIEVE.to_string();
    for i in -10..=10 {
        for j in -6..=6 {
            text += &format!("[[holes]]\nkind = \"circle\"\ncenter_mm = [{}, {}]\nradius_mm = 1.5\n", 5.0 * i as f64, 5.0 * j as f64);
        }
    }
    let model = FrameModel::parse(Path::new("sieve.toml"), &text).unwrap();
    let pose = Pose { center: P2::new(1200.0, 900.0), theta: 5f64.to_radians() };
    let input = measure(&model, pose, true);
    let sq = square();
    let both = compare_modes(&input, &sq, &SearchParams::new(SearchMode::Paper, &sq)).unwrap();
    let centred = {
        let mut params = SearchParams::new(SearchMode::Paper, &sq);
        params.max_translation = 0.0;
        params.max_rotation_rad = 0.0;
        plan_grasp(&input, &sq, &params).unwrap()
    };
    assert_eq!(centred.nodes_searched, 1);
    for plan in [&both.paper, &both.max_clearance] {
        assert!(!plan.feasible && plan.overlap_area > 0.0, "{:?}", plan.mode);
        assert!(plan.clearance < 0.0);
        assert!(plan.overlap_area <= centred.overlap_area, "the best node is no worse than the centre");
        assert!(plan.nodes_searched > 1000, "{:?}: the whole lattice is searched, not {}", plan.mode, plan.nodes_searched);
        // S against the true holes (all circles here, so the lens areas are the truth).
        let truth: f64 = plan
            .nozzles
            .iter()
            .flat_map(|&n| model.holes.iter().map(move |h| (n, h)))
            .map(|(n, h)| match h {
                celltwin::geom::Shape::Circle { center, radius } => circle_circle_area(pose.frame_of(n), RADIUS_M, *center, *radius),
                _ => unreachable!("the sieve has only circles"),
            })
            .sum();
        assert!((plan.overlap_area / (PX_PER_M * PX_PER_M) - truth).abs() < 1e-9 * truth, "{:?}: S", plan.mode);
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let model = &shipped()[0];
    let mut input = measure(model, Pose { center: P2::new(1000.0, 900.0), theta: 0.0 }, true);
    let sq = square();
    let params = SearchParams::new(SearchMode::MaxClearance, &sq);
    let wide = NozzleSquare { pitch: sq.pitch, radius: sq.pitch };
    assert!(plan_grasp(&input, &wide, &params).unwrap_err().to_string().contains("square"));
    let mut fine = params;
    fine.omega = 1e-9;
    assert!(plan_grasp(&input, &sq, &fine).unwrap_err().to_string().contains("params"));
    input.holes.push(HoleShape::Circle { center: P2::new(f64::NAN, 0.0), radius: 3.0 });
    let e = plan_grasp(&input, &sq, &params).unwrap_err().to_string();
    assert!(e.contains(&format!("holes[{}]", input.holes.len() - 1)), "{e}");
}

#[test]
fn max_clearance_comes_within_the_tie_of_a_fine_brute_force_over_the_true_geometry() {
    let pose = Pose { center: P2::new(1296.0, 972.0), theta: 0.0 };
    let sq = square();
    let params = SearchParams::new(SearchMode::MaxClearance, &sq);
    let cap = RADIUS_M;
    for model in shipped() {
        let plan = plan_grasp(&measure(&model, pose, false), &sq, &params).unwrap();
        let (found, _) = true_clearance(&model, pose, &plan);
        // Every placement of the constrained domain on a grid of 0.25 mm × 0.25°.
        let h = PITCH_M / 2.0;
        let mut best = f64::NEG_INFINITY;
        for i in -60..=60 {
            let g = (0.25 * i as f64).to_radians();
            let limit = h * (g.cos() - g.sin().abs());
            for k in -72..=72 {
                let t = 0.00025 * k as f64;
                if t.abs() >= limit {
                    continue;
                }
                let rot = nalgebra::Rotation2::new(g);
                let c = [(h, h), (-h, h), (-h, -h), (h, -h)]
                    .iter()
                    .map(|&(x, y)| cup_clearance(&model, P2::new(t, 0.0) + rot * Vector2::new(x, y)))
                    .fold(f64::INFINITY, f64::min);
                best = best.max(c.min(cap));
            }
        }
        eprintln!("{}: max-clearance {:.4} mm, brute force {:.4} mm", model.name, found.min(cap) * 1e3, best * 1e3);
        // The search counts clearances within 1 % of the cup radius as ties, twice over (the
        // lattice's choice, then the slide towards the centre).
        assert!(found.min(cap) >= best - 2.0 * 0.01 * RADIUS_M - 1e-6, "{}: {found} vs {best}", model.name);
    }
}
