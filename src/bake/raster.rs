//! UV-space rasterisation: which lightmap triangle (and where on it) each texel sub-sample falls on,
//! with conservative coverage for texels that a triangle crosses but no sub-sample lands in.
//!
//! Coordinates are in texels: `q = uv · N`, texel `(x, y)` is the square `[x, x+1] × [y, y+1]`.
//! Triangles are binned into the tiles their bounding boxes touch, in triangle order, and every query
//! walks a bin in that order: a point on an edge shared by two triangles belongs to the one with the
//! lower index, whichever tile or thread asks.

use glam::DVec2;
use raylit_systems::MeshData;

/// A lightmap triangle in texel coordinates.
#[derive(Clone, Copy, Debug)]
pub(crate) struct UvTriangle {
    /// Triangle index in the mesh.
    pub index: u32,
    pub p: [DVec2; 3],
    /// Twice the signed area.
    pub area2: f64,
}

/// Where a sample lands: mesh triangle and barycentrics `(u, v)` (weights of vertices 1 and 2, as
/// `surface_point` takes them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Landing {
    pub triangle: u32,
    pub u: f32,
    pub v: f32,
}

pub(crate) struct UvRaster {
    pub width: u32,
    pub height: u32,
    pub tile: u32,
    pub tiles_x: u32,
    pub triangles: Vec<UvTriangle>,
    /// Per tile (row-major), indices into `triangles`, ascending.
    pub bins: Vec<Vec<u32>>,
}

/// The lightmap triangles of `mesh` in texel coordinates of an `size × size` map (`uv1 · size`). The
/// UVs must have passed validation (present, finite).
pub(crate) fn uv1_corners(mesh: &MeshData, size: u32) -> Vec<[DVec2; 3]> {
    let n = size as f64;
    (0..mesh.triangle_count()).map(|t| mesh.triangle(t).map(|i| mesh.uv1[i as usize].as_dvec2() * n)).collect()
}

impl UvRaster {
    /// Bins the mesh's non-degenerate lightmap triangles for an `size × size` map cut into `tile`-texel
    /// tiles. The UVs must have passed validation (present, finite).
    #[cfg(test)]
    pub fn new(mesh: &MeshData, size: u32, tile: u32) -> Self {
        Self::from_corners(&uv1_corners(mesh, size), size, size, tile)
    }

    /// Bins triangles given in texel coordinates (`corners[t]` for mesh triangle `t`) for a
    /// `width × height` map cut into `tile`-texel tiles; zero-area and non-finite triangles get no texels.
    pub fn from_corners(corners: &[[DVec2; 3]], width: u32, height: u32, tile: u32) -> Self {
        let tiles_x = width.div_ceil(tile);
        let tiles_y = height.div_ceil(tile);
        let mut triangles = Vec::new();
        let mut bins = vec![Vec::new(); (tiles_x * tiles_y) as usize];
        for (t, &p) in corners.iter().enumerate() {
            let area2 = (p[1] - p[0]).perp_dot(p[2] - p[0]);
            if area2 == 0.0 || !area2.is_finite() {
                continue;
            }
            let id = triangles.len() as u32;
            triangles.push(UvTriangle { index: t as u32, p, area2 });
            let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
            let texel = |v: f64, size: u32| (v.floor().max(0.0) as u32).min(size - 1);
            let (tx0, ty0) = (texel(lo.x, width) / tile, texel(lo.y, height) / tile);
            let (tx1, ty1) = (texel(hi.x, width) / tile, texel(hi.y, height) / tile);
            for ty in ty0..=ty1 {
                for tx in tx0..=tx1 {
                    bins[(ty * tiles_x + tx) as usize].push(id);
                }
            }
        }
        Self { width, height, tile, tiles_x, triangles, bins }
    }

    /// Texels `x0..x1 × y0..y1` of tile `t`.
    pub fn tile_rect(&self, t: usize) -> (u32, u32, u32, u32) {
        let (tx, ty) = (t as u32 % self.tiles_x, t as u32 / self.tiles_x);
        let (x0, y0) = (tx * self.tile, ty * self.tile);
        (x0, y0, (x0 + self.tile).min(self.width), (y0 + self.tile).min(self.height))
    }

    /// The first triangle of `bin` containing `q` (edges included).
    pub fn locate(&self, bin: &[u32], q: DVec2) -> Option<Landing> {
        bin.iter().find_map(|&i| {
            let t = &self.triangles[i as usize];
            let b = barycentrics(t, q);
            (b[0] >= 0.0 && b[1] >= 0.0 && b[2] >= 0.0).then(|| Landing { triangle: t.index, u: b[1] as f32, v: b[2] as f32 })
        })
    }

