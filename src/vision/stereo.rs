//! Depth from a rectified stereo pair, the way an active stereo camera measures it (seed 001
//! §2.4.1, a RealSense D435i): block matching of the two infrared images, Z = f·B/d (eq. 5),
//! deprojection of pixels to camera-frame points (eq. 6) and the registration of the depth map to
//! the colour imager (eq. 7).
//!
//! [`StereoMatcher::disparity`] matches each left pixel along its row of the right image over a
//! disparity window `[min_disparity, min_disparity + num_disparities)`: the cost of a disparity is
//! the sum of absolute differences (SAD) over a square window, the lowest cost wins, a V-shaped
//! (equiangular) fit through the winner and its two neighbours places it to a fraction of a
//! pixel. A pixel gets no disparity (0, a hole) when matching it is not reliable, as on the
//! camera: its window lacks texture (`min_texture`), the winner is not clearly better than every
//! disparity more than one away from it (`uniqueness`), it lies on the window's range limits
//! (the surface is nearer or farther than the window), or the right image's own best match does
//! not lead back to it (the left–right check: occlusions, where a surface seen from the left is
//! hidden from the right). Pixels whose window leaves the image, and the left band whose match
//! would lie left of the right image, are holes too. Last, small islands of matched pixels
//! (speckles: fewer than `max_speckle_px` pixels whose 4-neighbours' disparities differ by at most
//! `speckle_range_px`) are removed: isolated false matches, where a window's texture happened to
//! fit elsewhere, come in such islands, while a surface gives a large connected region. Before
//! that, matched pixels within a window radius of a clearly farther surface are cleared
//! (`edge_step_px`): there a window straddling the depth step gives the far surface's pixels the
//! near one's disparity, which the left–right check cannot see, as both views agree on it.
//!
//! Conventions: pixel (0, 0) is the centre of the top-left pixel; a left pixel at column u with
//! disparity d matches the right image at column u − d; disparity and depth images are `f32`,
//! with 0 meaning "no measurement".

use image::{GrayImage, ImageBuffer, Luma};
use nalgebra::{Isometry3, Point3};

use super::VisionError;
use crate::calib::PinholeIntrinsics;

/// A disparity map, px (0 where matching failed).
pub type DisparityImage = ImageBuffer<Luma<f32>, Vec<f32>>;

/// A depth map: z along the optical axis, m (0 where there is no measurement).
pub type DepthMap = ImageBuffer<Luma<f32>, Vec<f32>>;

/// The largest window radius: keeps every window's SAD within 16 bits.
const MAX_WINDOW_RADIUS: u32 = 7;
/// Disparities a pixel's cost is packed with in its 32-bit key (cost << 8 | disparity).
const MAX_DISPARITIES: u32 = 256;

/// A rectified stereo pair's nominal (or calibrated) geometry: both imagers share the
/// intrinsics, the right one sits `baseline_m` along the left one's +x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRig {
    /// Intrinsics of the rectified images.
    pub intrinsics: PinholeIntrinsics,
    /// Distance between the imagers' centres, m.
    pub baseline_m: f64,
}

impl StereoRig {
    /// Depth of disparity `d` px, m (eq. 5: Z = f·B/d).
    pub fn depth_m(&self, disparity_px: f64) -> f64 {
        self.intrinsics.fx_px * self.baseline_m / disparity_px
    }

    /// Disparity of depth `z` m, px.
    pub fn disparity_px(&self, depth_m: f64) -> f64 {
        self.intrinsics.fx_px * self.baseline_m / depth_m
    }
}

/// Block-matching parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoParams {
    /// The smallest disparity searched, px (≥ 1): the farthest depth is f·B / min_disparity.
    pub min_disparity: u32,
    /// How many disparities are searched, a multiple of 16 from 16 to 256 (whole vectors): the
    /// nearest depth is f·B / (min_disparity + num_disparities − 1).
    pub num_disparities: u32,
    /// Half the side of the square SAD window, px (1–7).
    pub window_radius: u32,
    /// The winner's cost must be below (1 − uniqueness) × the lowest cost more than one disparity
    /// away from it (0–1).
    pub uniqueness: f32,
    /// The least mean absolute horizontal gradient over the window, grey levels per pixel.
    pub min_texture: f32,
    /// The largest difference between a pixel's disparity and its match's own best disparity in
    /// the right image, px.
    pub max_lr_difference: u32,
    /// Near a depth step, a window that straddles it takes the near surface's disparity for pixels
    /// of the far one (up to the window radius beside the step): so every matched pixel is cleared
    /// that lies within the window radius of a pixel more than this much smaller in disparity
    /// along its row or column, where along the row a run of holes (the band beside a near surface
    /// that the right imager cannot see) stands for the matched pixel beyond it, px; 0: none.
    pub edge_step_px: f32,
    /// Connected regions of matched pixels smaller than this are removed (0: none), pixels.
    pub max_speckle_px: u32,
    /// Largest disparity step between 4-neighbours of one region, px.
    pub speckle_range_px: f32,
}

impl Default for StereoParams {
    /// The window of the default RGB-D camera (848 × 480, f = 446.8 px, 50 mm) over 0.2–1.0 m.
    fn default() -> Self {
        StereoParams {
            min_disparity: 21,
            num_disparities: 96,
            window_radius: 3,
            uniqueness: 0.15,
            min_texture: 3.0,
            max_lr_difference: 1,
            edge_step_px: 2.0,
            max_speckle_px: 50,
            speckle_range_px: 1.0,
        }
    }
}

impl StereoParams {
    /// The default matching with a disparity window covering depths `near_m` to `far_m` for
    /// `rig`, its size rounded up to a multiple of 16.
    pub fn for_depth_range(rig: &StereoRig, near_m: f64, far_m: f64) -> Result<StereoParams, VisionError> {
        let bad = || VisionError::BadParameter { name: "depth range", value: format!("[{near_m}, {far_m}] m"), expected: "0 < near < far, within 256 disparities of f·B" };
        if !(near_m > 0.0 && near_m < far_m && far_m.is_finite()) {
            return Err(bad());
        }
        // A winner on the window's first or last disparity is refused (the surface may lie beyond
        // it), so the window reaches one disparity past each end of the range.
        let min_disparity = (rig.disparity_px(far_m).floor() as u32).saturating_sub(1).max(1);
        let max_disparity = rig.disparity_px(near_m).ceil() as u32 + 1;
        let count = (max_disparity + 1 - min_disparity).div_ceil(16) * 16;
        if count > MAX_DISPARITIES {
            return Err(bad());
        }
        Ok(StereoParams { min_disparity, num_disparities: count, ..StereoParams::default() })
    }

