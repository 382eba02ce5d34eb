//! The suction head's vacuum model: seal detection from the real geometry, and the force balance
//! that decides whether a grip survives the pick-and-place motion.

use celltwin::scenario::{FrameModel, Scenario};
use celltwin::world::{CellIo, GantryTarget, Station, World};
use nalgebra::{Isometry3, Point3, Vector3};

/// A plain plate with two cup-sized holes (radius 5 mm > the 4 mm cups) where a centred nozzle
/// square's (+x, +y) and (−x, −y) nozzles land.
const TEST_FRAME: &str = r#"
name = "two-holes"
thickness_mm = 1.5
[outline]
kind = "rounded_rect"
length_mm = 145.0
width_mm = 70.0
corner_radius_mm = 6.0
[[holes]]
kind = "circle"
center_mm = [18.0, 18.0]
radius_mm = 5.0
[[holes]]
kind = "circle"
center_mm = [-18.0, -18.0]
radius_mm = 5.0
"#;

fn scenario() -> Scenario {
    let mut s = Scenario::default_embedded().unwrap();
    s.frames = vec![FrameModel::parse(std::path::Path::new("two-holes.toml"), TEST_FRAME).unwrap()];
    s
}

fn settle(w: &mut World) {
    let t0 = w.time_s();
    while !w.port().observe().gantry.in_position {
        w.step();
        assert!(w.time_s() - t0 < 10.0);
    }
}

/// The Z stroke that puts the nozzle tips on a frame whose top face is at `top_z`.
fn z_for_top(s: &Scenario, top_z: f64) -> f64 {
    s.spec.gantry.z_zero_height_mm * 1e-3 - top_z
}

/// Move the TCP over frame-local point `grip` (m) at frame-local angle `angle`, tips on the top.
fn over(w: &mut World, s: &Scenario, grip: [f64; 2], angle: f64, frame: usize) {
    let pose = w.truth().frames[frame].pose;
    let p = pose * Point3::new(grip[0], grip[1], 1.5e-3);
    let yaw = pose.rotation.euler_angles().2 + angle;
    let mut port = w.port();
    port.move_gantry(GantryTarget { x_m: p.x, y_m: p.y, z_m: 0.05, r_rad: yaw }).unwrap();
    settle(w);
    w.port().move_gantry(GantryTarget { x_m: p.x, y_m: p.y, z_m: z_for_top(s, p.z), r_rad: yaw }).unwrap();
    settle(w);
}

fn seal_at(grip_mm: [f64; 2]) -> ([f64; 4], [bool; 4]) {
    let s = scenario();
    let mut w = World::for_trial(&s, 0).unwrap();
    let fixture = w.truth().fixture;
    w.add_frame_at(0, fixture).unwrap();
    w.run_for(0.2);
    over(&mut w, &s, grip_mm.map(|v| v * 1e-3), 0.0, 0);
    w.port().set_vacuum(true);
    w.step();
    (w.truth().seal.fractions, w.port().observe().io.vacuum_ok)
}

#[test]
fn nozzles_on_material_seal_and_one_centred_on_a_hole_as_large_as_its_cup_does_not() {
    let (f, ok) = seal_at([0.0, 0.0]);
    eprintln!("centred: sealed fractions {f:?}, vacuum switches {ok:?}");
    assert_eq!(f, [0.0, 1.0, 0.0, 1.0]);
    assert_eq!(ok, [false, true, false, true]);
}

#[test]
fn a_nozzle_half_over_the_edge_seals_half() {
    // The TCP 17 mm below the centre puts nozzles 2 and 3 (y = −18 mm) on the edge at y = −35 mm.
    let (f, ok) = seal_at([0.0, -17.0]);
    eprintln!("over the edge: sealed fractions {f:?}, vacuum switches {ok:?}");
    assert_eq!(&f[..2], &[1.0, 1.0]);
    for v in &f[2..] {
        assert!((v - 0.5).abs() < 0.06, "{f:?}");
    }
    assert_eq!(ok, [true, true, false, false]);
}

