//! KHR_lights_punctual lights and glTF cameras → components; the default lights raylit adds.

use gltf::camera::Projection as GltfProjection;
use gltf::khr_lights_punctual::Kind;
use raylit_systems::glam::{Quat, Vec3};
use raylit_systems::{AmbientLight, Camera, DirectionalLight, Name, PointLight, Projection, SpotLight, Transform};

/// A light component read from the file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Light {
    Point(PointLight),
    Spot(SpotLight),
    Directional(DirectionalLight),
}

/// Units pass through unchanged: glTF point and spot intensities are candela, directional intensity
/// is lux, matching [`PointLight::intensity`], [`SpotLight::intensity`] and
/// [`DirectionalLight::illuminance`].
pub(crate) fn light(light: &gltf::khr_lights_punctual::Light<'_>) -> Light {
    let color = Vec3::from(light.color());
    let intensity = light.intensity();
    let range = light.range();
    match light.kind() {
        Kind::Point => Light::Point(PointLight { color, intensity, range }),
        Kind::Spot { inner_cone_angle, outer_cone_angle } => {
            Light::Spot(SpotLight { color, intensity, range, inner_cone_angle, outer_cone_angle })
        }
        Kind::Directional => Light::Directional(DirectionalLight { color, illuminance: intensity }),
    }
}

/// A glTF camera as a [`Camera`] component, with its kind ("perspective" / "orthographic").
pub(crate) fn camera(camera: &gltf::Camera<'_>) -> (Camera, &'static str) {
    match camera.projection() {
        GltfProjection::Perspective(p) => (
            Camera {
                projection: Projection::Perspective { yfov: p.yfov(), aspect_ratio: p.aspect_ratio() },
                znear: p.znear(),
                zfar: p.zfar(),
            },
            "perspective",
        ),
        GltfProjection::Orthographic(o) => (
            Camera {
                projection: Projection::Orthographic { xmag: o.xmag(), ymag: o.ymag() },
                znear: o.znear(),
                zfar: Some(o.zfar()),
            },
            "orthographic",
        ),
    }
}

/// Name of the directional light added to scenes that have no light.
pub const DEFAULT_LIGHT_NAME: &str = "raylit default light";
/// Direction (world space) the default light shines along: down, and away from a viewer at +Z.
pub const DEFAULT_LIGHT_DIRECTION: Vec3 = Vec3::new(-0.3, -1.0, -0.5);
/// Illuminance of the default light, lux.
pub const DEFAULT_LIGHT_ILLUMINANCE: f32 = 1.0;
/// The ambient light added to every imported scene (glTF has no ambient term): 3 % grey, enough to
/// keep shadowed sides from being pitch black without washing out the direct light.
pub const DEFAULT_AMBIENT: Vec3 = Vec3::splat(0.03);

/// The default light: a white directional light of [`DEFAULT_LIGHT_ILLUMINANCE`] lux whose local -Z
/// points along [`DEFAULT_LIGHT_DIRECTION`].
pub(crate) fn default_light() -> (Transform, DirectionalLight, Name) {
    let rotation = Quat::from_rotation_arc(Vec3::NEG_Z, DEFAULT_LIGHT_DIRECTION.normalize());
    (
        Transform { rotation, ..Transform::IDENTITY },
        DirectionalLight { color: Vec3::ONE, illuminance: DEFAULT_LIGHT_ILLUMINANCE },
        Name(DEFAULT_LIGHT_NAME.to_string()),
    )
}

pub(crate) fn default_ambient() -> (AmbientLight, Name) {
    (AmbientLight(DEFAULT_AMBIENT), Name("raylit ambient light".to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_light_shines_along_its_direction() {
        let (transform, light, _) = default_light();
        let forward = transform.rotation * Vec3::NEG_Z;
        assert!((forward - DEFAULT_LIGHT_DIRECTION.normalize()).length() < 1e-6);
        assert_eq!(light.illuminance, DEFAULT_LIGHT_ILLUMINANCE);
    }
}
