//! The guidance math of seed 000 §4.5: the offline mark Mark0 (eqs. 12–13), its transfer to the
//! online image as Mark2 (eqs. 14–15), the TCP compensation (eqs. 16–17) and the map to robot
//! coordinates (eq. 20). Pure functions of measured values; angles in degrees where the paper
//! writes degrees, image coordinates with v down (a positive image angle turns clockwise on
//! screen).

use serde::{Deserialize, Serialize};

use crate::calib::PixelToRobot;
use crate::vision::PointPx;

/// A point of the frame located relative to the mark point p4 (eqs. 12–13): Mark0 for the grasp
/// point, and the same construction for the outline centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MarkOffset {
    /// Eq. 12: distance from the point to p4, mm.
    pub d_offline_mm: f64,
    /// Eq. 13: angle of the line point → p4 against the frame's own axis (the offline image's
    /// +u when the frame lies square), degrees.
    pub vartheta_deg: f64,
}

/// Eq. 12 and eq. 13, with the angle taken relative to the frame's axis `frame_angle_deg` in the
/// offline image (the paper's frames lie square, where the two agree) and in all four quadrants
/// (the paper's atan(Δv/Δu) for p4 right of the point, as it is on a frame whose axis points to
/// +u). Returns `(d_px, ϑ_deg)`.
pub fn offline_mark(grip_px: PointPx, p4_px: PointPx, frame_angle_deg: f64) -> (f64, f64) {
    let (du, dv) = (p4_px[0] - grip_px[0], p4_px[1] - grip_px[1]);
    (du.hypot(dv), wrap_deg(dv.atan2(du).to_degrees() - frame_angle_deg))
}

/// Eqs. 14–15: Mark2, the grasp point in the online image, from Mark1 (p4 located online), the
/// frame's online angle θ, and the offline mark; `d_x`, `d_y` are the online pixel sizes, mm/px.
pub fn mark2(mark1_px: PointPx, theta_deg: f64, mark: &MarkOffset, d_x: f64, d_y: f64) -> PointPx {
    let a = ((theta_deg + mark.vartheta_deg) / 180.0) * std::f64::consts::PI;
    [mark1_px[0] - mark.d_offline_mm / d_x * a.cos(), mark1_px[1] - mark.d_offline_mm / d_y * a.sin()]
}

/// How the TCP is found from the grasp point when the nozzle square's centre is offset by L
/// from the TCP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Compensation {
    /// Eqs. 16–17 in the image with the paper's sign rule (the signs flip with the sign of
    /// θ + γ).
    Paper,
    /// The rigid-body form in robot coordinates: TCP = grasp point − Rz(R)·(L, 0), R the head
    /// angle at the pick (the world's nozzle square is centred at (L, 0) in the head frame).
    #[default]
    Vector,
}

/// Eqs. 16–17 with the paper's sign rule: for θ + γ ≥ 0 eq. 16 adds and eq. 17 subtracts, for
/// θ + γ < 0 the other way round. `l_mm` is the offset L of the nozzle centre from the TCP.
pub fn tcp_paper(mark2_px: PointPx, theta_deg: f64, gamma_deg: f64, l_mm: f64, d_x: f64, d_y: f64) -> PointPx {
    let a = ((theta_deg + gamma_deg) / 180.0) * std::f64::consts::PI;
    let s = if theta_deg + gamma_deg >= 0.0 { 1.0 } else { -1.0 };
    [mark2_px[0] + s * l_mm / d_x * a.cos(), mark2_px[1] - s * l_mm / d_y * a.sin()]
}

/// The rigid-body TCP compensation in robot coordinates: the TCP that puts the nozzle square's
/// centre on `grip_mm` with the head at `head_r_deg`.
pub fn tcp_vector(grip_mm: [f64; 2], head_r_deg: f64, l_mm: f64) -> [f64; 2] {
    let r = head_r_deg.to_radians();
    [grip_mm[0] - l_mm * r.cos(), grip_mm[1] - l_mm * r.sin()]
}

