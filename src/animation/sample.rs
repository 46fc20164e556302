//! Keyframe sampling per the glTF 2.0 specification (§3.11 "Animations" and Appendix C "Animation
//! sampler interpolation modes").
//!
//! A [`Sampler`] holds strictly increasing key times (seconds) and `width` floats per key (three
//! groups of `width` per key for CUBICSPLINE: in-tangent, value, out-tangent). Sampling clamps: before
//! the first key the first value is held, after the last key the last value.
//!
//! - STEP: the value of the key at or before `t`.
//! - LINEAR: `(1 − u)·v_k + u·v_{k+1}`, `u = (t − t_k) / (t_{k+1} − t_k)`; rotations use spherical
//!   linear interpolation along the shorter arc.
//! - CUBICSPLINE (Hermite): with `t_d = t_{k+1} − t_k`,
//!   `p(u) = (2u³ − 3u² + 1)·v_k + t_d(u³ − 2u² + u)·b_k + (−2u³ + 3u²)·v_{k+1} + t_d(u³ − u²)·a_{k+1}`
//!   where `b_k` is key k's out-tangent and `a_{k+1}` key k+1's in-tangent; rotations are normalised
//!   afterwards.

use raylit_systems::glam::Quat;

/// How values between keys are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    Step,
    Linear,
    CubicSpline,
}

/// Keyframes of one animated property.
#[derive(Clone, Debug, PartialEq)]
pub struct Sampler {
    pub interpolation: Interpolation,
    /// Seconds, strictly increasing, at least one.
    pub times: Vec<f32>,
    /// `width` floats per key; CUBICSPLINE: `3 · width` per key (in-tangent, value, out-tangent).
    pub values: Vec<f32>,
    /// Floats per value: 3 (translation, scale), 4 (rotation, x y z w) or the morph target count.
    pub width: usize,
}

/// Where `t` falls among the keys.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Segment {
    /// Exactly one key applies (clamped, or STEP): its index.
    Key(usize),
    /// Between key `k` and `k + 1`, at fraction `u` in [0, 1).
    Between(usize, f32),
}

/// The segment of `times` containing `t` (clamped at both ends). `times` must not be empty.
pub fn segment(times: &[f32], t: f32) -> Segment {
    debug_assert!(!times.is_empty());
    let last = times.len() - 1;
    // NaN compares false everywhere: it lands on the first key.
    if !(t > times[0]) {
        return Segment::Key(0);
    }
    if t >= times[last] {
        return Segment::Key(last);
    }
    // First key strictly after t; t > times[0] so k ≥ 1.
    let next = times.partition_point(|&key| key <= t);
    let k = next - 1;
    let u = (t - times[k]) / (times[next] - times[k]);
    Segment::Between(k, u.clamp(0.0, 1.0))
}

impl Sampler {
    /// The value part (not the tangents) of key `k`.
    pub fn key_value(&self, k: usize) -> &[f32] {
        let w = self.width;
        match self.interpolation {
            Interpolation::CubicSpline => &self.values[(3 * k + 1) * w..(3 * k + 2) * w],
            _ => &self.values[k * w..(k + 1) * w],
        }
    }

    fn in_tangent(&self, k: usize) -> &[f32] {
        &self.values[3 * k * self.width..(3 * k + 1) * self.width]
    }

    fn out_tangent(&self, k: usize) -> &[f32] {
        &self.values[(3 * k + 2) * self.width..(3 * k + 3) * self.width]
    }

    /// Samples the component-wise value at `t` into `out` (`width` floats). Used for translation,
    /// scale and morph weights.
    pub fn sample_into(&self, t: f32, out: &mut [f32]) {
        debug_assert_eq!(out.len(), self.width);
        match (segment(&self.times, t), self.interpolation) {
            (Segment::Key(k), _) | (Segment::Between(k, _), Interpolation::Step) => {
                out.copy_from_slice(self.key_value(k))
            }
            (Segment::Between(k, u), Interpolation::Linear) => {
                let (a, b) = (self.key_value(k), self.key_value(k + 1));
                for i in 0..out.len() {
                    out[i] = a[i] * (1.0 - u) + b[i] * u;
                }
            }
            (Segment::Between(k, u), Interpolation::CubicSpline) => {
                let td = self.times[k + 1] - self.times[k];
                let (u2, u3) = (u * u, u * u * u);
                let h_v0 = 2.0 * u3 - 3.0 * u2 + 1.0;
                let h_b0 = td * (u3 - 2.0 * u2 + u);
                let h_v1 = -2.0 * u3 + 3.0 * u2;
                let h_a1 = td * (u3 - u2);
                let (v0, b0, v1, a1) = (
                    self.key_value(k),
                    self.out_tangent(k),
                    self.key_value(k + 1),
                    self.in_tangent(k + 1),
                );
                for i in 0..out.len() {
                    out[i] = h_v0 * v0[i] + h_b0 * b0[i] + h_v1 * v1[i] + h_a1 * a1[i];
                }
            }
        }
    }

    /// Samples a rotation (x, y, z, w) at `t`: slerp along the shorter arc for LINEAR, Hermite then
    /// normalisation for CUBICSPLINE. Always a unit quaternion (the identity if the data is zero).
    pub fn sample_rotation(&self, t: f32) -> Quat {
        debug_assert_eq!(self.width, 4);
        let q = |s: &[f32]| Quat::from_xyzw(s[0], s[1], s[2], s[3]);
        let rotation = match (segment(&self.times, t), self.interpolation) {
            (Segment::Between(k, u), Interpolation::Linear) => {
                slerp_short(q(self.key_value(k)), q(self.key_value(k + 1)), u)
            }
            (Segment::Between(_, _), Interpolation::CubicSpline) => {
                let mut v = [0.0; 4];
                self.sample_into(t, &mut v);
                q(&v)
            }
            (Segment::Key(k), _) | (Segment::Between(k, _), Interpolation::Step) => q(self.key_value(k)),
        };
        normalize_or_identity(rotation)
    }
}

