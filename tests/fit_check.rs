//! Fit before physics (issue 12): the shipped frame models against the cells they are meant for,
//! each misfit reported with its numbers — a frame that rides the pocket's rim at the edge of the
//! play, one longer than the pocket, one too heavy for the cups, a view that loses the outline, a
//! plan whose cup angle leaves too little of the adjust range — and the grasp search keeping |γ|
//! within the range less the play or saying it cannot.

use std::path::Path;
use std::process::Command;

use celltwin::control::LocateMethod;
use celltwin::fit::{self, Aspect, CupPlan, FitReport, Severity};
use celltwin::geom::P2;
use celltwin::grasp::{GraspInput, HoleShape, NozzleSquare, OutlineMeasure, SearchMode, SearchParams, plan_within_bound};
use celltwin::scenario::{ASSETS_DIR, FrameModel, Scenario, resolve_frame};

fn scenario(name: &str) -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(name)).unwrap()
}

fn frame(name: &str) -> FrameModel {
    FrameModel::load(&resolve_frame(name, Path::new(ASSETS_DIR))).unwrap()
}

fn fit_of(s: &Scenario, m: &FrameModel) -> FitReport {
    fit::check(&s.spec, m, &fit::nominal_plan(&s.spec, m).unwrap(), LocateMethod::Outline)
}

fn aspect(r: &FitReport, a: Aspect) -> &celltwin::fit::FitCheck {
    r.checks.iter().find(|c| c.aspect == a).unwrap()
}

/// The number after `prefix` in `text`.
fn number_after(text: &str, prefix: &str) -> f64 {
    let rest = &text[text.find(prefix).unwrap_or_else(|| panic!("no `{prefix}` in {text}")) + prefix.len()..];
    rest.trim_start().split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == '+')).next().unwrap().parse().unwrap()
}

#[test]
fn the_shipped_frames_fit_their_cells_and_the_rim_rider_and_the_long_one_do_not_fit_the_158_mm_pocket() {
    let (grasping, wide) = (scenario("grasping-4x50.toml"), scenario("changeover-wide.toml"));
    for name in ["frame-a", "frame-b", "frame-c", "frame-d", "frame-chamfer", "frame-tight", "frame-window"] {
        let r = fit_of(&grasping, &frame(name));
        assert!(r.fits(), "{name}: {:?}", r.misfits().collect::<Vec<_>>());
    }
    for name in ["frame-rim", "frame-long"] {
        let r = fit_of(&wide, &frame(name));
        assert!(r.fits(), "{name} in the wide pocket: {:?}", r.misfits().collect::<Vec<_>>());
    }
    // frame-rim: 156 mm with 5 mm chamfers lies flat square in the 158 mm pocket but not turned by 4°.
    let rim = fit_of(&grasping, &frame("frame-rim"));
    let pocket = aspect(&rim, Aspect::Pocket);
    assert_eq!(pocket.severity, Severity::Misfit, "{}", pocket.message);
    assert!(pocket.message.contains("rest tilted on the pocket's rim"), "{}", pocket.message);
    // Turned by 4° its corner (78, 31) reaches 78 cos 4° + 31 sin 4° = 79.97 mm from the centre.
    let (hx, over) = (number_after(&pocket.message, "needs"), number_after(&pocket.message, "by"));
    assert!((hx - 159.9).abs() < 0.1 && (over - 1.07).abs() < 0.02, "{}", pocket.message);
    let flat = number_after(&pocket.message, "beyond");
    // 78 cos θ + 31 sin θ = 78.9 (half the pocket less the 0.1 mm a frame keeps from the wall).
    let expect = (1..20000).map(|k| k as f64 * 4.0 / 20000.0).find(|&t: &f64| 78.0 * t.to_radians().cos() + 31.0 * t.to_radians().sin() > 78.9).unwrap();
    assert!((flat - expect).abs() < 0.01, "{flat} vs {expect}: {}", pocket.message);
    let long = fit_of(&grasping, &frame("frame-long"));
    let pocket = aspect(&long, Aspect::Pocket);
    assert_eq!(pocket.severity, Severity::Misfit);
    assert!(pocket.message.contains("at every turn"), "{}", pocket.message);
    // frame-tight's plan: the 36 mm square of 4 mm cups, square to the frame, clears the 4 mm wide
    // slots centred at y = ±10.95 mm by 18 − 4 − (10.95 + 2) = 1.05 mm.
    let tight = fit_of(&grasping, &frame("frame-tight"));
    let c = number_after(&aspect(&tight, Aspect::Plan).message, "by");
    assert!((c - 1.05).abs() < 0.01, "{}", aspect(&tight, Aspect::Plan).message);
}

