//! Texel-space denoising of bounce light: the edge-avoiding à-trous wavelet filter of Dammertz,
//! Sewtz, Hanika and Lensch ("Edge-Avoiding À-Trous Wavelet Transform for Fast Global Illumination
//! Filtering", HPG 2010), guided by each texel's world position and normal, never across charts.
//!
//! Only the bounce light is filtered: direct light is exact (one shadow ray per light and sample
//! point, no noise), so its shadow edges stay as sharp as the texels allow. Three passes with the
//! B3-spline kernel `(1, 4, 6, 4, 1)/16` at holes of 1, 2 and 4 texels cover a 29-texel footprint.
//! A neighbour's weight is the kernel's times
//! `exp(−|p − p'|² / 2σ_p²) · max(0, n·n')^NORMAL_POWER · exp(−δ² / 2σ_c²)`, and zero unless it is a
//! computed texel of the same chart. `σ_p` is 1.5 hole widths in metres at the centre texel's own
//! texel size, so texels that are neighbours in the lightmap but not on the surface (a fold, a gap in
//! the chart) do not mix, and the normal term keeps creases. `δ` is the relative difference of the two
//! values and `σ_c` halves at every pass (the paper's colour term), so real changes of the bounce
//! light survive while noise is averaged. At a few paths per texel neighbours differ by more than any
//! real change, so `δ` compares the values after a geometry-only step of the same pass, not the noisy
//! values themselves. Weights are normalised, so a constant stays exactly constant (up to rounding).
//!
//! Measured choices (RMS error against many paths; `tests/bake/bounce.rs` and
//! `examples/bounce_light.rs`):
//! - Without the colour term, the filter blurs the bounce light's own gradients away. On the tests'
//!   floor-and-block scene at 32² texels of 12.5 cm and 16 paths, the error was 0.042 (two passes) to
//!   0.113 (five), against 0.034 unfiltered.
//! - With the colour term on the noisy values, that scene came to 0.011, but the Cornell-style box of
//!   the example (RMS relative error against 4096 paths) hardly gained: 102 % to 100 % at 16 paths,
//!   22 % to 16 % at 256. Its low-path noise is larger than `σ_c`, so every neighbour was refused.
//! - With the colour term on the smoothed values (what is used), the Cornell-style box fell from
//!   102 % to 45 % at 16 paths, from 48 % to 10 % at 64 and from 22 % to 8 % at 256. The
//!   floor-and-block scene at 64² texels fell from 0.036 to 0.011, and at 32² from 0.034 to 0.025:
//!   at coarse texels, smoothing the guide costs edges.

use glam::Vec3;

/// What the filter knows of a computed texel.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Guide {
    pub position: Vec3,
    pub normal: Vec3,
    /// Metres one texel spans on its triangle.
    pub texel_metres: f32,
    /// The UV chart the texel lies in; `u32::MAX`: not a computed texel (not filtered, never a
    /// neighbour).
    pub chart: u32,
}

impl Guide {
    pub const NONE: Guide = Guide { position: Vec3::ZERO, normal: Vec3::ZERO, texel_metres: 0.0, chart: u32::MAX };
}

/// Exponent of the normal term.
const NORMAL_POWER: i32 = 32;
/// Passes (holes 1, 2, 4, …).
const PASSES: u32 = 3;
/// The colour term's width on the first pass, in relative difference `|c − c'| / (|c| + |c'|)`;
/// halved at every pass, as in the paper.
const SIGMA_COLOUR: f32 = 0.15;

/// Filters `values` (a `width × height` map, row-major) in place where `guides` marks computed texels.
pub(crate) fn denoise(width: u32, height: u32, values: &mut [Vec3], guides: &[Guide]) {
    for pass in 0..PASSES {
        let hole = 1i64 << pass;
        // The colour term compares the geometry-only smoothed values, not the noisy ones: at a few
        // paths per texel, neighbours differ by more than any real gradient.
        let smooth = step(width, height, values, guides, hole, None);
        let sigma = SIGMA_COLOUR / (1u32 << pass) as f32;
        let next = step(width, height, values, guides, hole, Some((&smooth, 1.0 / (2.0 * sigma * sigma))));
        values.copy_from_slice(&next);
    }
}

