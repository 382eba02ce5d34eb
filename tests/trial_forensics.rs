//! Failure forensics: each failure class forced in the twin, and the record names the physical
//! cause and the stage — a cup over a hole (a plan moved onto frame-a's screw holes), a vision
//! error beyond tolerance (a nine-point map 2.5 mm off), a frame resting tilted on the pocket's
//! rim (frame-long in a deep 158 mm pocket), and a release that drags the frame (the vacuum cut
//! while the head still sweeps over the fixture).

use celltwin::control::{CycleReport, Guidance, PoseMm, StageWall};
use celltwin::fit;
use celltwin::scenario::{ASSETS_DIR, FrameModel, Scenario, resolve_frame};
use celltwin::trial::forensics::{Cause, Context, LeakPlace, Recorder, Stage};
use celltwin::trial::{OutcomeClass, PipelineOptions, Twin};
use celltwin::world::{CellIo, GantryTarget, World};
use nalgebra::{Isometry2, Vector2};
use std::path::Path;

/// A scenario whose calibrations are quick to perform (a coarse camera grid): the failures
/// forced here do not depend on their last micrometres.
fn quick(mut s: Scenario) -> Scenario {
    s.spec.calibration.grid_stations = [5, 4];
    s.spec.calibration.laser_alignments = 4;
    s
}

#[test]
fn a_cup_over_a_hole_and_a_vision_error_beyond_tolerance_are_named_with_their_stage() {
    let s = quick(Scenario::default_embedded().unwrap());
    let mut twin = Twin::new(&s, PipelineOptions::default()).unwrap();
    let planned = twin.setup.plans[0].clone();
    // The nozzle square centred on frame-a, square to it: its cups land on the screw holes at
    // (18, 18) and (−18, −18) that the changeover's plan avoids.
    let plan = &mut twin.setup.plans[0];
    plan.grip = plan.centre;
    plan.gamma_deg = 0.0;
    plan.grip_local_mm = [0.0, 0.0];
    let r = twin.run_trial(0).unwrap().record;
    eprintln!("{:?}: {}", r.outcome.class, r.outcome.cause);
    assert_eq!(r.outcome.class, OutcomeClass::SlippedOrDropped);
    let f = r.forensics.as_ref().unwrap();
    let finding = f.finding.as_ref().unwrap();
    assert_eq!((finding.cause, finding.stage), (Cause::CupOverHole, Stage::Plan), "{finding:?}");
    let pick = f.pick.as_ref().unwrap();
    assert!(pick.cups.iter().filter(|c| c.sealed_fraction < 0.95).count() >= 1, "{pick:?}");
    let over: Vec<usize> = pick.cups.iter().flat_map(|c| c.leaks.iter()).filter_map(|l| match l.place {
        LeakPlace::Hole { index } => Some(index),
        _ => None,
    }).collect();
    // holes[4] is the screw at (18, 18), holes[5] the one at (−18, −18).
    assert!(over.contains(&4) || over.contains(&5), "{pick:?}");
    assert!(r.outcome.cause.contains("cup_over_hole (plan)") && r.outcome.cause.contains("holes["), "{}", r.outcome.cause);

    // The plan as made, and a nine-point map that puts every measurement 2.5 mm off in x.
    twin.setup.plans[0] = planned;
    twin.setup.map.m[0][2] += 2.5;
    let r = twin.run_trial(1).unwrap().record;
    eprintln!("{:?}: {}", r.outcome.class, r.outcome.cause);
    assert_eq!(r.outcome.class, OutcomeClass::PlacedOutOfTolerance);
    let f = r.forensics.as_ref().unwrap();
    let finding = f.finding.as_ref().unwrap();
    assert_eq!((finding.cause, finding.stage), (Cause::VisionError, Stage::Vision), "{finding:?}");
    let vision = f.stages.iter().find(|s| s.stage == Stage::Vision).unwrap();
    assert!((vision.x_mm.abs() - 2.5).abs() < 0.3, "{vision:?}");
    let total: f64 = f.stages.iter().map(|s| s.x_mm).sum();
    let placed = r.truth.placed.unwrap();
    assert!((total - placed.x_mm).abs() < 1e-6, "the stages' shares add up to the place error: {total} vs {}", placed.x_mm);
}

