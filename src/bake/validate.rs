//! Checks that a mesh's lightmap UV set (`TEXCOORD_1`) can hold a lightmap: present, inside [0, 1],
//! and without overlapping triangles (two triangles sharing texels would share their light).

use glam::DVec2;
use raylit_systems::MeshData;

/// One thing wrong with a lightmap UV set.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum UvProblem {
    /// The mesh has no `TEXCOORD_1`.
    Missing,
    /// Vertices used by triangles with a UV outside [0, 1] (or not finite).
    OutOfRange { vertices: usize },
    /// Pairs of triangles whose UV interiors overlap (counted up to [`MAX_OVERLAPS_COUNTED`]), and the
    /// first pair found.
    Overlapping { pairs: usize, first: (u32, u32) },
    /// Triangles with zero UV area but non-zero 3D area: they get no texels (not fatal).
    ZeroArea { triangles: usize },
}

/// Overlap counting stops here (the set is invalid long before).
pub const MAX_OVERLAPS_COUNTED: usize = 1000;

impl UvProblem {
    /// Whether the UV set cannot be used for a lightmap at all.
    pub fn is_fatal(&self) -> bool {
        !matches!(self, UvProblem::ZeroArea { .. })
    }
}

impl std::fmt::Display for UvProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            UvProblem::Missing => write!(f, "no lightmap UVs (TEXCOORD_1)"),
            UvProblem::OutOfRange { vertices } => write!(f, "{vertices} lightmap UVs outside [0, 1]"),
            UvProblem::Overlapping { pairs, first } => {
                let more = if *pairs >= MAX_OVERLAPS_COUNTED { "at least " } else { "" };
                write!(f, "{more}{pairs} overlapping lightmap UV triangle pairs (first: triangles {} and {})", first.0, first.1)
            }
            UvProblem::ZeroArea { triangles } => write!(f, "{triangles} triangles with zero lightmap UV area"),
        }
    }
}

/// What is wrong with one mesh's lightmap UVs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct UvReport {
    pub name: String,
    pub problems: Vec<UvProblem>,
}

impl UvReport {
    pub fn is_fatal(&self) -> bool {
        self.problems.iter().any(UvProblem::is_fatal)
    }
}

impl std::fmt::Display for UvReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let list: Vec<String> = self.problems.iter().map(|p| p.to_string()).collect();
        write!(f, "mesh '{}': {}", self.name, list.join(", "))
    }
}

/// Validates `mesh.uv1` (`name` is used in the report). The mesh must already satisfy
/// [`MeshData::validate`].
pub fn validate_lightmap_uvs(mesh: &MeshData, name: &str) -> UvReport {
    let mut problems = Vec::new();
    if mesh.uv1.is_empty() || mesh.uv1.len() != mesh.positions.len() {
        problems.push(UvProblem::Missing);
        return UvReport { name: name.to_string(), problems };
    }
    let mut outside = vec![false; mesh.uv1.len()];
    let mut zero_area = 0;
    let mut tris: Vec<(u32, [DVec2; 3])> = Vec::with_capacity(mesh.triangle_count());
    for t in 0..mesh.triangle_count() {
        let idx = mesh.triangle(t);
        let uv = idx.map(|i| mesh.uv1[i as usize].as_dvec2());
        let mut ok = true;
        for (k, &i) in idx.iter().enumerate() {
            let p = uv[k];
            if !(p.x >= 0.0 && p.x <= 1.0 && p.y >= 0.0 && p.y <= 1.0) {
                outside[i as usize] = true;
                ok = false;
            }
        }
        if !ok {
            continue;
        }
        let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]);
        if area == 0.0 {
            let [a, b, c] = idx.map(|i| mesh.positions[i as usize]);
            if (b - a).cross(c - a).length_squared() > 0.0 {
                zero_area += 1;
            }
            continue;
        }
        tris.push((t as u32, uv));
    }
    let out_of_range = outside.iter().filter(|&&o| o).count();
    if out_of_range > 0 {
        problems.push(UvProblem::OutOfRange { vertices: out_of_range });
    }
    if let Some((pairs, first)) = overlaps(&tris) {
        problems.push(UvProblem::Overlapping { pairs, first });
    }
    if zero_area > 0 {
        problems.push(UvProblem::ZeroArea { triangles: zero_area });
    }
    UvReport { name: name.to_string(), problems }
}