/// One à-trous step at `hole`: each computed texel the normalised weighted mean of its 5 × 5
/// neighbours `hole` texels apart; with `colour = (c, 1/2σ_c²)`, weighted by the relative difference
/// of their values in `c` too.
fn step(width: u32, height: u32, values: &[Vec3], guides: &[Guide], hole: i64, colour: Option<(&[Vec3], f32)>) -> Vec<Vec3> {
    const KERNEL: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    let (w, h) = (width as i64, height as i64);
    let mut next = values.to_vec();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let g = guides[i];
            if g.chart == u32::MAX {
                continue;
            }
            let sigma = 1.5 * hole as f32 * g.texel_metres;
            let inv_two_sigma2 = if sigma > 0.0 { 1.0 / (2.0 * sigma * sigma) } else { 0.0 };
            let (mut sum, mut total) = (Vec3::ZERO, 0.0f32);
            for (j, ky) in KERNEL.iter().enumerate() {
                let qy = y + (j as i64 - 2) * hole;
                if !(0..h).contains(&qy) {
                    continue;
                }
                for (k, kx) in KERNEL.iter().enumerate() {
                    let qx = x + (k as i64 - 2) * hole;
                    if !(0..w).contains(&qx) {
                        continue;
                    }
                    let q = (qy * w + qx) as usize;
                    let gq = guides[q];
                    if gq.chart != g.chart {
                        continue;
                    }
                    let d2 = (gq.position - g.position).length_squared();
                    let facing = g.normal.dot(gq.normal).max(0.0);
                    let mut weight = ky * kx * (-d2 * inv_two_sigma2).exp() * facing.powi(NORMAL_POWER);
                    if let Some((c, inv_two_sigma_c2)) = colour {
                        let (a, b) = (c[i], c[q]);
                        let delta = (a - b).length() / (a.length() + b.length()).max(f32::MIN_POSITIVE);
                        weight *= (-delta * delta * inv_two_sigma_c2).exp();
                    }
                    if weight > 0.0 {
                        sum += values[q] * weight;
                        total += weight;
                    }
                }
            }
            // The centre always counts (its own weight is the kernel's 36/256, facing 1).
            next[i] = if total > 0.0 { sum / total } else { values[i] };
        }
    }
    next
}

/// The UV chart of each triangle: triangles sharing an edge whose two corners are the same texel
/// coordinates (bit for bit) are in one chart. Returns one id per triangle, numbered from 0.
pub(crate) fn charts(corners: &[[glam::DVec2; 3]]) -> Vec<u32> {
    let mut parent: Vec<usize> = (0..corners.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let key = |p: glam::DVec2| (p.x.to_bits(), p.y.to_bits());
    let mut edges: std::collections::HashMap<_, usize> = std::collections::HashMap::new();
    for (t, c) in corners.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (key(c[e]), key(c[(e + 1) % 3]));
            let edge = if a < b { (a, b) } else { (b, a) };
            match edges.get(&edge) {
                Some(&other) => {
                    let (ra, rb) = (root(&mut parent, t), root(&mut parent, other));
                    parent[ra.max(rb)] = ra.min(rb);
                }
                None => {
                    edges.insert(edge, t);
                }
            }
        }
    }
    let mut ids = vec![u32::MAX; corners.len()];
    let mut next = 0u32;
    let mut out = Vec::with_capacity(corners.len());
    for t in 0..corners.len() {
        let r = root(&mut parent, t);
        if ids[r] == u32::MAX {
            ids[r] = next;
            next += 1;
        }
        out.push(ids[r]);
    }
    out
}

#[cfg(test)]
mod tests {
    use glam::DVec2;

    use super::*;