    fn check(&self) -> Result<(), VisionError> {
        let bad = |name, value: String, expected| Err(VisionError::BadParameter { name, value, expected });
        if self.min_disparity < 1 {
            return bad("min_disparity", self.min_disparity.to_string(), ">= 1");
        }
        if !(16..=MAX_DISPARITIES).contains(&self.num_disparities) || self.num_disparities % 16 != 0 {
            return bad("num_disparities", self.num_disparities.to_string(), "a multiple of 16 from 16 to 256");
        }
        if !(1..=MAX_WINDOW_RADIUS).contains(&self.window_radius) {
            return bad("window_radius", self.window_radius.to_string(), "1 to 7");
        }
        if !(0.0..1.0).contains(&self.uniqueness) {
            return bad("uniqueness", self.uniqueness.to_string(), "0 <= uniqueness < 1");
        }
        if !(self.min_texture >= 0.0 && self.min_texture.is_finite()) {
            return bad("min_texture", self.min_texture.to_string(), "a finite number >= 0");
        }
        if !(self.edge_step_px >= 0.0 && self.edge_step_px.is_finite()) {
            return bad("edge_step_px", self.edge_step_px.to_string(), "a finite number >= 0");
        }
        if !(self.speckle_range_px >= 0.0 && self.speckle_range_px.is_finite()) {
            return bad("speckle_range_px", self.speckle_range_px.to_string(), "a finite number >= 0");
        }
        Ok(())
    }
}

/// The block matcher's scratch memory, kept between frames of one size.
#[derive(Debug, Default, Clone)]
pub struct StereoMatcher {
    /// The right row reversed and padded, so that a left pixel's candidates are contiguous.
    right_reversed: Vec<u16>,
    /// The horizontal window sum of the column being swept, `[d]`.
    column: Vec<u16>,
    /// Horizontal window sums of the last 2r + 1 rows, `[row % (2r + 1)][x][d]`.
    ring: Vec<u16>,
    /// Window SADs of the current output row, `[x][d]`.
    sad: Vec<u16>,
    /// 0, 1, 2, … : the disparity index of each candidate, for packing keys (u32) and masking
    /// (u16) in the portable kernels.
    iota: Vec<u32>,
    iota16: Vec<u16>,
    /// The right image's best key (cost << 8 | d) per column, reversed: index W − 1 − x_right.
    right_best: Vec<u32>,
    /// The current output row's winners: disparity index and sub-pixel disparity, or none.
    winners: Vec<Option<(u32, f32)>>,
    /// Integral image of the left image's absolute horizontal gradient.
    texture: Vec<u32>,
    /// Clearing beside depth steps: the lowest disparity near each pixel, and one row's holes
    /// bridged from the left and from the right.
    lowest: Vec<f32>,
    bridged: Vec<f32>,
    /// Speckle removal: each pixel's parent in the union–find forest, each root's region size.
    parent: Vec<u32>,
    region_size: Vec<u32>,
}

/// The sizes of one matching run.
#[derive(Debug, Clone, Copy)]
struct Dims {
    w: usize,
    h: usize,
    /// Window radius.
    r: usize,
    /// Number of disparities.
    n: usize,
    /// Smallest disparity.
    d0: usize,
    /// Whether the CPU runs the AVX2 versions of the kernels.
    avx2: bool,
}

impl StereoMatcher {
    /// A matcher with no scratch memory yet.
    pub fn new() -> StereoMatcher {
        StereoMatcher::default()
    }

    /// The disparity map of a rectified pair (see the module documentation).
    pub fn disparity(&mut self, left: &GrayImage, right: &GrayImage, params: &StereoParams) -> Result<DisparityImage, VisionError> {
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        self.disparity_with(left, right, params, avx2)
    }

    /// [`StereoMatcher::disparity`] with the AVX2 kernels (`avx2`, where the CPU has them) or the
    /// portable ones; both give the same bits.
    fn disparity_with(&mut self, left: &GrayImage, right: &GrayImage, params: &StereoParams, avx2: bool) -> Result<DisparityImage, VisionError> {
        params.check()?;
        if left.dimensions() != right.dimensions() {
            return Err(VisionError::SizeMismatch { first: left.dimensions(), second: right.dimensions() });
        }
        let dims = Dims { w: left.width() as usize, h: left.height() as usize, r: params.window_radius as usize, n: params.num_disparities as usize, d0: params.min_disparity as usize, avx2 };
        let side = 2 * dims.r + 1;
        super::require_size(left, (side + dims.d0 + 2) as u32, side as u32)?;
        let mut out = DisparityImage::new(dims.w as u32, dims.h as u32);
        let (w, n) = (dims.w, dims.n);
        self.texture_integral(left);
        self.right_reversed.resize(w + dims.d0 + n, 0);
        self.column.resize(n, 0);
        self.ring.resize(side * w * n, 0);
        self.sad.clear();
        self.sad.resize(w * n, 0);
        self.iota = (0..n as u32).collect();
        self.iota16 = (0..n as u16).collect();
        self.right_best.resize(w + dims.d0 + n, u32::MAX);
        self.winners.resize(w, None);
        self.match_rows(left, right, params, dims, &mut out);
        self.clear_beside_steps(&mut out, dims.r, params.edge_step_px);
        self.remove_speckles(&mut out, params.max_speckle_px as usize, params.speckle_range_px);
        Ok(out)
    }