#[test]
fn a_frame_resting_tilted_on_the_rim_is_named_as_the_cause_with_the_stage_that_moved_it() {
    let mut s = Scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/grasping-4x50.toml"))).unwrap();
    // frame-long does not fit this 158 mm pocket at any turn; a 2.5 mm deep pocket tilts it by
    // about 1° on the rim.
    s.frames = vec![FrameModel::load(&resolve_frame("frame-long", Path::new(ASSETS_DIR))).unwrap()];
    s.spec.frames = vec!["frame-long".into()];
    s.spec.pallet.pocket_depth_mm = 2.5;
    let misfit = fit::check(&s.spec, &s.frames[0], &fit::nominal_plan(&s.spec, &s.frames[0]).unwrap(), Default::default());
    assert!(!misfit.fits(), "the fit check says it rides the rim before any trial");
    let twin = Twin::new(&quick(s), PipelineOptions::default()).unwrap();
    let failed = (0..4).map(|i| twin.run_trial(i).unwrap().record).find(|r| r.outcome.class != OutcomeClass::Success).expect("a tilted frame fails within four trials");
    eprintln!("trial {}: {:?}: {}", failed.trial, failed.outcome.class, failed.outcome.cause);
    let f = failed.forensics.as_ref().unwrap();
    let finding = f.finding.as_ref().unwrap();
    assert_eq!(finding.cause, Cause::FrameTilted, "{finding:?}");
    assert!(f.chain.at_exposure.unwrap().tilt_deg > 0.5, "{:?}", f.chain);
    assert!(f.contacts.iter().any(|c| c.stage == Stage::Arrival && c.bodies.iter().any(|b| b.contains("rim"))), "{:?}", f.contacts);
    assert!(finding.summary.contains("rim"), "{}", finding.summary);
    // The stage that moved it is named, and it is one after the frame left the pallet.
    assert!(finding.stage >= Stage::Carry, "{finding:?}");
}

/// Step `w` for `seconds`, the recorder watching.
fn run(w: &mut World, rec: &mut Recorder, seconds: f64) {
    for _ in 0..(seconds * 240.0).round() as usize {
        w.step();
        rec.after_step(w);
    }
}