#[test]
fn a_frame_too_heavy_for_the_cups_and_a_view_that_loses_the_outline_are_misfits_with_their_numbers() {
    let s = scenario("grasping-4x50.toml");
    let mut heavy = frame("frame-window");
    heavy.density_kg_m3 = 25_000.0;
    heavy.thickness_m = 0.012;
    let r = fit_of(&s, &heavy);
    let h = aspect(&r, Aspect::Holding);
    assert_eq!(h.severity, Severity::Misfit, "{}", h.message);
    // The load at the worst case is at least the weight and the lift: m (g + a) over the four cups.
    let m = heavy.mass_kg();
    let centred_kpa = m * (9.81 + 5.0) / (4.0 * std::f64::consts::PI * 0.004f64.powi(2)) * 1e-3;
    assert!(number_after(&h.message, "a peak of") >= centred_kpa * 0.99, "{} vs {centred_kpa}", h.message);
    assert!(h.message.contains("cannot hold it"), "{}", h.message);
    // An online camera twice as close sees 88 × 66 mm: not the 150 mm frame.
    let mut near = s.clone();
    near.spec.cameras.online.working_distance_mm /= 2.0;
    let v = fit_of(&near, &frame("frame-chamfer"));
    let view = aspect(&v, Aspect::OnlineView);
    assert_eq!(view.severity, Severity::Misfit, "{}", view.message);
    // With the template locate only the corner region must be in view: still too much here.
    let t = fit::check(&near.spec, &frame("frame-chamfer"), &fit::nominal_plan(&near.spec, &frame("frame-chamfer")).unwrap(), LocateMethod::Template);
    assert!(aspect(&t, Aspect::OnlineView).message.contains("template"), "{}", aspect(&t, Aspect::OnlineView).message);
}

#[test]
fn a_cup_angle_that_leaves_too_little_of_the_range_for_the_play_is_a_misfit_naming_the_share_of_placements() {
    let s = scenario("grasping-4x50.toml");
    let m = frame("frame-a");
    let mut plan = fit::nominal_plan(&s.spec, &m).unwrap();
    // Issue 11's plan: γ = −13.7° with ±15° cups and a ±4° play.
    plan.gamma_deg = -13.7;
    let r = fit::check(&s.spec, &m, &plan, LocateMethod::Outline);
    let a = aspect(&r, Aspect::CupAngle);
    assert_eq!(a.severity, Severity::Misfit, "{}", a.message);
    assert!((number_after(&a.message, "beyond the cups' ±15° for") - 34.0).abs() < 1.0, "{}", a.message);
    assert!((number_after(&a.message, "needs up to") + 17.7).abs() < 0.01, "{}", a.message);
}

/// A 146 × 72 frame with two long slots along y = ±18 mm: a square of cups at γ = 0 lands on them
/// wherever it slides along the axis; turned by about 19° they clear the slots.
fn slotted() -> GraspInput {
    let slot = |y: f64| {
        let (hx, hy) = (50.0, 1.0);
        HoleShape::Polygon(celltwin::geom::Polygon::new(vec![P2::new(-hx, y - hy), P2::new(hx, y - hy), P2::new(hx, y + hy), P2::new(-hx, y + hy)]))
    };
    let corners = [P2::new(-73.0, -36.0), P2::new(73.0, -36.0), P2::new(73.0, 36.0), P2::new(-73.0, 36.0)];
    GraspInput { outline: OutlineMeasure { center: P2::origin(), angle_rad: 0.0, corners, contour: None }, holes: vec![slot(18.0), slot(-18.0)] }
}

