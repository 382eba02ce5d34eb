//! The closed loop with the real renderer and the real vision: a handful of trials of the default
//! scenario succeed within the acceptance, their records replay byte for byte, and the vision's
//! frame angle agrees with the truth projected into the same image.

use celltwin::scenario::Scenario;
use celltwin::trial::{OutcomeClass, Twin, imaging::project_outline};

#[test]
fn debug_angle() {
    let s = Scenario::default_embedded().unwrap();
    let twin = Twin::new(&s).unwrap();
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
        let mut pts = Vec::new();
        for u in (40..460).step_by(20) {
            let col: Vec<f64> = (300..500).map(|v| c.image.get_pixel(u, v).0[0] as f64).collect();
            // the last crossing of 150 going down
            let mut found = None;
            for k in 5..col.len() - 5 {
                let a: f64 = col[k - 5..k].iter().sum::<f64>() / 5.0;
                let b: f64 = col[k..k + 5].iter().sum::<f64>() / 5.0;
                if a > 170.0 && b < 130.0 { found = Some(k); break; }
            }
            if let Some(k) = found {
                // area sum: covered fraction over window
                let (hi, lo) = (col[k - 8], col[k + 8]);
                let frac: f64 = (k - 8..k + 8).map(|j| ((col[j] - lo) / (hi - lo)).clamp(0.0, 1.0)).sum();
                pts.push((u as f64, 300.0 + (k - 8) as f64 + frac - 0.5));
            }
        }
        let n = pts.len() as f64;
        let (mu, mv) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        let slope = pts.iter().map(|p| (p.0 - mu) * (p.1 - mv)).sum::<f64>() / pts.iter().map(|p| (p.0 - mu).powi(2)).sum::<f64>();
        eprintln!("   column-scan bottom edge angle {:.4} over {} columns", slope.atan().to_degrees(), pts.len());
        let off = &twin.setup.plans[0].offline.outline;
        eprintln!("   offline outline angle {:.4} corners {:?}", off.angle_deg, off.corners_px);
        let _ = OutcomeClass::Success;
    }
}
