//! The frame's lights in render space, and what each delivers to a surface point. This is the one
//! place where light units are converted into the `l_d = l_s` of the lighting model.
//!
//! For a point or spot light of colour `c` and intensity `I` (candela) at distance `d`:
//! `l = c · I · falloff(d) · cone`, with `falloff(d) = window(d) / d²` under
//! [`Falloff::InverseSquare`] (KHR_lights_punctual: `window(d) = clamp(1 − (d/range)⁴, 0, 1)²`, 1
//! without a range) and `falloff(d) = 1` inside the range under [`Falloff::None`] (the lecture model).
//! `cone` is KHR_lights_punctual's smooth spot falloff (1 for point lights). A directional light
//! delivers `c · E` (lux) at every point.

use glam::Vec3;

use crate::scene::components::Falloff;

/// A light as the shading kernels see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    Point { position: Vec3, intensity: Vec3, range: Option<f32> },
    Spot { position: Vec3, intensity: Vec3, range: Option<f32>, direction: Vec3, angle_scale: f32, angle_offset: f32 },
    /// `to_light`: unit vector from surfaces toward the light.
    Directional { to_light: Vec3, illuminance: Vec3 },
}

/// Light arriving at a point: unit direction toward the light, the distance a shadow ray must stay
/// unblocked for (infinite for directional lights), and `l` (per RGB channel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Incident {
    pub to_light: Vec3,
    pub distance: f32,
    pub radiance: Vec3,
}

/// KHR_lights_punctual's spot cone constants: `cone = clamp(cos θ · scale + offset, 0, 1)²`.
pub fn spot_cone_constants(inner: f32, outer: f32) -> (f32, f32) {
    let scale = 1.0 / (inner.cos() - outer.cos()).max(0.001);
    (scale, -outer.cos() * scale)
}

/// `clamp(1 − (d/range)⁴, 0, 1)²` (KHR_lights_punctual's recommended range window).
#[inline]
pub fn range_window(distance: f32, range: f32) -> f32 {
    let r = distance / range;
    let w = (1.0 - (r * r) * (r * r)).clamp(0.0, 1.0);
    w * w
}

#[inline]
fn distance_factor(d: f32, range: Option<f32>, falloff: Falloff) -> f32 {
    match (falloff, range) {
        (_, Some(r)) if d >= r => 0.0,
        (Falloff::InverseSquare, Some(r)) => range_window(d, r) / (d * d),
        (Falloff::InverseSquare, None) => 1.0 / (d * d),
        (Falloff::None, _) => 1.0,
    }
}

impl Light {
    /// Where a point or spot light is; `None` for a directional light.
    #[inline]
    pub fn position(&self) -> Option<Vec3> {
        match *self {
            Light::Point { position, .. } | Light::Spot { position, .. } => Some(position),
            Light::Directional { .. } => None,
        }
    }

    /// What this light delivers at `p`, or `None` when it delivers nothing there (out of range, outside
    /// the cone, or `p` exactly at the light).
    #[inline]
    pub fn incident(&self, p: Vec3, falloff: Falloff) -> Option<Incident> {
        match *self {
            Light::Directional { to_light, illuminance } => {
                Some(Incident { to_light, distance: f32::INFINITY, radiance: illuminance })
            }
            Light::Point { position, intensity, range } => {
                let v = position - p;
                let d = v.length();
                if !(d > 0.0) || !d.is_finite() {
                    return None;
                }
                let f = distance_factor(d, range, falloff);
                (f > 0.0).then(|| Incident { to_light: v / d, distance: d, radiance: intensity * f })
            }
            Light::Spot { position, intensity, range, direction, angle_scale, angle_offset } => {
                let v = position - p;
                let d = v.length();
                if !(d > 0.0) || !d.is_finite() {
                    return None;
                }
                let l = v / d;
                let cone = ((-l).dot(direction) * angle_scale + angle_offset).clamp(0.0, 1.0);
                let f = distance_factor(d, range, falloff) * cone * cone;
                (f > 0.0).then(|| Incident { to_light: l, distance: d, radiance: intensity * f })
            }
        }
    }
}

/// All lights of the frame plus the scene ambient `l_a`.
#[derive(Clone, Debug, Default)]
pub struct LightSet {
    pub lights: Vec<Light>,
    /// The entity each light of `lights` comes from (same order; empty for a set built by hand).
    pub sources: Vec<hecs::Entity>,
    pub ambient: Vec3,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_square_and_window() {
        let l = Light::Point { position: Vec3::new(0.0, 2.0, 0.0), intensity: Vec3::splat(8.0), range: None };
        let i = l.incident(Vec3::ZERO, Falloff::InverseSquare).unwrap();
        assert_eq!(i.radiance, Vec3::splat(2.0));
        assert_eq!(i.to_light, Vec3::Y);
        assert_eq!(i.distance, 2.0);
        assert_eq!(l.incident(Vec3::ZERO, Falloff::None).unwrap().radiance, Vec3::splat(8.0));
        let ranged = Light::Point { position: Vec3::new(0.0, 2.0, 0.0), intensity: Vec3::splat(8.0), range: Some(2.0) };
        assert!(ranged.incident(Vec3::ZERO, Falloff::InverseSquare).is_none());
        assert!(ranged.incident(Vec3::ZERO, Falloff::None).is_none());
        assert_eq!(range_window(1.0, 2.0), (1.0f32 - 1.0 / 16.0).powi(2));
    }

    #[test]
    fn spot_cone_is_full_inside_and_zero_outside() {
        let (s, o) = spot_cone_constants(0.2, 0.4);
        let l = Light::Spot { position: Vec3::Y, intensity: Vec3::ONE, range: None, direction: Vec3::NEG_Y, angle_scale: s, angle_offset: o };
        assert_eq!(l.incident(Vec3::ZERO, Falloff::None).unwrap().radiance, Vec3::ONE);
        assert!(l.incident(Vec3::new(1.0, 0.0, 0.0), Falloff::None).is_none());
    }
}
