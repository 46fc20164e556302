//! What a material gives at a surface point: the Phong reflectances (from the Phong form, or per
//! texel through the metallic-roughness mapping, with ambient occlusion) and the shading normal
//! (with the normal map).

use glam::{Vec3, Vec4Swizzles};

use crate::scene::components::{Filter, Material, TextureBinding};
use crate::shade::metallic_roughness::phong_terms;
use crate::shade::surface::SurfacePoint;

/// The reflectances of a material at a surface point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reflectances {
    pub diffuse: Vec3,
    pub specular: Vec3,
    pub shininess: f32,
    pub ambient: Vec3,
    pub emitted: Vec3,
}

/// Evaluates `material`'s textures and vertex colour at `s`.
#[inline]
pub fn reflectances(material: &Material, s: &SurfacePoint) -> Reflectances {
    reflectances_filtered(material, s, None)
}

/// [`reflectances`] with every texture read at full resolution with `filter` when given (instead of
/// its binding's sampler over the mip levels of `s.uv_footprint`).
#[inline]
pub fn reflectances_filtered(material: &Material, s: &SurfacePoint, filter: Option<Filter>) -> Reflectances {
    let sample = |b: &TextureBinding| b.sample_footprint(s.uv, s.uv_footprint, filter);
    let mut t = Vec3::ONE;
    if let Some(tex) = &material.base_color_texture {
        t *= sample(tex).xyz();
    }
    if material.use_vertex_colors {
        t *= s.color.xyz();
    }
    let mut emitted = material.emissive;
    if let Some(tex) = &material.emissive_texture {
        if emitted != Vec3::ZERO {
            emitted *= sample(tex).xyz();
        }
    }
    if material.unlit {
        return Reflectances { diffuse: Vec3::ZERO, specular: Vec3::ZERO, shininess: 0.0, ambient: Vec3::ZERO, emitted: material.diffuse * t + emitted };
    }
    let mut r = match &material.metallic_roughness {
        None => Reflectances {
            diffuse: material.diffuse * t,
            specular: material.specular + material.specular_tinted * t,
            shininess: material.shininess,
            ambient: material.ambient * t,
            emitted,
        },
        Some(mr) => {
            let (mut metallic, mut roughness) = (mr.metallic, mr.roughness);
            if let Some(tex) = &mr.texture {
                let texel = sample(tex);
                roughness *= texel.y;
                metallic *= texel.z;
            }
            let p = phong_terms(mr.base_color * t, metallic, roughness, mr.dielectric_f0);
            Reflectances { diffuse: p.diffuse, specular: p.specular, shininess: p.shininess, ambient: p.ambient, emitted }
        }
    };
    if let Some(occlusion) = &material.occlusion_texture {
        let o = sample(&occlusion.binding).x;
        r.ambient *= 1.0 + occlusion.strength * (o - 1.0);
    }
    r
}

/// The shading normal at `s`: `s.ns`, or, with a normal map and a tangent at the point, the map's
/// tangent-space normal `(x·scale, y·scale, z)` taken through the frame `(T, B, N)` with
/// `T` = the tangent made orthogonal to `N = s.ns`, `B = w·(N × T)` (glTF's convention). A mapped
/// normal that points below the geometric surface (`n·ng ≤ 0`) or is degenerate falls back to `s.ns`.
#[inline]
pub fn shading_normal(material: &Material, s: &SurfacePoint, filter: Option<Filter>) -> Vec3 {
    let Some(map) = &material.normal_texture else { return s.ns };
    let n = s.ns;
    let t = s.tangent.xyz();
    let t = (t - n * n.dot(t)).normalize_or_zero();
    if t == Vec3::ZERO {
        return s.ns;
    }
    let b = s.tangent.w * n.cross(t);
    let texel = map.binding.sample_footprint(s.uv, s.uv_footprint, filter).xyz() * 2.0 - Vec3::ONE;
    let mapped = (t * (texel.x * map.scale) + b * (texel.y * map.scale) + n * texel.z).normalize_or_zero();
    if mapped.dot(s.ng) > 0.0 && mapped.is_finite() {
        mapped
    } else {
        s.ns
    }
}

/// The coverage (alpha) of `material` at `s`: the alpha factor × the base-colour texture's alpha ×
/// the vertex colour's alpha (when the material uses vertex colours). Read at full resolution with
/// the binding's magnification filter (or `filter`), whatever the footprint: a mask's cut-outs keep
/// their shape with distance instead of eroding as its alpha averages away in coarse mip levels.
#[inline]
pub fn coverage(material: &Material, s: &SurfacePoint, filter: Option<Filter>) -> f32 {
    let mut a = material.alpha;
    if let Some(tex) = &material.base_color_texture {
        a *= tex.sample_filtered(s.uv, filter.unwrap_or(tex.mag_filter)).w;
    }
    if material.use_vertex_colors {
        a *= s.color.w;
    }
    a
}