    /// A `w × h` map of one flat surface, one texel = 1 cm, the left `split` columns in chart 0 and
    /// the rest in chart 1 (or all in chart 0).
    fn flat(w: u32, h: u32, split: u32, two_charts: bool) -> Vec<Guide> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let chart = if two_charts && x >= split { 1 } else { 0 };
                Guide { position: Vec3::new(x as f32 * 0.01, 0.0, y as f32 * 0.01), normal: Vec3::Y, texel_metres: 0.01, chart }
            })
            .collect()
    }

    #[test]
    fn light_never_crosses_from_one_chart_into_another() {
        let (w, h) = (24, 8);
        // A step small enough for the colour term to let through.
        let start: Vec<Vec3> = (0..w * h).map(|i| Vec3::splat(if i % w < 12 { 1.0 } else { 0.9 })).collect();
        let mut v = start.clone();
        denoise(w, h, &mut v, &flat(w, h, 12, true));
        for (i, t) in v.iter().enumerate() {
            assert!((*t - start[i]).abs().max_element() < 1e-6, "texel {i} changed across the chart border: {t}");
        }
        // The same surface as one chart: the step is smoothed (so the test above can fail).
        let mut one = start.clone();
        denoise(w, h, &mut one, &flat(w, h, 12, false));
        assert!(one[12].x > 0.905 && one[11].x < 0.995, "{} {}", one[11], one[12]);
        // And a large step (a real change of the light, relative difference 1) stays a step even on
        // one chart: the colour term keeps the two sides from mixing.
        let steep: Vec<Vec3> = (0..w * h).map(|i| if i % w < 12 { Vec3::ONE } else { Vec3::ZERO }).collect();
        let mut kept = steep.clone();
        denoise(w, h, &mut kept, &flat(w, h, 12, false));
        assert!(kept[11].x > 0.9 && kept[12].x < 0.1, "{} {}", kept[11], kept[12]);
    }

    #[test]
    fn a_constant_stays_constant_and_noise_falls() {
        let (w, h) = (32, 32);
        let guides = flat(w, h, 0, false);
        let mut c = vec![Vec3::splat(0.37); (w * h) as usize];
        denoise(w, h, &mut c, &guides);
        assert!(c.iter().all(|t| (t.x - 0.37).abs() < 1e-6), "a constant moved");
        // Noise of ±5 % around 0.5: the spread falls by well over half.
        let mut state = 12345u32;
        let mut noisy: Vec<Vec3> = (0..w * h)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                Vec3::splat(0.5 + 0.1 * ((state >> 8) as f32 / 16_777_216.0 - 0.5))
            })
            .collect();
        let spread = |v: &[Vec3]| (v.iter().map(|t| (t.x - 0.5).powi(2)).sum::<f32>() / v.len() as f32).sqrt();
        let before = spread(&noisy);
        denoise(w, h, &mut noisy, &guides);
        assert!(spread(&noisy) < 0.4 * before, "{} from {before}", spread(&noisy));
    }

    #[test]
    fn a_crease_and_a_gap_in_space_stop_the_filter() {
        // Two halves of one chart: at a right angle (normals differ), then coplanar but 1 m apart.
        let (w, h) = (16, 4);
        let start: Vec<Vec3> = (0..w * h).map(|i| Vec3::splat(if i % w < 8 { 1.0 } else { 0.95 })).collect();
        for case in 0..2 {
            let mut g = flat(w, h, 8, false);
            for (i, t) in g.iter_mut().enumerate() {
                if i as u32 % w >= 8 {
                    match case {
                        0 => t.normal = Vec3::X,
                        _ => t.position.y += 1.0,
                    }
                }
            }
            let mut v = start.clone();
            denoise(w, h, &mut v, &g);
            assert!(v.iter().zip(&start).all(|(a, b)| (*a - *b).abs().max_element() < 1e-6), "case {case}");
        }
    }

    #[test]
    fn charts_join_triangles_that_share_an_edge_only() {
        let p = |x: f64, y: f64| DVec2::new(x, y);
        let corners = [
            [p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)],
            [p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)], // shares an edge with the first
            [p(1.0, 1.0), p(2.0, 1.0), p(2.0, 2.0)], // shares only a corner
            [p(5.0, 5.0), p(6.0, 5.0), p(6.0, 6.0)],
        ];
        assert_eq!(charts(&corners), vec![0, 0, 1, 2]);
    }
}