/// Pick the frame from a clamped pallet at the loading station with the grip (`grip_angle` about
/// the frame centre), carry it P1 → P2 (turn by 90°) → P3 and place it; returns the largest
/// displacement of the frame's corners in the head frame while carried, whether it was still held
/// at P3, and the placed pose on the fixture.
fn pick_and_place(accel_mm_s2: f64, speed_mm_s: f64, grip_angle: f64) -> (f64, bool, Option<Isometry3<f64>>, u32) {
    let mut s = scenario();
    s.spec.gantry.max_accel_mm_s2 = accel_mm_s2;
    s.spec.gantry.max_speed_mm_s = speed_mm_s;
    let mut w = World::for_trial(&s, 5).unwrap();
    w.add_pallet(-0.15, Some(0)).unwrap();
    w.run_for(5.0);
    assert!(w.port().observe().io.loading.pallet_present);
    w.port().set_clamp(Station::Loading, true);
    over(&mut w, &s, [0.0, 0.0], grip_angle, 0);
    w.port().set_vacuum(true);
    w.run_for(0.1);
    assert!(w.truth().seal.holding.is_some(), "gripped at P1: {:?}", w.truth().seal);
    let corners = [[-0.0725, -0.035], [0.0725, -0.035], [0.0725, 0.035], [-0.0725, 0.035]].map(|c| Point3::new(c[0], c[1], 0.0));
    let rel = |w: &World| {
        let t = w.truth();
        t.tcp.inverse() * t.frames[0].pose
    };
    let rel0 = rel(&w);
    let mut worst = 0.0f64;
    let mut track = |w: &World| {
        let r = rel(w);
        for c in &corners {
            let d = ((r * c) - (rel0 * c)).norm();
            worst = worst.max(d);
        }
    };
    let fixture = w.truth().fixture;
    let enc = w.port().observe().gantry.position;
    let p2 = GantryTarget { x_m: 0.9, y_m: 0.25, z_m: 0.0, r_rad: enc.r_rad + std::f64::consts::FRAC_PI_2 };
    let place_r = p2.r_rad;
    let p3 = GantryTarget { x_m: fixture.translation.x, y_m: fixture.translation.y, z_m: 0.0, r_rad: place_r };
    // Down to 0.3 mm above the fixture (clear of the gantry's ±0.1 mm), then release.
    let p3_down = GantryTarget { z_m: z_for_top(&s, fixture.translation.z + 1.8e-3), ..p3 };
    for target in [GantryTarget { z_m: 0.0, ..enc }, p2, p3, p3_down] {
        w.port().move_gantry(target).unwrap();
        while !w.port().observe().gantry.in_position {
            w.step();
            track(&w);
        }
    }
    let held = w.truth().seal.holding.is_some();
    w.port().set_vacuum(false);
    w.run_for(0.5);
    let t = w.truth();
    (worst, held, t.frames[0].placed, t.seal.drops)
}

#[test]
fn a_four_nozzle_grip_survives_pick_and_place_at_the_acceleration_limits_and_moves_under_50_um_in_the_head() {
    // Turned 45°, the nozzles clear both holes.
    let (worst, held, placed, drops) = pick_and_place(5000.0, 1000.0, std::f64::consts::FRAC_PI_4);
    eprintln!("4 nozzles at 5 m/s²: part moved {:.4} mm in the head, held {held}, drops {drops}, placed {placed:?}", worst * 1e3);
    assert!(held && drops == 0 && worst < 5e-5, "{worst}");
    let placed = placed.expect("the frame lies on the fixture");
    assert!(placed.translation.vector.xy().norm() < 0.05, "{placed:?}");
    // At 5 g the four cups still hold (the fixed joint's solver error grows with the load).
    let (worst, held, _, drops) = pick_and_place(50_000.0, 2000.0, std::f64::consts::FRAC_PI_4);
    eprintln!("4 nozzles at 50 m/s²: part moved {:.4} mm in the head, held {held}, drops {drops}", worst * 1e3);
    assert!(held && drops == 0 && worst < 2e-4, "{worst}");
}

#[test]
fn a_grip_with_two_nozzles_over_holes_holds_gently_but_drops_at_high_acceleration() {
    let (_, held, _, drops) = pick_and_place(5000.0, 1000.0, 0.0);
    eprintln!("2 nozzles at 5 m/s²: held {held}, drops {drops}");
    assert!(held && drops == 0);
    let (_, held, placed, drops) = pick_and_place(50_000.0, 2000.0, 0.0);
    eprintln!("2 nozzles at 50 m/s²: held {held}, drops {drops}, placed {placed:?}");
    assert!(!held && drops == 1 && placed.is_none());
}

#[test]
fn vacuum_off_releases_the_part() {
    let s = scenario();
    let mut w = World::for_trial(&s, 0).unwrap();
    let fixture = w.truth().fixture;
    w.add_frame_at(0, fixture * Isometry3::rotation(Vector3::z() * 0.1)).unwrap();
    w.run_for(0.2);
    over(&mut w, &s, [0.0, 0.0], std::f64::consts::FRAC_PI_4, 0);
    w.port().set_vacuum(true);
    w.step();
    assert!(w.truth().seal.holding.is_some());
    let here = w.port().observe().gantry.position;
    w.port().move_gantry(GantryTarget { z_m: 0.1, ..here }).unwrap();
    settle(&mut w);
    let lifted = w.truth().frames[0].pose.translation.z;
    assert!(lifted > fixture.translation.z + 0.05, "lifted to {lifted}");
    w.port().set_vacuum(false);
    w.run_for(0.5);
    let t = w.truth();
    assert!(t.seal.holding.is_none() && t.frames[0].pose.translation.z < fixture.translation.z + 0.01, "{:?}", t.frames[0].pose);
}
