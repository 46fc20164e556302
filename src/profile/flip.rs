//! LDR FLIP: the perceptual difference between two sRGB 8-bit images, per pixel in [0, 1].
//!
//! Implemented from the paper: Andersson, Nilsson, Akenine-Möller, Oskarsson, Åström & Fairchild,
//! "FLIP: A Difference Evaluator for Alternating Images", Proc. ACM Comput. Graph. Interact. Tech.
//! (HPG) 3(2), 2020. (The `nv-flip` crate would bind NVIDIA's C++ implementation; this module keeps
//! the project free of a C++ build and is small enough to read against the paper.)
//!
//! Colour pipeline: sRGB → linear → YCxCz (linearised CIELAB, D65 white of linear (1,1,1)); each
//! channel filtered by its contrast-sensitivity kernel (sums of Gaussians with the paper's
//! parameters, sampled at `ppd` pixels per degree); back to linear RGB, clamped to [0, 1]; CIELAB
//! with the Hunt adjustment (a, b scaled by 0.01·L); HyAB distance; raised to q_c = 0.7 and
//! compressed with p_c = 0.4, p_t = 0.95 against c_max (HyAB of green and blue, to 0.7).
//! Feature pipeline: normalised luminance Y/Y_n; edges (first Gaussian derivative) and points (second
//! derivative), σ = 0.5·0.082°·ppd, each kernel's positive and negative weights normalised to ±1;
//! ΔE_f = (max(|Δ|edge||, |Δ|point||)/√2)^0.5. Result: ΔE_c^(1 − ΔE_f).
//! Borders are handled by clamping to the edge.

use std::f64::consts::PI;

use crate::output::srgb;

/// Pixels per degree of the paper's default viewing setup: a 0.7 m wide, 3840-pixel monitor at 0.7 m.
pub const DEFAULT_PPD: f64 = 0.7 * (3840.0 / 0.7) * PI / 180.0;

/// Linear sRGB (D65) to XYZ (IEC 61966-2-1).
const RGB_TO_XYZ: [[f64; 3]; 3] = [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]];