#[test]
fn a_release_that_drags_the_frame_is_named_with_the_release_stage_and_the_fixture() {
    let mut s = Scenario::default_embedded().unwrap();
    s.spec.conveyor.speed_mm_s = 0.0;
    let model = s.frames[0].clone();
    let mut w = World::for_trial(&s, 0).unwrap();
    let (_, frame) = w.add_pallet(0.0, Some(0)).unwrap();
    let frame = frame.unwrap();
    let mut rec = Recorder::new(frame);
    run(&mut w, &mut rec, 0.5);
    rec.on_capture(&w);
    // The head over the drawing's plan, square to the true frame (a perfect vision).
    let plan = fit::nominal_plan(&s.spec, &model).unwrap();
    let f = w.truth().frames[0].pose;
    let yaw = f.rotation.euler_angles().2;
    let c = plan.cups_mm.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / 4.0, a[1] + p[1] / 4.0]);
    let grip = f * nalgebra::Point3::new(c[0] * 1e-3, c[1] * 1e-3, model.thickness_m);
    let z0 = s.spec.gantry.z_zero_height_mm * 1e-3;
    let at = |x: f64, y: f64, z: f64| GantryTarget { x_m: x, y_m: y, z_m: z, r_rad: yaw + plan.gamma_deg.to_radians() };
    let pick = at(grip.x, grip.y, z0 - grip.z + 5e-4);
    let go = |w: &mut World, rec: &mut Recorder, t: GantryTarget, seconds: f64| {
        rec.on_move(w);
        w.port().move_gantry(t).unwrap();
        run(w, rec, seconds);
    };
    go(&mut w, &mut rec, at(grip.x, grip.y, 0.0), 1.0);
    go(&mut w, &mut rec, pick, 0.5);
    rec.on_vacuum(&w, true);
    w.port().set_vacuum(true);
    run(&mut w, &mut rec, 0.1);
    assert_eq!(w.seal().holding, Some(frame), "the drawing's plan seals");
    // The commanded place: the head where it puts the frame, as it holds it, on the fixture.
    let planar = |x: f64, y: f64, yaw: f64| Isometry2::new(Vector2::new(x, y), yaw);
    let fixture = w.truth().fixture;
    let h1 = planar(pick.x_m, pick.y_m, pick.r_rad);
    let estimate = planar(f.translation.x, f.translation.y, yaw);
    let h3 = planar(fixture.translation.x, fixture.translation.y, fixture.rotation.euler_angles().2) * (h1.inverse() * estimate).inverse();
    let place_z = z0 - (fixture.translation.z + model.thickness_m + 2e-4);
    let over = |dx: f64, z: f64| GantryTarget { x_m: h3.translation.x + dx, y_m: h3.translation.y, z_m: z, r_rad: h3.rotation.angle() };
    go(&mut w, &mut rec, at(grip.x, grip.y, 0.0), 0.5);
    go(&mut w, &mut rec, over(-0.02, 0.0), 1.5);
    go(&mut w, &mut rec, over(-0.02, place_z), 0.5);
    // Sweeping across the fixture, the vacuum is cut half way: the frame leaves at the head's speed.
    rec.on_move(&w);
    w.port().move_gantry(over(0.02, place_z)).unwrap();
    run(&mut w, &mut rec, 0.09);
    rec.on_vacuum(&w, false);
    w.port().set_vacuum(false);
    run(&mut w, &mut rec, 0.3);
    go(&mut w, &mut rec, over(0.02, 0.0), 1.0);
    let placed = w.truth().frames[0].placed;
    eprintln!("placed relative to the fixture: {placed:?}");
    let mm = |t: &GantryTarget| PoseMm { x_mm: t.x_m * 1e3, y_mm: t.y_m * 1e3, z_mm: t.z_m * 1e3, r_deg: t.r_rad.to_degrees() };
    let (p1, p3) = (mm(&pick), mm(&over(0.0, place_z)));
    let report = CycleReport {
        model: model.name.clone(),
        guidance: Some(Guidance {
            mark1_px: [0.0, 0.0],
            theta_deg: 0.0,
            score: None,
            mark2_px: [0.0, 0.0],
            tcp_px: None,
            grip_mm: [p1.x_mm, p1.y_mm],
            // A perfect estimate: the frame where it truly lay.
            frame_centre_mm: [f.translation.x * 1e3, f.translation.y * 1e3],
            frame_yaw_deg: yaw.to_degrees(),
            cup_angle_deg: p1.r_deg,
            p1,
            p2: p3,
            p3,
        }),
        switches_at_pick: Some([true; 4]),
        fault: None,
        pallet_in_s: None,
        clamped_s: None,
        released_s: None,
        head_adjusted: true,
        wall: StageWall::default(),
    };
    let class = if placed.is_some() { OutcomeClass::PlacedOutOfTolerance } else { OutcomeClass::SlippedOrDropped };
    let forensics = rec.finish(&w, &Context { model: &model, spec: &s.spec, report: &report, gamma_deg: plan.gamma_deg, class });
    let finding = forensics.finding.as_ref().unwrap();
    eprintln!("{finding:?}\n{:?}", forensics.stages);
    assert_eq!((finding.cause, finding.stage), (Cause::ReleaseMotion, Stage::Release), "{finding:?}");
    assert!(forensics.contacts.iter().any(|c| c.stage >= Stage::Release && c.bodies.iter().any(|b| b == "place fixture")), "{:?}", forensics.contacts);
    let release = forensics.stages.iter().find(|s| s.stage == Stage::Release).unwrap();
    assert!(release.x_mm > 3.0, "the frame left in the sweep's direction: {release:?}");
}