/// The robot-frame angle (degrees, counter-clockwise from +x) of an image direction at
/// `image_angle_deg` (from +u, clockwise on screen), through the calibrated map's linear part.
pub fn robot_angle_deg(map: &PixelToRobot, image_angle_deg: f64) -> f64 {
    let a = image_angle_deg.to_radians();
    let (du, dv) = (a.cos(), a.sin());
    let m = &map.m;
    (m[1][0] * du + m[1][1] * dv).atan2(m[0][0] * du + m[0][1] * dv).to_degrees()
}

/// `angle_deg` reduced by whole quarter turns into (−45°, 45°]: the nozzle square looks the same
/// turned by 90°.
pub fn quarter_turn_residue(angle_deg: f64) -> f64 {
    let r = angle_deg - 90.0 * (angle_deg / 90.0).round();
    if r <= -45.0 { r + 90.0 } else { r }
}

/// The head angles (R at the pick, R at the place) for a pick whose nozzle square must lie at
/// `cup_angle_deg` modulo a quarter turn, turning the held frame by `turn_deg` (modulo a whole
/// turn) on the way to the place: of the quarter turns of the pick angle and the two senses of the
/// turn whose angles both lie within `travel_deg`, the one with the least R travel from
/// `from_deg` to the place. `None` when none fits.
pub fn head_angles(cup_angle_deg: f64, turn_deg: f64, from_deg: f64, travel_deg: [f64; 2]) -> Option<(f64, f64)> {
    let turn = wrap_deg(turn_deg);
    let within = |r: f64| (travel_deg[0]..=travel_deg[1]).contains(&r);
    let turns = [turn, turn - 360.0 * turn.signum()];
    (-4..=4)
        .map(|k| cup_angle_deg + 90.0 * f64::from(k))
        .flat_map(|r1| turns.map(|t| (r1, r1 + t)))
        .filter(|&(r1, r3)| within(r1) && within(r3))
        .min_by(|a, b| {
            let cost = |(r1, r3): (f64, f64)| (r1 - from_deg).abs() + (r3 - r1).abs();
            cost(*a).total_cmp(&cost(*b))
        })
}

/// `angle_deg` wrapped into (−180°, 180°].
pub fn wrap_deg(angle_deg: f64) -> f64 {
    let r = angle_deg - 360.0 * (angle_deg / 360.0).round();
    if r <= -180.0 { r + 360.0 } else { r }
}