fn mul(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

fn inverse(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let c = |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    [
        [c(1, 1, 2, 2) / det, -c(0, 1, 2, 2) / det, c(0, 1, 1, 2) / det],
        [-c(1, 0, 2, 2) / det, c(0, 0, 2, 2) / det, -c(0, 0, 1, 2) / det],
        [c(1, 0, 2, 1) / det, -c(0, 0, 2, 1) / det, c(0, 0, 1, 1) / det],
    ]
}

struct Colour {
    xyz_to_rgb: [[f64; 3]; 3],
    white: [f64; 3],
}

impl Colour {
    fn new() -> Self {
        Self { xyz_to_rgb: inverse(&RGB_TO_XYZ), white: mul(&RGB_TO_XYZ, [1.0; 3]) }
    }
    fn ycxcz(&self, rgb: [f64; 3]) -> [f64; 3] {
        let xyz = mul(&RGB_TO_XYZ, rgb);
        let [x, y, z] = [0, 1, 2].map(|i| xyz[i] / self.white[i]);
        [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]
    }
    fn ycxcz_to_rgb(&self, c: [f64; 3]) -> [f64; 3] {
        let y = (c[0] + 16.0) / 116.0;
        let (x, z) = (y + c[1] / 500.0, y - c[2] / 200.0);
        mul(&self.xyz_to_rgb, [x * self.white[0], y * self.white[1], z * self.white[2]])
    }
    /// CIELAB with the Hunt adjustment.
    fn hunt_lab(&self, rgb: [f64; 3]) -> [f64; 3] {
        let xyz = mul(&RGB_TO_XYZ, rgb);
        let d = 6.0 / 29.0;
        let f = |t: f64| if t > d * d * d { t.cbrt() } else { t / (3.0 * d * d) + 4.0 / 29.0 };
        let [fx, fy, fz] = [0, 1, 2].map(|i| f(xyz[i] / self.white[i]));
        let l = 116.0 * fy - 16.0;
        [l, 0.01 * l * 500.0 * (fx - fy), 0.01 * l * 200.0 * (fy - fz)]
    }
}

fn hyab(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).abs() + ((a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A square kernel of side 2r + 1, row-major.
struct Kernel {
    r: i64,
    w: Vec<f64>,
}

fn csf_kernel(ppd: f64, (a1, b1, a2, b2): (f64, f64, f64, f64)) -> Kernel {
    let max_b = 0.04f64; // the largest b of all three channels sets one radius for all
    let r = (3.0 * (max_b / (2.0 * PI * PI)).sqrt() * ppd).ceil() as i64;
    let dx = 1.0 / ppd;
    let mut w = Vec::new();
    for y in -r..=r {
        for x in -r..=r {
            let z = ((x as f64 * dx).powi(2)) + ((y as f64 * dx).powi(2));
            w.push(a1 * (PI / b1).sqrt() * (-PI * PI * z / b1).exp() + a2 * (PI / b2).sqrt() * (-PI * PI * z / b2).exp());
        }
    }
    let sum: f64 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= sum);
    Kernel { r, w }
}

/// Edge (`second = false`) or point kernel along x; its transpose is the y kernel.
fn feature_kernel(ppd: f64, second: bool) -> (Kernel, Kernel) {
    let sd = 0.5 * 0.082 * ppd;
    let r = (3.0 * sd).ceil() as i64;
    let mut w = Vec::new();
    for y in -r..=r {
        for x in -r..=r {
            let g = (-((x * x + y * y) as f64) / (2.0 * sd * sd)).exp();
            let xf = x as f64;
            w.push(if second { (xf * xf / (sd * sd) - 1.0) * g } else { -xf * g });
        }
    }
    let pos: f64 = w.iter().filter(|v| **v > 0.0).sum();
    let neg: f64 = -w.iter().filter(|v| **v < 0.0).sum::<f64>();
    for v in &mut w {
        *v /= if *v > 0.0 { pos } else { neg };
    }
    let n = (2 * r + 1) as usize;
    let mut t = vec![0.0; w.len()];
    for y in 0..n {
        for x in 0..n {
            t[x * n + y] = w[y * n + x];
        }
    }
    (Kernel { r, w: w.clone() }, Kernel { r, w: t })
}

fn convolve(img: &[f64], width: usize, height: usize, k: &Kernel) -> Vec<f64> {
    let mut out = vec![0.0; img.len()];
    let n = (2 * k.r + 1) as usize;
    for y in 0..height as i64 {
        for x in 0..width as i64 {
            let mut acc = 0.0;
            for ky in -k.r..=k.r {
                let sy = (y + ky).clamp(0, height as i64 - 1) as usize;
                let row = &k.w[(ky + k.r) as usize * n..];
                for kx in -k.r..=k.r {
                    let sx = (x + kx).clamp(0, width as i64 - 1) as usize;
                    acc += row[(kx + k.r) as usize] * img[sy * width + sx];
                }
            }
            out[y as usize * width + x as usize] = acc;
        }
    }
    out
}

/// The per-pixel LDR FLIP error map of `test` against `reference` (both sRGB 8-bit, row-major RGB).
pub fn flip_ldr(reference: &[[u8; 3]], test: &[[u8; 3]], width: usize, height: usize, ppd: f64) -> Vec<f64> {
    assert_eq!(reference.len(), width * height);
    assert_eq!(test.len(), width * height);
    let c = Colour::new();
    let channels = [(1.0, 0.0047, 0.0, 1e-5), (1.0, 0.0053, 0.0, 1e-5), (34.1, 0.04, 13.5, 0.025)];
    let csf: Vec<Kernel> = channels.iter().map(|&p| csf_kernel(ppd, p)).collect();
    let (edge_x, edge_y) = feature_kernel(ppd, false);
    let (point_x, point_y) = feature_kernel(ppd, true);
    let prepare = |img: &[[u8; 3]]| {
        let ycc: Vec<[f64; 3]> = img.iter().map(|p| c.ycxcz(p.map(srgb::decode8::<f64>))).collect();
        let filtered: Vec<Vec<f64>> = (0..3)
            .map(|ch| convolve(&ycc.iter().map(|v| v[ch]).collect::<Vec<_>>(), width, height, &csf[ch]))
            .collect();
        let lab: Vec<[f64; 3]> = (0..img.len())
            .map(|i| {
                let rgb = c.ycxcz_to_rgb([filtered[0][i], filtered[1][i], filtered[2][i]]).map(|v| v.clamp(0.0, 1.0));
                c.hunt_lab(rgb)
            })
            .collect();
        let y: Vec<f64> = ycc.iter().map(|v| (v[0] + 16.0) / 116.0).collect();
        let mag = |kx: &Kernel, ky: &Kernel| {
            let (gx, gy) = (convolve(&y, width, height, kx), convolve(&y, width, height, ky));
            gx.iter().zip(&gy).map(|(a, b)| (a * a + b * b).sqrt()).collect::<Vec<_>>()
        };
        (lab, mag(&edge_x, &edge_y), mag(&point_x, &point_y))
    };
    let (lab_r, edge_r, point_r) = prepare(reference);
    let (lab_t, edge_t, point_t) = prepare(test);
    let qc = 0.7;
    let (pc, pt) = (0.4, 0.95);
    let cmax = hyab(c.hunt_lab([0.0, 1.0, 0.0]), c.hunt_lab([0.0, 0.0, 1.0])).powf(qc);
    (0..width * height)
        .map(|i| {
            let dc = hyab(lab_r[i], lab_t[i]).powf(qc);
            let dc = if dc < pc * cmax { pt / (pc * cmax) * dc } else { pt + (dc - pc * cmax) / (cmax - pc * cmax) * (1.0 - pt) };
            let df = ((edge_r[i] - edge_t[i]).abs().max((point_r[i] - point_t[i]).abs()) / 2f64.sqrt()).powf(0.5);
            dc.powf(1.0 - df)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_images_score_zero_and_black_vs_white_scores_high() {
        let (w, h) = (24, 16);
        let a: Vec<[u8; 3]> = (0..w * h).map(|i| [(i * 7 % 256) as u8, 128, (i % 256) as u8]).collect();
        assert!(flip_ldr(&a, &a, w, h, DEFAULT_PPD).iter().all(|&v| v == 0.0));
        let black = vec![[0u8; 3]; w * h];
        let white = vec![[255u8; 3]; w * h];
        let f = flip_ldr(&black, &white, w, h, DEFAULT_PPD);
        assert!(f.iter().all(|&v| v > 0.9 && v <= 1.0), "{}", f[0]);
        // A one-code change is nearly invisible; a larger one scores more.
        let grey = vec![[100u8; 3]; w * h];
        let grey1 = vec![[101u8; 3]; w * h];
        let grey20 = vec![[120u8; 3]; w * h];
        let (f1, f20) = (flip_ldr(&grey, &grey1, w, h, DEFAULT_PPD)[0], flip_ldr(&grey, &grey20, w, h, DEFAULT_PPD)[0]);
        assert!(f1 < 0.05 && f20 > f1 * 5.0, "{f1} {f20}");
    }
}