#[test]
fn the_search_keeps_the_cup_angle_within_the_bound_or_says_the_only_placements_lie_beyond_it() {
    let square = NozzleSquare { pitch: 36.0, radius: 4.0 };
    let params = SearchParams::new(SearchMode::MaxClearance, &square);
    let input = slotted();
    // With ±25° cups and ±10° of play the bound is ±15°: no hole-free placement within it.
    let b = plan_within_bound(&input, &square, &params, 15f64.to_radians(), 25f64.to_radians()).unwrap();
    assert!(b.plan.feasible && !b.within_bound && b.plan.gamma.to_degrees().abs() > 15.0, "{:?}", b.plan);
    // With ±25° cups and a ±2° play the bound is ±23°: the plan stays within it.
    let b = plan_within_bound(&input, &square, &params, 23f64.to_radians(), 25f64.to_radians()).unwrap();
    assert!(b.plan.feasible && b.within_bound && b.plan.gamma.to_degrees().abs() <= 23.0 + 1e-9, "{:?}", b.plan);
    // A plain frame: the bound costs nothing, nothing is traded.
    let plain = GraspInput { holes: vec![], ..input };
    let b = plan_within_bound(&plain, &square, &params, 11f64.to_radians(), 15f64.to_radians()).unwrap();
    assert!(b.within_bound && b.wider.is_none() && b.plan.gamma == 0.0, "{b:?}");
    // The fit check names it: the plan beyond the bound is a misfit over the play.
    let s = scenario("grasping-4x50.toml");
    let mut spec = s.spec.clone();
    spec.suction.adjust_range_deg = 25.0;
    spec.placement.angle_deg = 10.0;
    let b = plan_within_bound(&slotted(), &square, &params, 15f64.to_radians(), 25f64.to_radians()).unwrap();
    let plan = CupPlan {
        source: "test".into(),
        cups_mm: b.plan.nozzles.map(|n| [n.x, n.y]),
        radius_mm: 4.0,
        gamma_deg: b.plan.gamma.to_degrees(),
        clearance_mm: b.plan.clearance,
        feasible: b.plan.feasible,
        gamma_bound_deg: 15.0,
        within_bound: b.within_bound,
        traded: None,
    };
    let r = fit::check(&spec, &frame("frame-a"), &plan, LocateMethod::Outline);
    let a = aspect(&r, Aspect::CupAngle);
    assert_eq!(a.severity, Severity::Misfit, "{}", a.message);
    assert!(a.message.contains("no hole-free placement has |γ| ≤ 15.0°"), "{}", a.message);
}

fn celltwin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_celltwin"))
}