    /// Sweep the window down the image: each input row's horizontal sums slide the vertical
    /// window; once it is full, its centre row is matched and checked left to right.
    fn match_rows(&mut self, left: &GrayImage, right: &GrayImage, params: &StereoParams, dims: Dims, out: &mut DisparityImage) {
        let Dims { w, h, r, d0, .. } = dims;
        let side = 2 * r + 1;
        let (l, rt) = (left.as_raw(), right.as_raw());
        // The window's texture sum must reach min_texture per pixel of the window.
        let min_texture = (params.min_texture as f64 * (side * side) as f64).ceil() as u32;
        for y_in in 0..h {
            self.slide_window(&l[y_in * w..(y_in + 1) * w], &rt[y_in * w..(y_in + 1) * w], y_in % side, y_in >= side, dims);
            if y_in + 1 < side {
                continue;
            }
            let y = y_in - r;
            self.right_best.fill(u32::MAX);
            self.winners.fill(None);
            let texture = Texture { integral: &self.texture, y };
            let row = RowMatch { sad: &self.sad, iota: &self.iota, iota16: &self.iota16, right_best: &mut self.right_best, winners: &mut self.winners };
            match_columns(row, texture, dims, params, min_texture);
            let row = &mut out.as_mut()[y * w..(y + 1) * w];
            for (x, winner) in self.winners.iter().enumerate() {
                let Some((d, sub)) = *winner else { continue };
                // The right image's best match for the matched column must lead back here.
                let x_right = x - d0 - d as usize;
                let back = self.right_best[w - 1 - x_right] & 0xFF;
                if back.abs_diff(d) <= params.max_lr_difference {
                    row[x] = sub;
                }
            }
        }
    }

    /// Clear the matched pixels within `r` of a pixel whose disparity is more than `step` smaller
    /// along their row or column; along the row, a run of holes counts as the matched pixel on its
    /// far side (see [`StereoParams::edge_step_px`]).
    fn clear_beside_steps(&mut self, disparity: &mut DisparityImage, r: usize, step: f32) {
        if step <= 0.0 {
            return;
        }
        let (w, h) = (disparity.width() as usize, disparity.height() as usize);
        let d: &mut [f32] = disparity.as_mut();
        let (lowest, bridged) = (&mut self.lowest, &mut self.bridged);
        lowest.clear();
        lowest.resize(w * h, f32::INFINITY);
        bridged.resize(2 * w, f32::INFINITY);
        for y in 0..h {
            let row = &d[y * w..(y + 1) * w];
            // Each hole takes the disparity of the nearest matched pixel before it (`from_left`)
            // and after it (`from_right`) along the row; none: infinity.
            let (from_left, from_right) = bridged.split_at_mut(w);
            let mut last = f32::INFINITY;
            for (b, &v) in from_left.iter_mut().zip(row) {
                last = if v > 0.0 { v } else { last };
                *b = last;
            }
            last = f32::INFINITY;
            for (b, &v) in from_right.iter_mut().zip(row).rev() {
                last = if v > 0.0 { v } else { last };
                *b = last;
            }
            let out = &mut lowest[y * w..(y + 1) * w];
            for (x, m) in out.iter_mut().enumerate() {
                let before = from_left[x.saturating_sub(r)..=x].iter().fold(f32::INFINITY, |a, &b| a.min(b));
                let after = from_right[x..(x + r + 1).min(w)].iter().fold(f32::INFINITY, |a, &b| a.min(b));
                *m = before.min(after);
            }
        }
        for y in 0..h {
            let out = &mut lowest[y * w..(y + 1) * w];
            for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                for (m, &v) in out.iter_mut().zip(&d[yy * w..(yy + 1) * w]) {
                    *m = m.min(if v > 0.0 { v } else { f32::INFINITY });
                }
            }
        }
        for (v, &m) in d.iter_mut().zip(lowest.iter()) {
            if *v > 0.0 && m < *v - step {
                *v = 0.0;
            }
        }
    }

    /// Clear every 4-connected region of matched pixels (neighbours within `range` px of each
    /// other) with fewer than `max_size` pixels. The regions are found in one raster pass by
    /// union–find (each pixel joined to its left and upper neighbours), then sized and cleared in
    /// two more: memory is read in order, which matters at these sizes.
    fn remove_speckles(&mut self, disparity: &mut DisparityImage, max_size: usize, range: f32) {
        if max_size == 0 {
            return;
        }
        let w = disparity.width() as usize;
        let d: &mut [f32] = disparity.as_mut();
        let (parent, size) = (&mut self.parent, &mut self.region_size);
        parent.clear();
        parent.extend(0..d.len() as u32);
        let joins = |a: f32, b: f32| b != 0.0 && (a - b).abs() <= range;
        for p in 0..d.len() {
            if d[p] == 0.0 {
                continue;
            }
            // A fresh pixel: it joins its left neighbour's tree, then the two trees (or it alone)
            // join the upper neighbour's; the smaller root index is kept.
            let mut root = p as u32;
            if p % w > 0 && joins(d[p], d[p - 1]) {
                root = find_root(parent, p - 1);
            }
            if p >= w && joins(d[p], d[p - w]) {
                let up = find_root(parent, p - w);
                parent[root.max(up) as usize] = root.min(up);
                root = root.min(up);
            }
            parent[p] = root;
        }
        // In raster order every root precedes its pixels, so one pass leaves each pixel pointing
        // at its root; sizes, then the clearing, read it directly.
        size.clear();
        size.resize(d.len(), 0);
        for p in 0..d.len() {
            if d[p] != 0.0 {
                let root = parent[parent[p] as usize];
                parent[p] = root;
                size[root as usize] += 1;
            }
        }
        for p in 0..d.len() {
            if d[p] != 0.0 && (size[parent[p] as usize] as usize) < max_size {
                d[p] = 0.0;
            }
        }
    }

    /// The integral image (W + 1 wide) of |L(x) − L(x − 1)| (0 in the first column).
    fn texture_integral(&mut self, left: &GrayImage) {
        let (w, h) = (left.width() as usize, left.height() as usize);
        self.texture.clear();
        self.texture.resize((w + 1) * (h + 1), 0);
        let l = left.as_raw();
        for y in 0..h {
            let mut run = 0u32;
            for x in 0..w {
                if x > 0 {
                    run += l[y * w + x].abs_diff(l[y * w + x - 1]) as u32;
                }
                self.texture[(y + 1) * (w + 1) + x + 1] = self.texture[y * (w + 1) + x + 1] + run;
            }
        }
    }

    /// Slide the vertical window down by one input row (see [`sweep_row`]); ring slot `slot`
    /// holds the sums of the row that leaves it once the window is `full`, and takes this row's.
    #[inline(always)]
    fn slide_window(&mut self, left: &[u8], right: &[u8], slot: usize, full: bool, dims: Dims) {
        let Dims { w, n, .. } = dims;
        // right_reversed[W − 1 − x + d0 + d] = R(x − d0 − d), or R(0) past the left edge.
        let (reversed, past_edge) = self.right_reversed.split_at_mut(w);
        for (v, &r) in reversed.iter_mut().zip(right.iter().rev()) {
            *v = r as u16;
        }
        past_edge.fill(right[0] as u16);
        let ring = &mut self.ring[slot * w * n..(slot + 1) * w * n];
        #[cfg(target_arch = "x86_64")]
        if dims.avx2 {
            // SAFETY: `disparity` found AVX2 on this CPU.
            unsafe { avx2::sweep_row(&mut self.column, &mut self.sad, ring, left, &self.right_reversed, dims, full) };
            return;
        }
        sweep_row(&mut self.column, &mut self.sad, ring, left, &self.right_reversed, dims, full);
    }
}