    /// Conservative coverage of texel `(x, y)`: among the triangles of `bin` whose interior overlaps
    /// the texel square, the point nearest the texel centre (clamped barycentrics) on the nearest one
    /// (ties: the lower triangle index).
    pub fn nearest_overlapping(&self, bin: &[u32], x: u32, y: u32) -> Option<Landing> {
        let centre = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
        let mut best: Option<(f64, Landing)> = None;
        for &i in bin {
            let t = &self.triangles[i as usize];
            if !overlaps_texel(t, x, y) {
                continue;
            }
            let (d2, b) = nearest_point(t, centre);
            if best.is_none_or(|(bd, _)| d2 < bd) {
                best = Some((d2, Landing { triangle: t.index, u: b[1] as f32, v: b[2] as f32 }));
            }
        }
        best.map(|(_, l)| l)
    }
}

/// Barycentric weights of `q` (signed; all ≥ 0 inside), from the three edge functions in f64.
fn barycentrics(t: &UvTriangle, q: DVec2) -> [f64; 3] {
    let [p0, p1, p2] = t.p;
    let w0 = (p2 - p1).perp_dot(q - p1);
    let w1 = (p0 - p2).perp_dot(q - p2);
    let w2 = (p1 - p0).perp_dot(q - p0);
    let inv = 1.0 / t.area2;
    [w0 * inv, w1 * inv, w2 * inv]
}

/// Whether the triangle's interior overlaps the open texel square (separating axes: the square's two
/// axes, then the triangle's three edge normals). Touching along an edge or at a corner is no overlap.
fn overlaps_texel(t: &UvTriangle, x: u32, y: u32) -> bool {
    let (lo, hi) = (t.p[0].min(t.p[1]).min(t.p[2]), t.p[0].max(t.p[1]).max(t.p[2]));
    let (x0, y0, x1, y1) = (x as f64, y as f64, x as f64 + 1.0, y as f64 + 1.0);
    if !(lo.x < x1 && hi.x > x0 && lo.y < y1 && hi.y > y0) {
        return false;
    }
    let sign = t.area2.signum();
    let corners = [DVec2::new(x0, y0), DVec2::new(x1, y0), DVec2::new(x0, y1), DVec2::new(x1, y1)];
    for k in 0..3 {
        let (a, b) = (t.p[k], t.p[(k + 1) % 3]);
        let inside = corners.iter().map(|&c| sign * (b - a).perp_dot(c - a)).fold(f64::NEG_INFINITY, f64::max);
        if inside <= 0.0 {
            return false;
        }
    }
    true
}

/// Squared distance from `q` to the triangle and the barycentrics of the nearest point.
fn nearest_point(t: &UvTriangle, q: DVec2) -> (f64, [f64; 3]) {
    let b = barycentrics(t, q);
    if b.iter().all(|&w| w >= 0.0) {
        return (0.0, b);
    }
    let mut best = (f64::INFINITY, [0.0; 3]);
    for k in 0..3 {
        let (a, c) = (t.p[k], t.p[(k + 1) % 3]);
        let e = c - a;
        let s = ((q - a).dot(e) / e.length_squared()).clamp(0.0, 1.0);
        let d2 = (a + e * s - q).length_squared();
        if d2 < best.0 {
            let mut w = [0.0; 3];
            w[k] = 1.0 - s;
            w[(k + 1) % 3] = s;
            best = (d2, w);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3};

    /// One triangle with corners at texel coordinates (1, 1), (3.5, 1), (1, 3.5) in a 4×4 map.
    fn raster() -> UvRaster {
        let mesh = MeshData {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Z],
            uv1: vec![Vec2::new(0.25, 0.25), Vec2::new(0.875, 0.25), Vec2::new(0.25, 0.875)],
            indices: vec![0, 1, 2],
            ..Default::default()
        };
        UvRaster::new(&mesh, 4, 4)
    }

    #[test]
    fn centres_inside_land_with_their_barycentrics() {
        let r = raster();
        let l = r.locate(&r.bins[0], DVec2::new(1.5, 1.5)).unwrap();
        assert_eq!(l.triangle, 0);
        assert!((l.u - 0.2).abs() < 1e-6 && (l.v - 0.2).abs() < 1e-6);
        assert!(r.locate(&r.bins[0], DVec2::new(3.5, 3.5)).is_none());
    }

    #[test]
    fn crossed_texels_are_covered_conservatively_and_touching_ones_are_not() {
        let r = raster();
        // Texel (2, 2): centre (2.5, 2.5) is outside (2.5 + 2.5 > 4.5), but the hypotenuse crosses it.
        assert!(r.locate(&r.bins[0], DVec2::new(2.5, 2.5)).is_none());
        let l = r.nearest_overlapping(&r.bins[0], 2, 2).unwrap();
        // Nearest point: the centre projected onto the hypotenuse x + y = 4.5 → (2.25, 2.25).
        assert!((l.u - 0.5).abs() < 1e-6 && (l.v - 0.5).abs() < 1e-6, "{l:?}");
        // Texel (0, 0) only touches the corner (1, 1).
        assert!(r.nearest_overlapping(&r.bins[0], 0, 0).is_none());
        // Texel (3, 3) is beyond the hypotenuse.
        assert!(r.nearest_overlapping(&r.bins[0], 3, 3).is_none());
    }
}
