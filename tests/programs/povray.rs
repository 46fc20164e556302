//! raylit against POV-Ray 3.7 on scenes both can describe exactly: point lights without falloff, hard
//! shadows, flat-shaded triangle meshes, Phong with the half-vector specular (`specular s roughness
//! 1/ns`), ambient `finish { ambient 1 }` × `global_settings { ambient_light l_a }`.
//! Each scene is written as a raylit World and as a `.pov` file (world-space `mesh2`es, the camera
//! with `right -x*aspect` because POV-Ray is left-handed), rendered by both with 16-bit linear PNG
//! output (`File_Gamma=1.0`, `assumed_gamma 1.0`, no antialiasing: one ray per pixel centre), and
//! compared on pixels whose 3×3 neighbourhood sees one instance and one shadow state (away from
//! silhouettes and shadow edges, where the two tracers may legitimately pick different sides).
//!
//! Skipped, with a printed reason, when `povray` is not on the PATH (`apt-get install povray`), except
//! where `CI=true`: there a missing POV-Ray fails the test.
//! Pass criterion: max |difference| ≤ 1/65535 on compared pixels (one 16-bit step: half a step is
//! POV-Ray's output quantisation, the other half covers raylit's f32 rounding, ~1e-6), and ≥ 50 % of
//! pixels compared.

use std::fmt::Write as _;
use std::process::Command;
use std::sync::Arc;

use crate::common::*;
use raylit_systems::glam::{DVec3, Vec3};
use raylit_systems::*;

fn povray_available() -> bool {
    Command::new("povray").arg("--version").output().is_ok()
}

fn flat(mut m: MeshData) -> MeshData {
    m.normals.clear();
    m
}

fn material(c: Vec3, d: f32, s: f32, ns: f32) -> Material {
    Material { diffuse: c * d, specular: Vec3::splat(s), specular_tinted: Vec3::ZERO, shininess: ns, ambient: c, emissive: Vec3::ZERO, base_color_texture: None, emissive_texture: None, use_vertex_colors: false, ..Material::default() }
}

/// (pigment, diffuse, specular, ns) per mesh entity, kept beside the World for the POV-Ray writer.
struct PovScene {
    s: SuiteScene,
    finishes: Vec<(hecs::Entity, Vec3, f32, f32, f32)>,
}

use raylit_systems::hecs;

impl PovScene {
    fn new(name: &'static str) -> Self {
        let mut s = SuiteScene::new_empty(name);
        s.settings.width = 160;
        s.settings.height = 120;
        // POV-Ray starts shadow rays at the flat triangle's hit point. The meshes here are flat-shaded
        // (no vertex normals), where the shadow-terminator fix lifts nothing anyway; it is off so that
        // the comparison stays exact whatever the meshes carry.
        s.settings.shadow_terminator = false;
        Self { s, finishes: Vec::new() }
    }
    fn add(&mut self, t: Transform, mesh: MeshData, c: Vec3, d: f32, spec: f32, ns: f32) {
        let e = self.s.add(t, Arc::new(flat(mesh)), material(c, d, spec, ns));
        self.finishes.push((e, c, d, spec, ns));
    }