/// A point of the frame (local mm) in the robot frame, given where the frame's origin is and how
/// it is turned (degrees, counter-clockwise).
pub fn frame_point(origin_mm: [f64; 2], yaw_deg: f64, local_mm: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw_deg.to_radians().sin_cos();
    [origin_mm[0] + c * local_mm[0] - s * local_mm[1], origin_mm[1] + s * local_mm[0] + c * local_mm[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER_M: PixelToRobot = PixelToRobot { m: [[0.244687, -8.1251e-5, 89.9156], [1.7135e-6, -0.24476, 289.2043]] };

    fn mark(d: f64, vartheta: f64) -> MarkOffset {
        MarkOffset { d_offline_mm: d, vartheta_deg: vartheta }
    }

    #[test]
    fn eq12_13_give_the_distance_and_angle_of_the_grasp_point_to_p4() {
        // Table 7, frame 1, first row: O_j (1271, 875.5), p4 (2023, 1263): √(752² + 387.5²) =
        // 845.967 px (the paper prints 845.52 from the same coordinates), ϑ = atan(387.5 / 752).
        let (d, t) = offline_mark([1271.0, 875.5], [2023.0, 1263.0], 0.0);
        assert!((d - 845.967_050).abs() < 1e-5, "{d}");
        assert!((t - (387.5f64 / 752.0).atan().to_degrees()).abs() < 1e-12);
        let (_, t2) = offline_mark([1271.0, 875.5], [2023.0, 1263.0], 2.0);
        assert!((t2 - (t - 2.0)).abs() < 1e-12);
    }

    #[test]
    fn eq14_15_mark2_at_zero_angle_and_by_hand_at_thirty_degrees() {
        // θ + ϑ = 0: Mark2 lies d/d_x to the left of Mark1.
        let m = mark2([400.0, 300.0], 0.0, &mark(24.5, 0.0), 0.245, 0.245);
        assert!((m[0] - 300.0).abs() < 1e-9 && (m[1] - 300.0).abs() < 1e-9, "{m:?}");
        // θ = 10°, ϑ = 20°: u = 400 − 100 cos 30° = 313.397, v = 300 − 50 sin 30° = 275.
        let m = mark2([400.0, 300.0], 10.0, &mark(24.5, 20.0), 0.245, 0.49);
        assert!((m[0] - 313.397_459).abs() < 1e-6 && (m[1] - 275.0).abs() < 1e-9, "{m:?}");
    }

    #[test]
    fn eq16_17_follow_the_papers_sign_rule() {
        // θ + γ = 30°: u + (L/d_x) cos 30°, v − (L/d_y) sin 30°.
        let t = tcp_paper([100.0, 100.0], 20.0, 10.0, 24.5, 0.245, 0.245);
        assert!((t[0] - 186.602_540).abs() < 1e-6 && (t[1] - 50.0).abs() < 1e-9, "{t:?}");
        // θ + γ = −30°: the signs swap: u − 100 cos(−30°), v + 100 sin(−30°).
        let t = tcp_paper([100.0, 100.0], -20.0, -10.0, 24.5, 0.245, 0.245);
        assert!((t[0] - 13.397_460).abs() < 1e-6 && (t[1] - 50.0).abs() < 1e-9, "{t:?}");
        // L = 0: no compensation either way.
        assert_eq!(tcp_paper([1.0, 2.0], 5.0, 3.0, 0.0, 0.245, 0.245), [1.0, 2.0]);
    }

    #[test]
    fn the_vector_compensation_puts_the_nozzle_centre_on_the_grasp_point() {
        let grip = [250.0, 100.0];
        for r in [-170.0, -30.0, 0.0, 45.0, 90.0] {
            let tcp = tcp_vector(grip, r, 12.0);
            let nozzle = frame_point(tcp, r, [12.0, 0.0]);
            assert!((nozzle[0] - grip[0]).abs() < 1e-9 && (nozzle[1] - grip[1]).abs() < 1e-9, "R = {r}: {nozzle:?}");
        }
    }

    #[test]
    fn image_angles_map_through_the_papers_matrix_with_the_v_axis_flipped() {
        // Eq. 19's M flips v (M22 < 0): a clockwise image angle is a clockwise robot angle.
        assert!((robot_angle_deg(&PAPER_M, 0.0) - 0.0004).abs() < 1e-3);
        assert!((robot_angle_deg(&PAPER_M, 10.0) + 10.0).abs() < 0.03);
        assert!((robot_angle_deg(&PAPER_M, 90.0) + 90.0).abs() < 0.03);
    }

    #[test]
    fn head_angles_take_the_quarter_turn_nearest_the_head_that_keeps_the_place_in_travel() {
        let travel = [-180.0, 180.0];
        // From the reference, the short way: the residue itself, then the turn.
        assert_eq!(head_angles(3.0, 90.0, 0.0, travel), Some((3.0, 93.0)));
        assert_eq!(head_angles(3.0, -2.0, 0.0, travel), Some((3.0, 1.0)));
        // Left at 93° by the last place: pick at 93° needs the place at 183°, out of travel, so
        // the head picks at 3° (or −87° with the place turned the long way, costlier).
        assert_eq!(head_angles(3.0, 90.0, 93.0, travel), Some((3.0, 93.0)));
        // Left at 88°, a 0° turn: pick where it is, a quarter turn on.
        assert_eq!(head_angles(-2.0, 0.5, 88.0, travel), Some((88.0, 88.5)));
        // A turn of 200° is −160° the short way.
        assert_eq!(head_angles(0.0, 200.0, 0.0, travel), Some((0.0, -160.0)));
        assert_eq!(head_angles(0.0, 90.0, 0.0, [-10.0, 10.0]), None);
    }

    #[test]
    fn angles_reduce_by_quarter_and_whole_turns() {
        assert_eq!(quarter_turn_residue(50.0), -40.0);
        assert_eq!(quarter_turn_residue(-45.0), 45.0);
        assert_eq!(quarter_turn_residue(-100.0), -10.0);
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
    }
}
