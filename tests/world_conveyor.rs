//! The conveyor and its stations: belt speed, stopper, photo-eye, clamp; pallets and frames
//! leaving the cell.

use celltwin::scenario::Scenario;
use celltwin::world::{CellIo, FrameId, Station, VisualTag, World};

fn world(speed_mm_s: f64) -> World {
    let mut s = Scenario::default_embedded().unwrap();
    s.spec.conveyor.speed_mm_s = speed_mm_s;
    World::for_trial(&s, 0).unwrap()
}

#[test]
fn the_belt_carries_a_pallet_at_the_commanded_speed_within_one_percent() {
    for v in [10.0, 25.0, 40.0] {
        let mut w = world(v);
        let mut port = w.port();
        port.set_stopper(Station::Loading, false);
        port.set_stopper(Station::Unloading, false);
        w.add_pallet(-0.5, Some(0)).unwrap();
        w.run_for(1.0);
        let t0 = w.truth();
        w.run_for(2.0);
        let t1 = w.truth();
        let measured = (t1.pallets[0].pose.translation.x - t0.pallets[0].pose.translation.x) / 2.0 * 1e3;
        let in_pocket = |t: &celltwin::world::Truth| (t.pallets[0].pose.inverse() * t.frames[0].pose).translation.vector;
        let slide = (in_pocket(&t1) - in_pocket(&t0)).norm();
        eprintln!("belt {v} mm/s: pallet {measured:.4} mm/s ({:+.3} %), frame slid {:.5} mm in its pocket", (measured / v - 1.0) * 100.0, slide * 1e3);
        assert!((measured / v - 1.0).abs() < 0.01, "{v} mm/s commanded, {measured} mm/s measured");
        assert!(slide < 1e-5, "the frame rides with its pallet: slid {slide} m");
    }
}

#[test]
fn the_stopper_holds_a_pallet_at_the_loading_station_where_the_photo_eye_sees_it_and_the_clamp_holds_it() {
    let mut w = world(40.0);
    w.add_pallet(-0.2, Some(0)).unwrap();
    assert!(!w.port().observe().io.loading.pallet_present);
    w.run_for(6.0);
    let io = w.port().observe().io;
    assert!(io.loading.pallet_present && io.loading.stopper_up && !io.loading.clamped);
    let t = w.truth();
    let along = t.pallets[0].pose.translation.x - 0.6;
    eprintln!("pallet stopped {:.3} mm from the loading station, speed {:.4} mm/s", along * 1e3, t.pallets[0].speed_m_s * 1e3);
    assert!(along.abs() < 1e-3 && t.pallets[0].speed_m_s < 1e-4, "{along} m, {} m/s", t.pallets[0].speed_m_s);
    let mut port = w.port();
    port.set_clamp(Station::Loading, true);
    port.set_stopper(Station::Loading, false);
    assert!(port.observe().io.loading.clamped);
    let x0 = w.truth().pallets[0].pose.translation.x;
    w.run_for(1.0);
    assert_eq!(w.truth().pallets[0].pose.translation.x, x0, "a clamped pallet stays still");
    w.port().set_clamp(Station::Loading, false);
    w.run_for(3.0);
    let t = w.truth();
    assert!(t.pallets[0].pose.translation.x > x0 + 0.08, "released, the pallet flows on: {}", t.pallets[0].pose.translation.x);
    assert!(!w.port().observe().io.loading.pallet_present);
}

#[test]
fn a_released_pallet_flows_to_the_unloading_station_and_trips_its_photo_eye() {
    let mut w = world(40.0);
    w.add_pallet(-0.1, None).unwrap();
    w.run_for(4.0);
    let mut port = w.port();
    assert!(port.observe().io.loading.pallet_present && !port.observe().io.unloading.pallet_present);
    port.set_stopper(Station::Loading, false);
    w.run_for(12.0);
    let io = w.port().observe().io;
    assert!(!io.loading.pallet_present && io.unloading.pallet_present, "{io:?}");
    let x = w.truth().pallets[0].pose.translation.x;
    assert!((x - 1.0).abs() < 1e-3, "stopped at the unloading station (x = 1 m): {x}");
    w.port().set_clamp(Station::Unloading, true);
    assert!(w.port().observe().io.unloading.clamped && w.truth().pallets[0].clamped);
}

#[test]
fn a_pallet_and_frame_taken_away_leave_the_photo_eye_the_truth_and_the_scene_unless_clamped() {
    let mut w = world(0.0);
    let (pallet, frame) = w.add_pallet(0.0, Some(0)).unwrap();
    let frame = frame.unwrap();
    assert!(w.observe().io.loading.pallet_present, "the eye sees a pallet put across it at once");
    w.port().set_clamp(Station::Loading, true);
    assert!(w.take_away_pallet(pallet).is_err(), "a clamped pallet stays");
    w.port().set_clamp(Station::Loading, false);
    w.take_away_frame(frame).unwrap();
    w.take_away_pallet(pallet).unwrap();
    w.step();
    assert!(!w.observe().io.loading.pallet_present);
    let t = w.truth();
    assert!(t.frames.is_empty() && t.pallets.is_empty(), "{t:?}");
    assert!(!w.visual_poses().iter().any(|v| matches!(v.tag, VisualTag::Pallet(_) | VisualTag::Frame { .. })));
    assert!(w.take_away_frame(FrameId(5)).is_err());
}