    fn pov_source(&self) -> String {
        let w = &self.s.world;
        let mut out = String::from("#version 3.7;\n");
        let ambient: Vec3 = w.query::<&AmbientLight>().iter().map(|a| a.0).sum();
        writeln!(out, "global_settings {{ assumed_gamma 1.0 ambient_light rgb <{},{},{}> max_trace_level 1 }}", ambient.x, ambient.y, ambient.z).unwrap();
        writeln!(out, "background {{ rgb 0 }}").unwrap();
        let cam = w.get::<&WorldTransform>(self.s.camera).unwrap().0;
        let Projection::Perspective { yfov, .. } = w.get::<&Camera>(self.s.camera).unwrap().projection else { unreachable!() };
        let (wd, ht) = (self.s.settings.width as f64, self.s.settings.height as f64);
        let aspect = wd / ht;
        let hfov = 2.0 * ((yfov as f64 * 0.5).tan() * aspect).atan();
        let eye = cam.translation;
        let target = eye - cam.matrix3.z_axis;
        writeln!(
            out,
            "camera {{ perspective location <{:.17},{:.17},{:.17}> right -x*{aspect:.17} up y angle {:.17} look_at <{:.17},{:.17},{:.17}> }}",
            eye.x, eye.y, eye.z, hfov.to_degrees(), target.x, target.y, target.z
        )
        .unwrap();
        for (l, t) in w.query::<(&PointLight, &WorldTransform)>().iter() {
            let p = t.translation();
            let c = l.color * l.intensity;
            writeln!(out, "light_source {{ <{:.17},{:.17},{:.17}> color rgb <{},{},{}> }}", p.x, p.y, p.z, c.x, c.y, c.z).unwrap();
        }
        for &(e, c, d, spec, ns) in &self.finishes {
            let mesh = w.get::<&Mesh>(e).unwrap().0.clone();
            let m = w.get::<&WorldTransform>(e).unwrap().0;
            writeln!(out, "mesh2 {{\n vertex_vectors {{ {},", mesh.positions.len()).unwrap();
            let vs: Vec<String> = mesh.positions.iter().map(|p| {
                let q: DVec3 = m.transform_point3(p.as_dvec3());
                format!("<{:.17},{:.17},{:.17}>", q.x, q.y, q.z)
            }).collect();
            writeln!(out, "  {}\n }}\n face_indices {{ {},", vs.join(","), mesh.triangle_count()).unwrap();
            let fs: Vec<String> = mesh.indices.chunks(3).map(|t| format!("<{},{},{}>", t[0], t[1], t[2])).collect();
            let roughness = if ns > 0.0 { 1.0 / ns } else { 1.0 };
            writeln!(
                out,
                "  {}\n }}\n texture {{ pigment {{ rgb <{},{},{}> }} finish {{ ambient 1 emission 0 diffuse {d} specular {spec} roughness {roughness:.17} }} }}\n}}",
                fs.join(","), c.x, c.y, c.z
            )
            .unwrap();
        }
        out
    }
}

fn scenes() -> Vec<PovScene> {
    let grey = Vec3::new(0.7, 0.68, 0.65);
    let mut a = PovScene::new("plane_and_box");
    a.add(Transform::IDENTITY, plane(4.0, 8, false), grey, 0.8, 0.0, 1.0);
    a.add(Transform { translation: Vec3::new(0.0, 0.6, 0.0), rotation: raylit_systems::glam::Quat::from_rotation_y(0.5), scale: Vec3::splat(0.6) }, grid_cube(2), Vec3::new(0.3, 0.7, 0.4), 0.7, 0.3, 10.0);
    a.s.add_light(Vec3::new(3.0, 4.0, 2.0), PointLight { color: Vec3::ONE, intensity: 0.6, range: None });
    a.s.add_light(Vec3::new(-2.5, 2.0, 3.0), PointLight { color: Vec3::new(0.4, 0.5, 0.9), intensity: 0.5, range: None });
    a.s.ambient(Vec3::splat(0.1));
    a.s.look_at(Vec3::new(-3.0, 3.0, 4.5), Vec3::new(0.0, 0.4, 0.0));

    let mut b = PovScene::new("sphere_on_plane");
    b.add(Transform::IDENTITY, plane(4.0, 8, false), grey, 0.8, 0.0, 1.0);
    b.add(Transform::from_translation(Vec3::new(0.0, 1.0, 0.0)), icosphere(2, 0.0), Vec3::new(0.8, 0.3, 0.2), 0.7, 0.4, 20.0);
    b.s.add_light(Vec3::new(2.5, 4.0, 2.0), PointLight { color: Vec3::ONE, intensity: 0.7, range: None });
    b.s.ambient(Vec3::splat(0.08));
    b.s.look_at(Vec3::new(1.3, 2.2, 5.3), Vec3::new(0.0, 0.8, 0.0));

    let mut c = PovScene::new("wall_and_floor");
    let mut wall = plane(2.0, 4, false);
    for p in &mut wall.positions {
        *p = Vec3::new(0.0, p.x + 2.0, p.z);
    }
    c.add(Transform::from_translation(Vec3::new(2.0, 0.0, 0.0)), plane(2.0, 4, false), grey, 0.8, 0.2, 5.0);
    c.add(Transform::IDENTITY, wall, Vec3::new(0.5, 0.55, 0.8), 0.8, 0.0, 1.0);
    c.s.add_light(Vec3::new(3.0, 1.5, 1.5), PointLight { color: Vec3::new(1.0, 0.8, 0.6), intensity: 0.5, range: None });
    c.s.add_light(Vec3::new(1.0, 3.5, -1.5), PointLight { color: Vec3::ONE, intensity: 0.3, range: None });
    c.s.ambient(Vec3::splat(0.05));
    c.s.look_at(Vec3::new(5.0, 2.5, 3.5), Vec3::new(0.5, 0.8, 0.0));
    vec![a, b, c]
}

