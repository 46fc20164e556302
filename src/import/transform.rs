//! A glTF node's local transform → [`Transform`] (TRS), decomposing matrices.

use gltf::scene::Transform as NodeTransform;
use raylit_systems::glam::{DMat4, Quat, Vec3};
use raylit_systems::Transform;

/// The node's TRS and, when the transform could only be approximated, why. A matrix is decomposed in
/// f64; a negative determinant becomes a negative x scale. Shear or a projective row cannot be
/// expressed as TRS: the decomposition is kept (best effort) and a warning returned. Non-finite or
/// degenerate input gives the identity.
pub(crate) fn node_transform(transform: NodeTransform) -> (Transform, Option<String>) {
    match transform {
        NodeTransform::Decomposed { translation, rotation, scale } => {
            let translation = Vec3::from(translation);
            let scale = Vec3::from(scale);
            let rotation = Quat::from_array(rotation);
            if !(translation.is_finite() && scale.is_finite() && rotation.is_finite()) {
                return (Transform::IDENTITY, Some("non-finite TRS replaced by the identity".into()));
            }
            let length = rotation.length();
            if length < 1e-6 {
                return (
                    Transform { translation, rotation: Quat::IDENTITY, scale },
                    Some("zero rotation quaternion replaced by the identity".into()),
                );
            }
            let warning = ((length - 1.0).abs() > 1e-3).then(|| "rotation quaternion was not unit; normalised".into());
            (Transform { translation, rotation: rotation / length, scale }, warning)
        }
        NodeTransform::Matrix { matrix } => decompose(&matrix),
    }
}

fn decompose(columns: &[[f32; 4]; 4]) -> (Transform, Option<String>) {
    let m = DMat4::from_cols_array_2d(&columns.map(|c| c.map(f64::from)));
    if !m.is_finite() {
        return (Transform::IDENTITY, Some("non-finite matrix replaced by the identity".into()));
    }
    let mut warnings = Vec::new();
    if m.row(3).distance(raylit_systems::glam::DVec4::W) > 1e-6 {
        warnings.push("projective matrix row ignored");
    }
    if m.determinant().abs() < 1e-30 {
        warnings.push("singular matrix");
    }
    let (scale, rotation, translation) = m.to_scale_rotation_translation();
    let rotation =
        if rotation.is_finite() && rotation.length() > 1e-6 { rotation.normalize() } else { Default::default() };
    let rebuilt = DMat4::from_scale_rotation_translation(scale, rotation, translation);
    let size = m.x_axis.length().max(m.y_axis.length()).max(m.z_axis.length()).max(1.0);
    let error = (0..3).map(|c| (rebuilt.col(c) - m.col(c)).length()).fold(0.0, f64::max);
    if error > 1e-4 * size {
        warnings.push("matrix has shear; decomposed into TRS approximately");
    }
    let transform =
        Transform { translation: translation.as_vec3(), rotation: rotation.as_quat(), scale: scale.as_vec3() };
    (transform, (!warnings.is_empty()).then(|| warnings.join(", ")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use raylit_systems::glam::Mat4;

    #[test]
    fn matrix_round_trips_through_trs() {
        let rotation = Quat::from_euler(raylit_systems::glam::EulerRot::XYZ, 0.3, -1.1, 2.0);
        let m = Mat4::from_scale_rotation_translation(Vec3::new(2.0, 3.0, 0.5), rotation, Vec3::new(1.0, -2.0, 3.0));
        let (t, warning) = node_transform(NodeTransform::Matrix { matrix: m.to_cols_array_2d() });
        assert!(warning.is_none(), "{warning:?}");
        let back = t.parent_from_local();
        let m64 = m.as_dmat4();
        for c in 0..3 {
            assert!((back.matrix3.col(c) - m64.col(c).truncate()).length() < 1e-5);
        }
        assert!((back.translation - m64.w_axis.truncate()).length() < 1e-6);
    }

    #[test]
    fn mirror_matrix_gives_negative_scale() {
        let m = Mat4::from_scale(Vec3::new(1.0, -1.0, 1.0));
        let (t, warning) = node_transform(NodeTransform::Matrix { matrix: m.to_cols_array_2d() });
        assert!(warning.is_none());
        assert!(t.scale.x * t.scale.y * t.scale.z < 0.0);
    }

    #[test]
    fn shear_warns() {
        let mut m = Mat4::IDENTITY.to_cols_array_2d();
        m[1][0] = 0.5; // y axis leans along x
        let (_, warning) = node_transform(NodeTransform::Matrix { matrix: m });
        assert!(warning.is_some_and(|w| w.contains("shear")));
    }
}