#[test]
fn check_with_a_scenario_reports_each_misfit_and_exits_1_and_validate_says_no_go_before_any_trial() {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (rim, grasping) = (manifest.join("assets/frames/frame-rim.toml"), manifest.join("scenarios/grasping-4x50.toml"));
    let o = celltwin().arg("check").arg(&rim).arg("--scenario").arg(&grasping).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("MISFIT pocket") && stdout.contains("rest tilted"), "{stdout}");
    let o = celltwin().arg("check").arg(manifest.join("assets/frames/frame-chamfer.toml")).arg("--scenario").arg(&grasping).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stdout));

    let out = tempfile::tempdir().unwrap();
    let o = celltwin().arg("validate").arg(&rim).arg("--scenario").arg(&grasping).arg("--out").arg(out.path()).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("verdict: NO-GO") && stdout.contains("rest tilted"), "{stdout}");
    let page = std::fs::read_to_string(out.path().join("verdict.html")).unwrap();
    assert!(page.contains("NO-GO") && page.contains("none ran: the verdict was reached before physics"), "the verdict page says why before any trial");
    assert!(!out.path().join("trials.jsonl").exists(), "no trial ran");

    // Valid but implausible: heavier than the cups hold at the cell's accelerations.
    let dir = tempfile::tempdir().unwrap();
    let heavy = std::fs::read_to_string(manifest.join("assets/frames/frame-window.toml")).unwrap().replace("thickness_mm = 1.3", "thickness_mm = 12.0\ndensity_kg_m3 = 25000");
    let heavy_path = dir.path().join("heavy.toml");
    std::fs::write(&heavy_path, heavy).unwrap();
    let o = celltwin().arg("validate").arg(&heavy_path).arg("--out").arg(out.path().join("heavy")).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("holding force") && stdout.contains("cannot hold it"), "{stdout}");

    // Bad input: exit 2, the field and the range named.
    let absurd = std::fs::read_to_string(manifest.join("assets/frames/frame-window.toml")).unwrap().replace("length_mm = 147.0", "length_mm = 1e300");
    std::fs::write(&heavy_path, absurd).unwrap();
    let o = celltwin().arg("validate").arg(&heavy_path).arg("--out").arg(out.path().join("absurd")).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("outline.length_mm") && stderr.contains("from 10 to 400") && !stderr.contains("panicked"), "{stderr}");
}

/// A frame that lies on the fixture's plate with less room than the place tolerance, or none, is a
/// note with the numbers, not a fit: a placement the acceptance takes overhangs the plate.
#[test]
fn a_frame_with_less_room_on_the_fixture_than_the_place_tolerance_is_a_note_not_a_fit() {
    let grasping = scenario("grasping-4x50.toml");
    // frame-long: 158 mm on the 158 mm plate, no room at all; the tolerance is ±1.5 mm.
    let long = aspect(&fit_of(&grasping, &frame("frame-long")), Aspect::Fixture).clone();
    assert_eq!(long.severity, Severity::Note, "{}", long.message);
    assert!(long.message.contains("only 0.00 mm to spare") && long.message.contains("overhangs it by up to 1.50 mm"), "{}", long.message);
    // frame-rim: 156 mm, 1 mm each side.
    let rim = aspect(&fit_of(&grasping, &frame("frame-rim")), Aspect::Fixture).clone();
    assert_eq!(rim.severity, Severity::Note, "{}", rim.message);
    assert!((number_after(&rim.message, "only") - 1.0).abs() < 0.01, "{}", rim.message);
    // frame-a: 145.3 × 70.8 mm on 158 × 86 mm, (158 − 145.3) / 2 = 6.35 mm to spare.
    let a = aspect(&fit_of(&grasping, &frame("frame-a")), Aspect::Fixture).clone();
    assert_eq!(a.severity, Severity::Fits, "{}", a.message);
    assert!((number_after(&a.message, "plate with") - 6.35).abs() < 0.01, "{}", a.message);
}

/// A no-go before any trial does not speak of the trials it never ran (it said "(200 trials)").
#[test]
fn a_no_go_before_any_trial_names_no_trial_count_and_says_none_ran() {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = tempfile::tempdir().unwrap();
    let o = celltwin()
        .arg("validate")
        .arg(manifest.join("assets/frames/frame-long.toml"))
        .arg("--scenario")
        .arg(manifest.join("scenarios/grasping-4x50.toml"))
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(o.status.code(), Some(1), "{stdout}\n{stderr}");
    let said = format!("{stdout}{stderr}");
    assert!(!said.contains("200 trials") && !said.contains("trials)"), "no trial count on a no-go before the trials:\n{stdout}\n{stderr}");
    assert!(stdout.contains("trials: none ran: the verdict was reached before physics") && stdout.contains("verdict: NO-GO"), "{stdout}");
    let page = std::fs::read_to_string(out.path().join("verdict.html")).unwrap();
    assert!(page.contains("no trial ran") && !page.contains("scenario as run"), "the page's scenario is not called the one that ran");
}
