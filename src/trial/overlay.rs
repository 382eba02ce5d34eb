//! Pictures of a trial: the online frame with the detected outline (red), the planned nozzle
//! cups (blue) and the frame's true outline (green) drawn over it, and, from the forensics, the
//! cups' disks where they truly sat on the frame at the pick, filled by their sealed fraction
//! (green all sealed, through yellow, to red none).

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_circle_mut, draw_line_segment_mut};

use nalgebra::Point3;

use super::{Capture, TrialRecord};
use super::imaging::project_outline;
use crate::control::CellSetup;
use crate::scenario::Scenario;

const DETECTED: Rgb<u8> = Rgb([255, 40, 40]);
const NOZZLE: Rgb<u8> = Rgb([60, 120, 255]);
const TRUE_OUTLINE: Rgb<u8> = Rgb([40, 220, 40]);

/// Draw a polyline (closed or open) of sub-pixel points.
pub fn polyline(img: &mut RgbImage, points: &[[f64; 2]], closed: bool, colour: Rgb<u8>) {
    let n = points.len();
    let segments = if closed { n } else { n.saturating_sub(1) };
    for i in 0..segments {
        let (a, b) = (points[i], points[(i + 1) % n]);
        draw_line_segment_mut(img, (a[0] as f32, a[1] as f32), (b[0] as f32, b[1] as f32), colour);
    }
}

/// Draw a trial's online frame with what the pipeline found and the truth.
pub fn annotate(capture: &Capture, record: &TrialRecord, setup: &CellSetup, scenario: &Scenario, model: usize) -> RgbImage {
    let mut img = image::DynamicImage::ImageLuma8(capture.image.clone()).to_rgb8();
    if let Some(pick) = record.forensics.as_ref().and_then(|f| f.pick.as_ref()) {
        let top = scenario.frames[model].thickness_m;
        let at = |x_mm: f64, y_mm: f64| capture.camera.project(&(capture.frame_pose * Point3::new(x_mm * 1e-3, y_mm * 1e-3, top)));
        for cup in &pick.cups {
            let [x, y] = cup.centre_mm;
            if let (Some(c), Some(e)) = (at(x, y), at(x + pick.radius_mm, y)) {
                fill_disk(&mut img, c, (e[0] - c[0]).hypot(e[1] - c[1]), sealed_colour(cup.sealed_fraction));
            }
        }
    }
    polyline(&mut img, &project_outline(&capture.camera, &scenario.frames[model], &capture.frame_pose), true, TRUE_OUTLINE);
    if let (Some(g), Some(plan)) = (&record.pipeline.guidance, setup.plans.get(model)) {
        let (s, c) = g.theta_deg.to_radians().sin_cos();
        let detected: Vec<[f64; 2]> = plan.template.points().iter().map(|p| [g.mark1_px[0] + c * p[0] - s * p[1], g.mark1_px[1] + s * p[0] + c * p[1]]).collect();
        for p in &detected {
            if p[0] >= 0.0 && p[1] >= 0.0
                && let Some(px) = img.get_pixel_mut_checked(p[0].round() as u32, p[1].round() as u32)
            {
                *px = DETECTED;
            }
        }
        let [d_x, d_y] = setup.map.mm_per_px().map(f64::abs);
        let a = (g.theta_deg + plan.gamma_deg).to_radians();
        let h = setup.config.pitch_mm / 2.0;
        let radius = scenario.spec.suction.nozzle_radius_mm / d_x;
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            let (x, y) = (sx * h / d_x, sy * h / d_y);
            let centre = (g.mark2_px[0] + a.cos() * x - a.sin() * y, g.mark2_px[1] + a.sin() * x + a.cos() * y);
            draw_hollow_circle_mut(&mut img, (centre.0.round() as i32, centre.1.round() as i32), radius.round() as i32, NOZZLE);
        }
    }
    img
}

/// The colour of a cup sealed over `fraction` of its disk: red (none) through yellow to green (all).
pub fn sealed_colour(fraction: f64) -> Rgb<u8> {
    let f = fraction.clamp(0.0, 1.0);
    let (r, g) = if f < 0.5 { (1.0, 2.0 * f) } else { (2.0 * (1.0 - f), 1.0) };
    Rgb([(r * 230.0) as u8, (g * 200.0) as u8, 40])
}

/// Blend a disk of `colour` (half opacity) into the image.
fn fill_disk(img: &mut RgbImage, centre: [f64; 2], radius: f64, colour: Rgb<u8>) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (lo_u, hi_u) = (((centre[0] - radius).floor() as i64).max(0), ((centre[0] + radius).ceil() as i64).min(w - 1));
    let (lo_v, hi_v) = (((centre[1] - radius).floor() as i64).max(0), ((centre[1] + radius).ceil() as i64).min(h - 1));
    for v in lo_v..=hi_v {
        for u in lo_u..=hi_u {
            if (u as f64 - centre[0]).hypot(v as f64 - centre[1]) <= radius {
                let p = img.get_pixel_mut(u as u32, v as u32);
                for k in 0..3 {
                    p.0[k] = ((u16::from(p.0[k]) + u16::from(colour.0[k])) / 2) as u8;
                }
            }
        }
    }
}
