//! Nine-point calibration (seed 000 eq. 11, Table 9, eq. 19): the paper's data, synthetic data with
//! outliers, degenerate input, and the pairs CSV.

use std::path::Path;

use celltwin::calib::{fit_nine_point, parse_pairs_csv, read_pairs_csv, CalibError, OutlierRule, PointPair};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn table9() -> Vec<PointPair> {
    read_pairs_csv(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/calib/table9.csv"))).expect("table9.csv")
}

/// Eq. 19 as printed.
const EQ19: [[f64; 3]; 2] = [[2.44687e-1, -8.1251e-5, 89.9156], [1.7135e-6, -2.4476e-1, 289.2043]];

fn apply(m: &[[f64; 3]; 2], p: &PointPair) -> [f64; 2] {
    [m[0][0] * p.u_px + m[0][1] * p.v_px + m[0][2], m[1][0] * p.u_px + m[1][1] * p.v_px + m[1][2]]
}

#[test]
fn table9_fit_matches_eq19_except_m13_typo() {
    let pairs = table9();
    let fit = fit_nine_point(&pairs, &OutlierRule::NONE).unwrap();
    let m = fit.map.m;
    eprintln!("M = {m:?}, rms {:.4} mm, max {:.4} mm, residuals {:?}", fit.rms_mm, fit.max_mm, fit.residuals_mm);
    // The first row agrees with eq. 19 to its printed digits, except M13.
    assert!((m[0][0] - EQ19[0][0]).abs() < 5e-6, "M11 {}", m[0][0]);
    assert!((m[0][1] - EQ19[0][1]).abs() < 5e-7, "M12 {}", m[0][1]);
    assert!((m[1][1] - EQ19[1][1]).abs() < 2e-5, "M22 {}", m[1][1]);
    // M13: the data gives 88.9156, eq. 19 prints 89.9156 (one digit off): trust the data.
    assert!((m[0][2] - 88.9156).abs() < 5e-4, "M13 {}", m[0][2]);
    // The second row differs in its last digits (M21 −2.3e-5 against 1.7e-6, M23 289.2225 against
    // 289.2043) but predicts nearly the same: eq. 19 with M13 corrected lands within 0.03 mm of our
    // fit on every point of Table 9 (the data's own residual RMS is 0.015 mm), while eq. 19 as
    // printed is 1 mm off in X.
    let mut corrected = EQ19;
    corrected[0][2] = 88.9156;
    for p in &pairs {
        let (ours, paper, printed) = (apply(&m, p), apply(&corrected, p), apply(&EQ19, p));
        assert!((ours[0] - paper[0]).hypot(ours[1] - paper[1]) < 0.03, "{p:?}");
        assert!((printed[0] - p.x_mm - 1.0).abs() < 0.05, "{p:?}");
    }
    // The paper's d_x = d_y = 0.245 mm/px.
    let [dx, dy] = fit.map.mm_per_px();
    assert!((dx - 0.245).abs() < 5e-4 && (dy - 0.245).abs() < 5e-4, "{dx} {dy}");
    assert!(fit.rms_mm < 0.05 && fit.max_mm < 0.1, "rms {} max {}", fit.rms_mm, fit.max_mm);
    assert!(fit.dropped.is_empty());
}

#[test]
fn table9_default_rule_drops_nothing() {
    let fit = fit_nine_point(&table9(), &OutlierRule::default()).unwrap();
    assert!(fit.dropped.is_empty(), "{:?}", fit.dropped);
}

/// A synthetic camera: 0.245 mm/px, rotated 0.7°, v axis opposite to robot Y; `k × k` pairs on a
/// grid spanning most of a 720 × 540 image (as a nine-point procedure places them), with Gaussian
/// pixel noise.
fn synthetic(k: usize, noise_px: f64, seed: u64) -> (Vec<PointPair>, impl Fn(f64, f64) -> [f64; 2]) {
    let truth = |u: f64, v: f64| {
        let (s, c) = 0.7f64.to_radians().sin_cos();
        let (a, b) = (0.245 * u, -0.245 * v);
        [c * a - s * b + 90.0, s * a + c * b + 290.0]
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, noise_px).unwrap();
    let step = |i: usize, lo: f64, hi: f64| lo + (hi - lo) * i as f64 / (k - 1) as f64;
    let pairs = (0..k * k)
        .map(|i| {
            let (u, v) = (step(i % k, 60.0, 660.0), step(i / k, 45.0, 495.0));
            let [x, y] = truth(u, v);
            PointPair { u_px: u + noise.sample(&mut rng), v_px: v + noise.sample(&mut rng), x_mm: x, y_mm: y }
        })
        .collect();
    (pairs, truth)
}

#[test]
fn noisy_fit_is_within_0_05_mm_of_truth_across_the_field_at_the_papers_noise() {
    // The paper's noise: Table 9's fit leaves 0.0149 mm RMS over 9 pairs and 3 parameters per
    // coordinate, i.e. σ = 0.0149·√(9/6)/√2 = 0.013 mm = 0.053 px per coordinate. Nine pairs at that
    // noise (two draws), and sixteen at twice it. (Nine pairs at 0.1 px reach 0.055 mm in a corner.)
    for (k, noise_px, seed) in [(3, 0.053, 5), (3, 0.053, 6), (4, 0.1, 7)] {
        let n = k * k;
        let (pairs, truth) = synthetic(k, noise_px, seed);
        let fit = fit_nine_point(&pairs, &OutlierRule::default()).unwrap();
        let mut worst = 0.0f64;
        for u in (0..=720).step_by(40) {
            for v in (0..=540).step_by(30) {
                let (p, t) = (fit.map.apply(u as f64, v as f64), truth(u as f64, v as f64));
                worst = worst.max((p[0] - t[0]).hypot(p[1] - t[1]));
            }
        }
        eprintln!("{n} pairs: worst map error across 720x540: {worst:.4} mm, rms residual {:.4} mm", fit.rms_mm);
        assert!(worst < 0.05, "{n} pairs: {worst}");
        assert!(fit.dropped.is_empty());
    }
}

#[test]
fn gross_outliers_are_dropped_and_reported() {
    let (mut pairs, truth) = synthetic(4, 0.1, 11);
    pairs[3].x_mm += 2.0;
    pairs[8].y_mm -= 1.5;
    let fit = fit_nine_point(&pairs, &OutlierRule::default()).unwrap();
    let mut dropped: Vec<usize> = fit.dropped.iter().map(|d| d.index).collect();
    dropped.sort();
    assert_eq!(dropped, vec![3, 8], "{:?}", fit.dropped);
    assert!(fit.residuals_mm[3] > 1.5 && fit.residuals_mm[8] > 1.0);
    let p = fit.map.apply(360.0, 270.0);
    let t = truth(360.0, 270.0);
    assert!((p[0] - t[0]).hypot(p[1] - t[1]) < 0.05);
    assert!(fit.max_mm < 0.2, "{}", fit.max_mm);
}

#[test]
fn fewer_than_three_pairs_is_an_error() {
    let pairs = &table9()[..2];
    assert!(matches!(fit_nine_point(pairs, &OutlierRule::NONE), Err(CalibError::TooFew { needed: 3, got: 2, .. })));
}

#[test]
fn collinear_pixels_are_an_error() {
    let pairs: Vec<PointPair> = (0..9).map(|i| PointPair { u_px: 10.0 * i as f64, v_px: 5.0 * i as f64 + 3.0, x_mm: i as f64, y_mm: 2.0 * i as f64 }).collect();
    let err = fit_nine_point(&pairs, &OutlierRule::NONE).unwrap_err();
    assert!(matches!(err, CalibError::Degenerate { .. }), "{err}");
    assert!(err.to_string().contains("collinear"), "{err}");
}

#[test]
fn coincident_pixels_are_an_error() {
    let pairs = vec![PointPair { u_px: 1.0, v_px: 2.0, x_mm: 0.0, y_mm: 0.0 }; 5];
    assert!(matches!(fit_nine_point(&pairs, &OutlierRule::NONE), Err(CalibError::Degenerate { .. })));
}

#[test]
fn csv_errors_name_file_line_and_column() {
    let path = Path::new("pairs.csv");
    let err = parse_pairs_csv("u_px,v_px,x_mm,y_mm\n1,2,3,4\n5,abc,7,8\n", path).unwrap_err();
    assert_eq!(err.to_string(), "pairs.csv:3: column `v_px` is `abc`; expected a finite number (at most 1e9 in magnitude)");
    let err = parse_pairs_csv("u,v,x,y\n1,2,3,4\n", path).unwrap_err();
    assert!(matches!(err, CalibError::CsvHeader { line: 1, .. }), "{err}");
    let err = parse_pairs_csv("# comment\n\nu_px,v_px,x_mm,y_mm\n1,2,3\n", path).unwrap_err();
    assert!(matches!(err, CalibError::CsvRowLength { line: 4, found: 3, expected: 4, .. }), "{err}");
    let err = parse_pairs_csv("u_px,v_px,x_mm,y_mm\n1,2,3,NaN\n", path).unwrap_err();
    assert!(matches!(err, CalibError::CsvCell { column: "y_mm", line: 2, .. }), "{err}");
    assert!(matches!(parse_pairs_csv("", path), Err(CalibError::CsvHeader { .. })));
    let err = read_pairs_csv(Path::new("/nonexistent/pairs.csv")).unwrap_err();
    assert!(err.to_string().starts_with("/nonexistent/pairs.csv: cannot read"), "{err}");
}