/// The left image's texture: the integral image (W + 1 wide) of its absolute horizontal
/// gradient, at output row `y`.
#[derive(Clone, Copy)]
struct Texture<'a> {
    integral: &'a [u32],
    y: usize,
}

impl Texture<'_> {
    /// The gradient sum over the window of radius `r` centred at column x (image width `w`).
    #[inline(always)]
    fn at(&self, x: usize, r: usize, w: usize) -> u32 {
        let t = self.integral;
        let stride = w + 1;
        let (x0, x1, y0, y1) = (x - r, x + r + 1, self.y - r, self.y + r + 1);
        t[y1 * stride + x1] + t[y0 * stride + x0] - t[y0 * stride + x1] - t[y1 * stride + x0]
    }
}

/// What matching one output row reads and writes.
struct RowMatch<'a> {
    /// The row's window SADs, `[x][d]`.
    sad: &'a [u16],
    /// 0, 1, 2, …
    iota: &'a [u32],
    iota16: &'a [u16],
    /// The right image's best key per column, reversed (see [`StereoMatcher`]); all `u32::MAX`.
    right_best: &'a mut [u32],
    /// Each column's winner; all `None`.
    winners: &'a mut [Option<(u32, f32)>],
}

/// The winners of one output row before the left–right check: the lowest-cost candidate of each
/// column with enough texture, unique enough, inside the window's range, placed to a fraction of
/// a pixel; every candidate's key also lowers the right image's best key of the column it matches.
/// Columns with the whole disparity window run the AVX2 kernels when `dims.avx2`.
fn match_columns(row: RowMatch<'_>, texture: Texture<'_>, dims: Dims, params: &StereoParams, min_texture: u32) {
    let Dims { w, r, n, d0, .. } = dims;
    let keep = 1.0 - params.uniqueness;
    for x in (r + d0)..(w - r) {
        // Candidates whose right window starts inside the right image.
        let valid = (x - r - d0 + 1).min(n);
        let costs = &row.sad[x * n..x * n + valid];
        let base = w - 1 - x + d0;
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `disparity` found AVX2 on this CPU. The window's rounded-up tail lies inside
        // the SADs of this column and the right keys (W + d0 + n of them).
        let best = if dims.avx2 { unsafe { avx2::best_key(&row.sad[x * n..(x + 1) * n], &mut row.right_best[base..base + n], valid) } } else { best_key(costs, &row.iota[..valid], &mut row.right_best[base..base + valid]) };
        #[cfg(not(target_arch = "x86_64"))]
        let best = best_key(costs, &row.iota[..valid], &mut row.right_best[base..base + valid]);
        let (cost, d) = (best >> 8, (best & 0xFF) as usize);
        if d == 0 || d + 1 >= valid || texture.at(x, r, w) < min_texture {
            continue;
        }
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `disparity` found AVX2 on this CPU.
        let away = if dims.avx2 { unsafe { avx2::min_cost_away(&row.sad[x * n..(x + 1) * n], d as u16, valid) } } else { min_cost_away(costs, &row.iota16[..valid], d as u16) };
        #[cfg(not(target_arch = "x86_64"))]
        let away = min_cost_away(costs, &row.iota16[..valid], d as u16);
        let away = away as f32;
        if cost as f32 > keep * away {
            continue;
        }
        let (minus, plus) = (costs[d - 1] as f32, costs[d + 1] as f32);
        let rise = minus.max(plus) - cost as f32;
        let offset = if rise > 0.0 { (minus - plus) / (2.0 * rise) } else { 0.0 };
        row.winners[x] = Some((d as u32, (d0 + d) as f32 + offset));
    }
}

/// One input row's horizontal window sums, swept along the columns r..W − r: the first from its
/// 2r + 1 columns of absolute differences |L(x) − R(x − d0 − d)| (`right_reversed` holds R
/// reversed, so a column's candidates are contiguous), each next one from the last by the
/// column entering and the one leaving. Each column's sums are added to its window SADs and
/// stored in `ring`, whose previous sums (the row leaving the window) are subtracted when the
/// window is `full`. Plain loops over the candidates, written so that they vectorise.
#[inline(always)]
fn sweep_row(column: &mut [u16], sad: &mut [u16], ring: &mut [u16], left: &[u8], right_reversed: &[u16], dims: Dims, full: bool) {
    let Dims { w, r, n, d0, .. } = dims;
    let candidates = |x: usize| &right_reversed[w - 1 - x + d0..w - 1 - x + d0 + n];
    let column = &mut column[..n];
    column.fill(0);
    for (x, &lv) in left.iter().enumerate().take(2 * r + 1) {
        let lv = lv as u16;
        for (s, &c) in column.iter_mut().zip(candidates(x)) {
            *s = s.wrapping_add(lv.max(c) - lv.min(c));
        }
    }
    for x in r..w - r {
        if x > r {
            let (entering, leaving) = (left[x + r] as u16, left[x - r - 1] as u16);
            for ((s, &e), &o) in column.iter_mut().zip(candidates(x + r)).zip(candidates(x - r - 1)) {
                *s = s.wrapping_add(entering.max(e) - entering.min(e)).wrapping_sub(leaving.max(o) - leaving.min(o));
            }
        }
        let (sad, stored) = (&mut sad[x * n..(x + 1) * n], &mut ring[x * n..(x + 1) * n]);
        if full {
            for ((s, old), &new) in sad.iter_mut().zip(stored.iter_mut()).zip(column.iter()) {
                *s = s.wrapping_add(new).wrapping_sub(*old);
                *old = new;
            }
        } else {
            for ((s, old), &new) in sad.iter_mut().zip(stored.iter_mut()).zip(column.iter()) {
                *s = s.wrapping_add(new);
                *old = new;
            }
        }
    }
}