/// Counts overlapping pairs with a uniform grid over [0, 1]²: each pair is tested once, in the cell that
/// holds the lower corner of the intersection of the two bounding boxes.
fn overlaps(tris: &[(u32, [DVec2; 3])]) -> Option<(usize, (u32, u32))> {
    if tris.len() < 2 {
        return None;
    }
    let g = ((tris.len() as f64).sqrt().ceil() as usize).clamp(1, 1024);
    let cell = |x: f64| ((x * g as f64) as usize).min(g - 1);
    let bounds: Vec<(DVec2, DVec2)> = tris.iter().map(|(_, p)| (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]))).collect();
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); g * g];
    for (i, (lo, hi)) in bounds.iter().enumerate() {
        for cy in cell(lo.y)..=cell(hi.y) {
            for cx in cell(lo.x)..=cell(hi.x) {
                cells[cy * g + cx].push(i as u32);
            }
        }
    }
    let mut count = 0;
    let mut first = None;
    for (c, list) in cells.iter().enumerate() {
        let (cx, cy) = (c % g, c / g);
        for (a, &i) in list.iter().enumerate() {
            for &j in &list[a + 1..] {
                let (bi, bj) = (bounds[i as usize], bounds[j as usize]);
                let lo = bi.0.max(bj.0);
                let hi = bi.1.min(bj.1);
                if lo.x >= hi.x || lo.y >= hi.y || cell(lo.x) != cx || cell(lo.y) != cy {
                    continue;
                }
                let (ti, tj) = (&tris[i as usize], &tris[j as usize]);
                if triangles_overlap(&ti.1, &tj.1) {
                    count += 1;
                    let pair = (ti.0.min(tj.0), ti.0.max(tj.0));
                    first = Some(first.map_or(pair, |f: (u32, u32)| f.min(pair)));
                    if count >= super::validate::MAX_OVERLAPS_COUNTED {
                        return first.map(|f| (count, f));
                    }
                }
            }
        }
    }
    first.map(|f| (count, f))
}

/// Whether two triangles' interiors overlap by more than a rounding tolerance (separating-axis test
/// over the six edge normals; triangles that only share an edge or a vertex do not overlap).
pub(crate) fn triangles_overlap(a: &[DVec2; 3], b: &[DVec2; 3]) -> bool {
    let scale = a.iter().chain(b.iter()).fold(0.0f64, |m, p| m.max(p.abs().max_element())).max(1e-30);
    for tri in [a, b] {
        for k in 0..3 {
            let e = tri[(k + 1) % 3] - tri[k];
            let axis = e.perp();
            let len = axis.length();
            if len == 0.0 {
                continue;
            }
            let project = |t: &[DVec2; 3]| {
                let d = t.map(|p| p.dot(axis));
                (d[0].min(d[1]).min(d[2]), d[0].max(d[1]).max(d[2]))
            };
            let (amin, amax) = project(a);
            let (bmin, bmax) = project(b);
            let overlap = amax.min(bmax) - amin.max(bmin);
            if overlap <= 1e-9 * scale * len {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3};

    fn quad(uv: [Vec2; 4]) -> MeshData {
        MeshData {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 0.0, 1.0), Vec3::Z],
            uv1: uv.to_vec(),
            indices: vec![0, 2, 1, 0, 3, 2],
            ..Default::default()
        }
    }

    #[test]
    fn a_proper_quad_has_no_problem_and_shared_edges_are_not_overlaps() {
        let m = quad([Vec2::ZERO, Vec2::X, Vec2::ONE, Vec2::Y]);
        assert!(validate_lightmap_uvs(&m, "q").problems.is_empty());
    }

    #[test]
    fn folded_uvs_overlap() {
        // Vertex 3 mapped onto the other side of the diagonal: both triangles cover the same half.
        let m = quad([Vec2::ZERO, Vec2::X, Vec2::ONE, Vec2::new(0.9, 0.1)]);
        let r = validate_lightmap_uvs(&m, "q");
        assert_eq!(r.problems, vec![UvProblem::Overlapping { pairs: 1, first: (0, 1) }]);
        assert!(r.is_fatal());
    }

    #[test]
    fn out_of_range_and_missing() {
        let m = quad([Vec2::ZERO, Vec2::new(1.5, 0.0), Vec2::ONE, Vec2::Y]);
        assert_eq!(validate_lightmap_uvs(&m, "q").problems, vec![UvProblem::OutOfRange { vertices: 1 }]);
        let mut m = quad([Vec2::ZERO; 4]);
        m.uv1.clear();
        assert_eq!(validate_lightmap_uvs(&m, "q").problems, vec![UvProblem::Missing]);
    }
}