#[test]
fn raylit_agrees_with_povray() {
    if !povray_available() {
        // CI installs POV-Ray (.ci/run): there the comparison must run, never pass by skipping.
        assert!(std::env::var("CI").as_deref() != Ok("true"), "povray is not installed, and CI=true needs the POV-Ray comparison (apt-get install povray)");
        println!("povray: SKIPPED — `povray` is not installed (apt-get install povray)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("raylit-povray-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    println!("povray: raylit vs POV-Ray 3.7, linear 16-bit (criterion: max ≤ 1/65535 on ≥ 50 % of pixels)");
    let mut failures = Vec::new();
    for mut p in scenes() {
        let (w, h) = (p.s.settings.width, p.s.settings.height);
        let out = p.s.render();
        let pov = dir.join(format!("{}.pov", p.s.name));
        let png = dir.join(format!("{}.png", p.s.name));
        std::fs::write(&pov, p.pov_source()).unwrap();
        let status = Command::new("povray")
            .args([format!("+I{}", pov.display()), format!("+O{}", png.display()), format!("+W{w}"), format!("+H{h}"), "+FN16".into(), "-A".into(), "-D".into(), "-V".into(), "File_Gamma=1.0".into(), "+WT1".into()])
            .output()
            .unwrap();
        assert!(status.status.success(), "povray failed: {}", String::from_utf8_lossy(&status.stderr));
        let img = image::open(&png).unwrap().to_rgb16();
        let (ww, hh) = (w as i64, h as i64);
        let inst = |x: i64, y: i64| out.first_hits[(y * ww + x) as usize].instance;
        let mask = |x: i64, y: i64| out.shadow_mask[(y * ww + x) as usize];
        let (mut n, mut sq, mut max) = (0usize, 0.0f64, 0.0f64);
        for y in 1..hh - 1 {
            for x in 1..ww - 1 {
                let uniform = (-1..=1).all(|dy| (-1..=1).all(|dx| inst(x + dx, y + dy) == inst(x, y) && mask(x + dx, y + dy) == mask(x, y)));
                if !uniform {
                    continue;
                }
                let ours = out.film.get(x as u32, y as u32);
                let theirs = img.get_pixel(x as u32, y as u32);
                for c in 0..3 {
                    let d = ours[c].clamp(0.0, 1.0) as f64 - theirs[c] as f64 / 65535.0;
                    sq += d * d;
                    max = max.max(d.abs());
                }
                n += 1;
            }
        }
        let rms = (sq / (3 * n.max(1)) as f64).sqrt();
        let share = n as f64 / (w * h) as f64;
        println!("  {:<16} compared {:>5.1} %  max {max:.3e} ({:.2} steps)  RMS {rms:.3e} ({:.3} steps)", p.s.name, 100.0 * share, max * 65535.0, rms * 65535.0);
        if max > 1.0 / 65535.0 || share < 0.5 {
            failures.push(format!("{}: max {max:e}, compared {:.1} %", p.s.name, 100.0 * share));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