/// The root of pixel `p`'s tree in the union–find forest `parent`, halving the path on the way.
#[inline(always)]
fn find_root(parent: &mut [u32], mut p: usize) -> u32 {
    while parent[p] as usize != p {
        let grand = parent[parent[p] as usize];
        parent[p] = grand;
        p = grand as usize;
    }
    p as u32
}

/// The lowest cost of the candidates more than one disparity away from `d` (u16::MAX when there
/// is none): one pass over all of them, those near `d` masked, so that it runs in whole vectors.
#[inline(always)]
fn min_cost_away(costs: &[u16], iota: &[u16], d: u16) -> u16 {
    let near = d.wrapping_sub(1);
    let mut lowest = u16::MAX;
    // A plain loop with the mask as arithmetic: the form the compiler vectorises.
    for (&c, &i) in costs.iter().zip(iota) {
        lowest = lowest.min(c | ((i.wrapping_sub(near) <= 2) as u16).wrapping_neg());
    }
    lowest
}

/// The lowest key `cost << 8 | d` over the candidates, each key also lowering the right image's
/// best key of the column it matches (`right[d]`).
#[inline(always)]
fn best_key(costs: &[u16], iota: &[u32], right: &mut [u32]) -> u32 {
    let mut best = u32::MAX;
    for ((&c, &d), r) in costs.iter().zip(iota).zip(right.iter_mut()) {
        let key = (c as u32) << 8 | d;
        best = best.min(key);
        *r = (*r).min(key);
    }
    best
}

/// The kernels in AVX2 (16 lanes of u16, 8 of u32) for disparity windows of whole vectors (the
/// window size is a multiple of 16); the portable kernels above are their reference, and the
/// matcher's tests hold the two to the same bits. Each kernel checks its slices' lengths once,
/// then walks them with unaligned vector loads and stores.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use super::Dims;

    /// |a − b| per u16 lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn abs_diff(a: __m256i, b: __m256i) -> __m256i {
        _mm256_sub_epi16(_mm256_max_epu16(a, b), _mm256_min_epu16(a, b))
    }

    /// [`super::sweep_row`], 16 candidates at a time.
    #[target_feature(enable = "avx2")]
    pub(super) fn sweep_row(column: &mut [u16], sad: &mut [u16], ring: &mut [u16], left: &[u8], right_reversed: &[u16], dims: Dims, full: bool) {
        let Dims { w, r, n, d0, .. } = dims;
        assert!(n % 16 == 0 && column.len() >= n && sad.len() >= w * n && ring.len() >= w * n && left.len() == w && right_reversed.len() >= w + d0 + n && w > 2 * r);
        // Candidates of column x: right_reversed[W − 1 − x + d0 ..][..n], inside the slice for
        // every x < W (checked above).
        let candidates = |x: usize| right_reversed[w - 1 - x + d0..].as_ptr();
        let (col, sad, ring) = (column.as_mut_ptr(), sad.as_mut_ptr(), ring.as_mut_ptr());
        // SAFETY: every pointer below stays inside the slices whose lengths are asserted above:
        // `col[..n]`, `sad[x n..][..n]` and `ring[x n..][..n]` for x < W, and the candidates.
        unsafe {
            let mut v = 0;
            while v < n {
                _mm256_storeu_si256(col.add(v).cast(), _mm256_setzero_si256());
                v += 16;
            }
            for (x, &lv) in left.iter().enumerate().take(2 * r + 1) {
                let (lv, c) = (_mm256_set1_epi16(lv as i16), candidates(x));
                let mut v = 0;
                while v < n {
                    let sum = _mm256_add_epi16(_mm256_loadu_si256(col.add(v).cast()), abs_diff(lv, _mm256_loadu_si256(c.add(v).cast())));
                    _mm256_storeu_si256(col.add(v).cast(), sum);
                    v += 16;
                }
            }
            for x in r..w - r {
                let (s, st) = (sad.add(x * n), ring.add(x * n));
                // The column entering the window and the one leaving it; at the first column the
                // same one twice, which changes nothing.
                let (xe, xo) = if x > r { (x + r, x - r - 1) } else { (x, x) };
                let (entering, leaving) = (_mm256_set1_epi16(left[xe] as i16), _mm256_set1_epi16(left[xo] as i16));
                let (e, o) = (candidates(xe), candidates(xo));
                let mut v = 0;
                while v < n {
                    let sum = _mm256_add_epi16(_mm256_loadu_si256(col.add(v).cast()), abs_diff(entering, _mm256_loadu_si256(e.add(v).cast())));
                    let sum = _mm256_sub_epi16(sum, abs_diff(leaving, _mm256_loadu_si256(o.add(v).cast())));
                    _mm256_storeu_si256(col.add(v).cast(), sum);
                    let total = _mm256_add_epi16(_mm256_loadu_si256(s.add(v).cast()), sum);
                    let total = if full { _mm256_sub_epi16(total, _mm256_loadu_si256(st.add(v).cast())) } else { total };
                    _mm256_storeu_si256(s.add(v).cast(), total);
                    _mm256_storeu_si256(st.add(v).cast(), sum);
                    v += 16;
                }
            }
        }
    }

    /// [`super::best_key`] over the first `valid` of `costs` (the rest, up to a whole vector, are
    /// ignored: `costs` and `right` hold `valid` rounded up to a multiple of 16): keys
    /// `cost << 8 | d`, 8 at a time.
    #[target_feature(enable = "avx2")]
    pub(super) fn best_key(costs: &[u16], right: &mut [u32], valid: usize) -> u32 {
        let whole = valid.div_ceil(16) * 16;
        assert!(costs.len() >= whole && right.len() >= whole);
        let (c, rt) = (costs.as_ptr(), right.as_mut_ptr());
        let limit = _mm256_set1_epi32(valid as i32);
        let eight = _mm256_set1_epi32(8);
        let mut index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let mut best = _mm256_set1_epi32(-1);
        // SAFETY: `c[..whole]` and `rt[..whole]` are inside the slices (asserted above).
        unsafe {
            let mut k = 0;
            while k < whole {
                let cost = _mm256_cvtepu16_epi32(_mm_loadu_si128(c.add(k).cast()));
                // Candidates past `valid` get the largest key: they neither win nor lower `right`.
                let past = _mm256_cmpgt_epi32(_mm256_add_epi32(index, _mm256_set1_epi32(1)), limit);
                let key = _mm256_or_si256(_mm256_or_si256(_mm256_slli_epi32(cost, 8), index), past);
                best = _mm256_min_epu32(best, key);
                let old = _mm256_loadu_si256(rt.add(k).cast());
                _mm256_storeu_si256(rt.add(k).cast(), _mm256_min_epu32(old, key));
                index = _mm256_add_epi32(index, eight);
                k += 8;
            }
        }
        let half = _mm_min_epu32(_mm256_castsi256_si128(best), _mm256_extracti128_si256(best, 1));
        let half = _mm_min_epu32(half, _mm_shuffle_epi32(half, 0b01_00_11_10));
        let half = _mm_min_epu32(half, _mm_shuffle_epi32(half, 0b10_11_00_01));
        _mm_cvtsi128_si32(half) as u32
    }

    /// [`super::min_cost_away`] over the first `valid` of `costs` (which holds `valid` rounded up
    /// to a multiple of 16).
    #[target_feature(enable = "avx2")]
    pub(super) fn min_cost_away(costs: &[u16], d: u16, valid: usize) -> u16 {
        let whole = valid.div_ceil(16) * 16;
        assert!(costs.len() >= whole);
        let c = costs.as_ptr();
        let near = _mm256_set1_epi16(d.wrapping_sub(1) as i16);
        let (two, sixteen, last) = (_mm256_set1_epi16(2), _mm256_set1_epi16(16), _mm256_set1_epi16(valid as i16 - 1));
        let mut index = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let mut lowest = _mm256_set1_epi16(-1);
        // SAFETY: `c[..whole]` is inside `costs` (asserted above).
        unsafe {
            let mut k = 0;
            while k < whole {
                let offset = _mm256_sub_epi16(index, near);
                // offset ≤ 2 (unsigned): the candidate is d − 1, d or d + 1; index > valid − 1:
                // past the window.
                let near_d = _mm256_cmpeq_epi16(_mm256_min_epu16(offset, two), offset);
                let past = _mm256_cmpgt_epi16(index, last);
                let masked = _mm256_or_si256(_mm256_loadu_si256(c.add(k).cast()), _mm256_or_si256(near_d, past));
                lowest = _mm256_min_epu16(lowest, masked);
                index = _mm256_add_epi16(index, sixteen);
                k += 16;
            }
        }
        let half = _mm_min_epu16(_mm256_castsi256_si128(lowest), _mm256_extracti128_si256(lowest, 1));
        _mm_cvtsi128_si32(_mm_minpos_epu16(half)) as u16
    }
}

