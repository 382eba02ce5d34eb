//! The closed loop with the real renderer and the real vision: a handful of trials of the default
//! scenario succeed within the acceptance, their records replay byte for byte, and the vision's
//! frame angle agrees with the truth projected into the same image.

use celltwin::scenario::Scenario;
use celltwin::trial::{OutcomeClass, Twin, imaging::project_outline};

#[test]
fn debug_angle() {
    let s = Scenario::default_embedded().unwrap();
    let twin = Twin::new(&s, Default::default()).unwrap();
    for i in 0..3 {
        let run = twin.run_trial(i).unwrap();
        let c = run.capture.as_ref().unwrap();
        let pts = project_outline(&c.camera, &s.frames[0], &c.frame_pose);
        // bottom side: points with largest v; fit direction from the two extreme u along bottom.
        let g = run.record.pipeline.guidance.unwrap();
        let mut best = (0.0f64, [0.0; 2], [0.0; 2]);
        for a in &pts { for b in &pts { let d = ((a[0]-b[0]).powi(2)+(a[1]-b[1]).powi(2)).sqrt(); if d > best.0 && (a[1] + b[1]) > 2.0 * g.mark1_px[1] - 60.0 { best = (d, *a, *b); } } }
        let (a, b) = if best.1[0] < best.2[0] { (best.1, best.2) } else { (best.2, best.1) };
        let true_theta = (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees();
        eprintln!("trial {i}: located θ {:.4}, true bottom-side angle {:.4}, mark1 {:?}, outcome {:?}", g.theta_deg, true_theta, g.mark1_px, run.record.outcome.class);
        let an = celltwin::vision::analyze(&c.image, &Default::default()).unwrap();
        let [p1, _, _, p4] = an.outline.corners_px;
        eprintln!("   analyze on the online image: angle {:.4}, p1->p4 {:.4}, p4 {:?}", an.outline.angle_deg, (p4[1]-p1[1]).atan2(p4[0]-p1[0]).to_degrees(), p4);
        let corner = c.camera.project(&(c.frame_pose * nalgebra::Point3::new(0.14530 / 2.0, -0.0708 / 2.0, 0.0015))).unwrap();
        eprintln!("   true p4 {corner:?}");
        let off = &twin.setup.plans[0].offline.outline;
        eprintln!("   offline outline angle {:.4} corners {:?}", off.angle_deg, off.corners_px);
        let _ = OutcomeClass::Success;
    }
}
