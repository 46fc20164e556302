//! Deterministic per-sample random directions: an integer hash of (entity, sample, ray), an
//! orthonormal basis around a normal, and cosine-weighted hemisphere directions.

use glam::Vec3;

/// 32-bit integer hash ("lowbias32", Chris Wellons, "Prospecting for Hash Functions", 2018).
#[inline]
pub(crate) fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Hash of a sample's identity: the same value whatever the thread, tile or batch that asks.
#[inline]
pub(crate) fn sample_seed(entity_bits: u64, sample: u64) -> u32 {
    let h = hash32(entity_bits as u32 ^ hash32((entity_bits >> 32) as u32));
    let h = hash32(h ^ sample as u32);
    hash32(h ^ (sample >> 32) as u32)
}

/// Two numbers in [0, 1) for ray `k` of the sample with seed `seed`.
#[inline]
pub(crate) fn uniform2(seed: u32, k: u32) -> (f32, f32) {
    let a = hash32(seed ^ hash32(k.wrapping_mul(2).wrapping_add(1)));
    let b = hash32(a ^ 0x9e37_79b9);
    ((a >> 8) as f32 * (1.0 / 16_777_216.0), (b >> 8) as f32 * (1.0 / 16_777_216.0))
}

/// Orthonormal basis `(t, b)` with `t × b = n` for a unit `n` (Duff et al., "Building an Orthonormal
/// Basis, Revisited", JCGT 6(1), 2017).
#[inline]
pub(crate) fn tangent_frame(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x), Vec3::new(b, sign + n.y * n.y * a, -n.y))
}

/// Cosine-weighted direction about unit `n` from `(u1, u2)`: Shirley & Chiu's concentric square-to-disk
/// map ("A Low Distortion Map Between Disk and Square", JGT 2(3), 1997), lifted to the hemisphere
/// (Malley's method). Never exactly tangent (`z > 0` for `u < 1`).
#[inline]
pub(crate) fn cosine_hemisphere(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let (a, b) = (2.0 * u1 - 1.0, 2.0 * u2 - 1.0);
    let (r, phi) = if a == 0.0 && b == 0.0 {
        (0.0, 0.0)
    } else if a * a > b * b {
        (a, std::f32::consts::FRAC_PI_4 * (b / a))
    } else {
        (b, std::f32::consts::FRAC_PI_2 - std::f32::consts::FRAC_PI_4 * (a / b))
    };
    let (x, y) = (r * phi.cos(), r * phi.sin());
    let z = (1.0 - x * x - y * y).max(0.0).sqrt();
    let (t, bt) = tangent_frame(n);
    (t * x + bt * y + n * z).normalize_or(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_and_directions_stay_in_the_hemisphere() {
        for n in [Vec3::Y, Vec3::NEG_Z, Vec3::new(0.3, -0.5, 0.8).normalize()] {
            let (t, b) = tangent_frame(n);
            assert!(t.dot(n).abs() < 1e-6 && b.dot(n).abs() < 1e-6 && t.dot(b).abs() < 1e-6);
            assert!((t.cross(b) - n).length() < 1e-5);
            let mut mean_cos = 0.0;
            for k in 0..4096 {
                let (u1, u2) = uniform2(sample_seed(7, 3), k);
                let d = cosine_hemisphere(n, u1, u2);
                assert!(d.dot(n) >= 0.0);
                mean_cos += d.dot(n) / 4096.0;
            }
            // E[cos θ] under a cosine distribution is 2/3.
            assert!((mean_cos - 2.0 / 3.0).abs() < 0.02, "{mean_cos}");
        }
    }
}