impl StereoMatcher {
    /// The depth map of a rectified pair: [`StereoMatcher::disparity`], then eq. 5.
    pub fn depth(&mut self, left: &GrayImage, right: &GrayImage, rig: &StereoRig, params: &StereoParams) -> Result<DepthMap, VisionError> {
        Ok(depth_from_disparity(&self.disparity(left, right, params)?, rig))
    }
}

/// The depth of every matched pixel, Z = f·B/d (eq. 5); 0 where there is no disparity.
pub fn depth_from_disparity(disparity: &DisparityImage, rig: &StereoRig) -> DepthMap {
    let fb = rig.intrinsics.fx_px * rig.baseline_m;
    let mut depth = DepthMap::new(disparity.width(), disparity.height());
    for (z, &d) in depth.iter_mut().zip(disparity.iter()) {
        if d > 0.0 {
            *z = (fb / d as f64) as f32;
        }
    }
    depth
}

/// The camera-frame point (m) seen at pixel (u, v) at depth `z` m (eq. 6):
/// X = (u − cx)·Z/fx, Y = (v − cy)·Z/fy.
pub fn deproject(intrinsics: &PinholeIntrinsics, u: f64, v: f64, z: f64) -> Point3<f64> {
    Point3::new((u - intrinsics.cx_px) * z / intrinsics.fx_px, (v - intrinsics.cy_px) * z / intrinsics.fy_px, z)
}

/// Every measured pixel of a depth map, `[u, v]`, with its camera-frame point (eq. 6).
pub fn point_cloud(depth: &DepthMap, intrinsics: &PinholeIntrinsics) -> Vec<([u32; 2], Point3<f64>)> {
    depth.enumerate_pixels().filter(|(_, _, z)| z.0[0] > 0.0).map(|(u, v, z)| ([u, v], deproject(intrinsics, u as f64, v as f64, z.0[0] as f64))).collect()
}