/// `q / |q|`, or the identity when `q` is zero or not finite.
pub fn normalize_or_identity(q: Quat) -> Quat {
    let len = q.length();
    if len.is_finite() && len > 1e-12 {
        q / len
    } else {
        Quat::IDENTITY
    }
}

/// Spherical linear interpolation from `a` to `b` along the shorter arc (the glTF spec's formula:
/// `s = sign(a·b)`, `θ = acos|a·b|`, `q = sin((1−u)θ)/sin θ · a + s · sin(uθ)/sin θ · b`), falling
/// back to normalised linear interpolation when the keys are nearly parallel. Inputs are normalised.
pub fn slerp_short(a: Quat, b: Quat, u: f32) -> Quat {
    let a = normalize_or_identity(a);
    let mut b = normalize_or_identity(b);
    let mut dot = a.dot(b);
    if dot < 0.0 {
        b = -b;
        dot = -dot;
    }
    if dot > 0.9995 {
        return (a * (1.0 - u) + b * u).normalize();
    }
    let theta = dot.min(1.0).acos();
    let s = theta.sin();
    (a * (((1.0 - u) * theta).sin() / s) + b * ((u * theta).sin() / s)).normalize()
}

/// Decodes one component of a normalised-integer accessor to a float (glTF 2.0 §3.11, "Animations":
/// `f = max(c / 127, −1)` for i8, `c / 255` for u8, `max(c / 32767, −1)` for i16, `c / 65535` for u16).
pub fn decode_i8(c: i8) -> f32 {
    (c as f32 / 127.0).max(-1.0)
}
/// See [`decode_i8`].
pub fn decode_u8(c: u8) -> f32 {
    c as f32 / 255.0
}
/// See [`decode_i8`].
pub fn decode_i16(c: i16) -> f32 {
    (c as f32 / 32767.0).max(-1.0)
}
/// See [`decode_i8`].
pub fn decode_u16(c: u16) -> f32 {
    c as f32 / 65535.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sampler(interpolation: Interpolation, times: &[f32], values: &[f32], width: usize) -> Sampler {
        Sampler {
            interpolation,
            times: times.to_vec(),
            values: values.to_vec(),
            width,
        }
    }

    #[test]
    fn sampling_clamps_before_the_first_and_after_the_last_key() {
        let s = sampler(Interpolation::Linear, &[1.0, 2.0], &[10.0, 20.0], 1);
        let mut v = [0.0];
        s.sample_into(0.0, &mut v);
        assert_eq!(v[0], 10.0);
        s.sample_into(5.0, &mut v);
        assert_eq!(v[0], 20.0);
        s.sample_into(f32::NAN, &mut v);
        assert_eq!(v[0], 10.0);
    }

    #[test]
    fn step_holds_the_previous_key_and_switches_exactly_at_the_next() {
        let s = sampler(Interpolation::Step, &[0.0, 1.0, 2.0], &[1.0, 2.0, 3.0], 1);
        let mut v = [0.0];
        for (t, want) in [(0.0, 1.0), (0.999, 1.0), (1.0, 2.0), (1.5, 2.0), (2.0, 3.0)] {
            s.sample_into(t, &mut v);
            assert_eq!(v[0], want, "t = {t}");
        }
    }

    #[test]
    fn cubic_spline_hits_the_keys_and_follows_the_tangents() {
        // One component, keys at 0 and 2 with values 0 and 1, out-tangent of key 0 = 1, in-tangent of
        // key 1 = 0: p(u) = td(u³ − 2u² + u)·1 + (−2u³ + 3u²)·1, td = 2.
        let s = sampler(
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &[9.0, 0.0, 1.0, 0.0, 1.0, 9.0],
            1,
        );
        let mut v = [0.0];
        s.sample_into(0.0, &mut v);
        assert_eq!(v[0], 0.0);
        s.sample_into(2.0, &mut v);
        assert_eq!(v[0], 1.0);
        s.sample_into(1.0, &mut v);
        let u = 0.5f32;
        let want = 2.0 * (u.powi(3) - 2.0 * u * u + u) + (-2.0 * u.powi(3) + 3.0 * u * u);
        assert!((v[0] - want).abs() < 1e-6);
    }

    #[test]
    fn slerp_takes_the_short_way_round() {
        let a = Quat::from_rotation_z(0.1);
        let b = -Quat::from_rotation_z(0.3); // same rotation as +q, on the far hemisphere
        let mid = slerp_short(a, b, 0.5);
        assert!(mid.angle_between(Quat::from_rotation_z(0.2)) < 1e-5);
    }

    #[test]
    fn normalised_integers_decode_per_the_spec() {
        assert_eq!(decode_i8(-128), -1.0);
        assert_eq!(decode_i8(127), 1.0);
        assert_eq!(decode_u8(255), 1.0);
        assert_eq!(decode_i16(-32768), -1.0);
        assert_eq!(decode_u16(65535), 1.0);
        assert!((decode_i16(16384) - 16384.0 / 32767.0).abs() < 1e-7);
    }
}