/// The depth map registered to another imager of the module (seed 001's "aligned depth frame"):
/// each measured pixel's square, deprojected at its depth (eq. 6), moved by `target_from_depth`
/// and projected into the target imager (eq. 7), fills the target pixels between its projected
/// corners (rounded) with its centre's depth in the target frame; the nearest surface wins where
/// squares overlap, and target pixels no square reaches stay 0.
pub fn register_depth(depth: &DepthMap, depth_intrinsics: &PinholeIntrinsics, target_intrinsics: &PinholeIntrinsics, target_size: (u32, u32), target_from_depth: &Isometry3<f64>) -> DepthMap {
    let (tw, th) = target_size;
    let mut out = DepthMap::new(tw, th);
    for (u, v, z) in depth.enumerate_pixels() {
        let z = z.0[0] as f64;
        if z <= 0.0 {
            continue;
        }
        let (u, v) = (u as f64, v as f64);
        let centre = target_from_depth * deproject(depth_intrinsics, u, v, z);
        let corners = [(u - 0.5, v - 0.5), (u + 0.5, v + 0.5)].map(|(a, b)| target_intrinsics.project(&(target_from_depth * deproject(depth_intrinsics, a, b, z))));
        let (Some(p0), Some(p1)) = (corners[0], corners[1]) else { continue };
        let (x0, x1) = (p0.x.min(p1.x).round().max(0.0), p0.x.max(p1.x).round().min(tw as f64 - 1.0));
        let (y0, y1) = (p0.y.min(p1.y).round().max(0.0), p0.y.max(p1.y).round().min(th as f64 - 1.0));
        if x0 > x1 || y0 > y1 {
            continue;
        }
        let zc = centre.z as f32;
        for y in y0 as u32..=y1 as u32 {
            for x in x0 as u32..=x1 as u32 {
                let t = &mut out.get_pixel_mut(x, y).0[0];
                if *t == 0.0 || zc < *t {
                    *t = zc;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    const W: u32 = 240;
    const H: u32 = 120;

    /// A random dot texture: Gaussian dots (σ 1 px, one per 12 px² on average) at seeded places.
    struct Texture(Vec<(f64, f64)>);

    impl Texture {
        fn new(seed: u64) -> Texture {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let count = (2.0 * W as f64 * H as f64 / 12.0) as usize;
            Texture((0..count).map(|_| (rng.random_range(-100.0..2.0 * W as f64), rng.random_range(-5.0..H as f64 + 5.0))).collect())
        }

        /// Intensity at (x, y), 0–1 (an exact, smooth function of position).
        fn at(&self, x: f64, y: f64) -> f64 {
            self.0.iter().filter(|(u, v)| (u - x).abs() < 4.0 && (v - y).abs() < 4.0).map(|(u, v)| (-((u - x).powi(2) + (v - y).powi(2)) / 2.0).exp()).sum::<f64>().min(1.0)
        }
    }

    /// A stereo pair: a background at disparity `d_back` and, over columns `strip` of the left
    /// image, a foreground at disparity `d_front`, each with its own texture; noise σ `noise`.
    /// Returns the images and the true disparity of every left pixel.
    fn pair(d_back: f64, front: Option<(std::ops::Range<f64>, f64)>, textured: bool, noise: f64, seed: u64) -> (GrayImage, GrayImage, Vec<f64>) {
        let (back, fore) = (Texture::new(seed), Texture::new(seed + 1));
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 2);
        let normal = Normal::new(0.0, noise.max(1e-9)).unwrap();
        let level = |t: f64, rng: &mut ChaCha8Rng| (40.0 + if textured { 150.0 * t } else { 0.0 } + normal.sample(rng)).round().clamp(0.0, 255.0) as u8;
        let in_front = |x: f64| front.as_ref().is_some_and(|(s, _)| s.contains(&x));
        let mut exact_disparity = Vec::new();
        let left = GrayImage::from_fn(W, H, |x, y| {
            let (x, y) = (x as f64, y as f64);
            let (t, d) = match &front {
                Some((_, d)) if in_front(x) => (fore.at(x, y), *d),
                _ => (back.at(x, y), d_back),
            };
            exact_disparity.push(d);
            image::Luma([level(t, &mut rng)])
        });
        // The right pixel at column xr sees the foreground where xr + d_front falls in the strip.
        let right = GrayImage::from_fn(W, H, |xr, y| {
            let (xr, y) = (xr as f64, y as f64);
            let t = match &front {
                Some((_, d)) if in_front(xr + d) => fore.at(xr + d, y),
                _ => back.at(xr + d_back, y),
            };
            image::Luma([level(t, &mut rng)])
        });
        (left, right, exact_disparity)
    }

    fn params() -> StereoParams {
        StereoParams { min_disparity: 8, num_disparities: 48, ..StereoParams::default() }
    }

    /// Columns and rows where every candidate window lies inside both images.
    fn interior(x: u32, y: u32) -> bool {
        let p = params();
        x >= p.window_radius + p.min_disparity + p.num_disparities && x + p.window_radius < W && y >= p.window_radius && y + p.window_radius < H
    }

    #[test]
    fn a_textured_plane_gives_its_disparity_to_a_fraction_of_a_pixel_at_every_sub_pixel_phase() {
        let mut matcher = StereoMatcher::new();
        for (k, d) in [30.0, 30.25, 30.5, 30.75, 41.1].into_iter().enumerate() {
            let (left, right, _) = pair(d, None, true, 2.0, 10 + k as u64);
            let disparity = matcher.disparity(&left, &right, &params()).unwrap();
            let inside: Vec<f32> = disparity.enumerate_pixels().filter(|(x, y, _)| interior(*x, *y)).map(|(_, _, p)| p.0[0]).collect();
            let found: Vec<f64> = inside.iter().filter(|&&v| v > 0.0).map(|&v| v as f64 - d).collect();
            let fill = found.len() as f64 / inside.len() as f64;
            let mean = found.iter().sum::<f64>() / found.len() as f64;
            let rms = (found.iter().map(|e| e * e).sum::<f64>() / found.len() as f64).sqrt();
            assert!(fill > 0.97 && mean.abs() < 0.06 && rms < 0.12, "d = {d}: fill {fill:.3}, mean error {mean:.3} px, rms {rms:.3} px");
        }
    }

    #[test]
    fn a_textureless_surface_gives_holes_not_depth() {
        let (left, right, _) = pair(30.0, None, false, 2.0, 3);
        let disparity = StereoMatcher::new().disparity(&left, &right, &params()).unwrap();
        let matched = disparity.iter().filter(|&&v| v > 0.0).count();
        assert_eq!(matched, 0, "{matched} pixels matched on a surface with nothing but noise");
    }

    #[test]
    fn an_occluded_band_gives_holes_and_the_matched_pixels_keep_their_surface_s_disparity() {
        // A foreground strip at disparity 44 over a background at 20: left of the strip (in the
        // left image), 24 columns of background are hidden from the right imager.
        let strip = 120.0..180.0;
        let (left, right, exact_disparity) = pair(20.0, Some((strip.clone(), 44.0)), true, 2.0, 5);
        let disparity = StereoMatcher::new().disparity(&left, &right, &params()).unwrap();
        let (mut occluded, mut occluded_holes, mut matched, mut wrong) = (0, 0, 0, 0);
        for (x, y, p) in disparity.enumerate_pixels() {
            if !interior(x, y) {
                continue;
            }
            let xf = x as f64;
            // Background pixels whose right-image column shows the foreground.
            if !strip.contains(&xf) && strip.contains(&(xf - 20.0 + 44.0)) {
                occluded += 1;
                occluded_holes += (p.0[0] == 0.0) as u32;
            }
            if p.0[0] > 0.0 {
                matched += 1;
                wrong += ((p.0[0] as f64 - exact_disparity[(y * W + x) as usize]).abs() > 1.0) as u32;
            }
        }
        assert!(occluded_holes as f64 > 0.9 * occluded as f64, "{occluded_holes} of {occluded} occluded pixels are holes");
        assert!((wrong as f64) < 0.01 * matched as f64, "{wrong} of {matched} matched pixels more than 1 px off their surface");
    }

    #[test]
    fn the_avx2_kernels_give_the_portable_kernels_bits() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            for (k, (left, right, _)) in [pair(30.3, None, true, 2.0, 21), pair(20.0, Some((120.0..180.0, 44.0)), true, 2.0, 22)].into_iter().enumerate() {
                let mut matcher = StereoMatcher::new();
                let fast = matcher.disparity_with(&left, &right, &params(), true).unwrap();
                let portable = matcher.disparity_with(&left, &right, &params(), false).unwrap();
                assert!(fast.iter().zip(portable.iter()).all(|(a, b)| a.to_bits() == b.to_bits()), "pair {k}");
                assert!(fast.iter().filter(|&&v| v > 0.0).count() > 10_000, "pair {k}: matched");
            }
        }
    }

    #[test]
    fn speckle_removal_clears_small_islands_and_keeps_regions_joined_by_gentle_slopes() {
        // A 30 × 20 ramp (0.5 px per column: one region), a 5 × 5 island at another disparity
        // inside it, and a 6 × 6 patch beside it: only the island and the patch are speckles.
        let mut d = DisparityImage::from_fn(60, 30, |x, y| image::Luma([if x < 30 && y < 20 { 20.0 + 0.5 * x as f32 } else { 0.0 }]));
        for (x, y) in (10..15).flat_map(|x| (5..10).map(move |y| (x, y))) {
            d.put_pixel(x, y, image::Luma([40.0]));
        }
        for (x, y) in (40..46).flat_map(|x| (10..16).map(move |y| (x, y))) {
            d.put_pixel(x, y, image::Luma([25.0]));
        }
        StereoMatcher::new().remove_speckles(&mut d, 50, 1.0);
        let kept = |x, y| d.get_pixel(x, y).0[0] > 0.0;
        assert!(kept(0, 0) && kept(29, 19) && !kept(12, 7) && !kept(42, 12));
        assert_eq!(d.iter().filter(|&&v| v > 0.0).count(), 30 * 20 - 25);
    }

    #[test]
    fn depth_deprojection_and_registration_follow_eqs_5_to_7() {
        let k = PinholeIntrinsics { fx_px: 400.0, fy_px: 400.0, cx_px: 99.5, cy_px: 49.5 };
        let rig = StereoRig { intrinsics: k, baseline_m: 0.05 };
        assert!((rig.depth_m(50.0) - 0.4).abs() < 1e-12 && (rig.disparity_px(0.4) - 50.0).abs() < 1e-12);
        let disparity = DisparityImage::from_fn(200, 100, |x, _| image::Luma([if x < 100 { 50.0 } else { 0.0 }]));
        let depth = depth_from_disparity(&disparity, &rig);
        assert!((depth.get_pixel(10, 10).0[0] - 0.4).abs() < 1e-6 && depth.get_pixel(150, 10).0[0] == 0.0);
        let p = deproject(&k, 139.5, 29.5, 0.4);
        assert!((p - Point3::new(0.04, -0.02, 0.4)).norm() < 1e-12);
        let cloud = point_cloud(&depth, &k);
        assert_eq!(cloud.len(), 100 * 100);
        assert!(cloud.iter().all(|([u, v], q)| (k.project(q).unwrap() - nalgebra::Point2::new(*u as f64, *v as f64)).norm() < 1e-9));

        // A plane 0.4 m away in a target imager 15 mm to the left (−x) with another focal
        // length: the plane keeps its depth, shifted right by 15 mm·f/Z, and what the depth map
        // did not measure stays empty.
        let target = PinholeIntrinsics { fx_px: 600.0, fy_px: 600.0, cx_px: 159.5, cy_px: 119.5 };
        let from_depth = Isometry3::translation(0.015, 0.0, 0.0);
        let registered = register_depth(&depth, &k, &target, (320, 240), &from_depth);
        let edge = |img: &DepthMap, row: u32| (0..img.width()).rev().find(|&x| img.get_pixel(x, row).0[0] > 0.0).unwrap() as f64;
        // The depth map's last measured column (99) ends at u = 99.5: x = (99.5 − 99.5)·Z/f = 0
        // in the depth frame, so at 0.015 m in the target's, u = 159.5 + 600·0.015/0.4 = 182.
        assert_eq!(edge(&registered, 120), 182.0);
        assert!(registered.iter().filter(|&&z| z > 0.0).all(|&z| (z - 0.4).abs() < 1e-6));
        assert!(registered.get_pixel(300, 120).0[0] == 0.0);
        // The first column's left edge, u = −0.5: x = −0.1 m, so u = 159.5 + 600·(−0.085)/0.4 = 32;
        // every column from 32 to 182 is filled, without cracks.
        let filled: Vec<u32> = (0..320).filter(|&x| registered.get_pixel(x, 120).0[0] > 0.0).collect();
        assert_eq!((filled[0], filled.len()), (32, 151));
    }

    #[test]
    fn the_disparity_window_of_a_depth_range_and_bad_parameters() {
        let rig = StereoRig { intrinsics: PinholeIntrinsics { fx_px: 424.0 / 43.5f64.to_radians().tan(), fy_px: 446.8, cx_px: 423.5, cy_px: 239.5 }, baseline_m: 0.05 };
        let p = StereoParams::for_depth_range(&rig, 0.2, 1.0).unwrap();
        assert_eq!((p.min_disparity, p.num_disparities), (StereoParams::default().min_disparity, StereoParams::default().num_disparities));
        assert!(StereoParams::for_depth_range(&rig, 0.05, 1.3).is_err(), "more than 256 disparities");
        let img = GrayImage::new(100, 50);
        let e = StereoMatcher::new().disparity(&img, &img, &StereoParams { window_radius: 9, ..params() }).unwrap_err().to_string();
        assert!(e.contains("window_radius"), "{e}");
        let e = StereoMatcher::new().disparity(&img, &GrayImage::new(99, 50), &params()).unwrap_err().to_string();
        assert!(e.contains("differ"), "{e}");
    }
}
