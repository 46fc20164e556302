//! The text of `raylit info SCENE`: what an import found.

use std::fmt::Write;

use crate::import::files::printable;
use crate::import::LoadedScene;

/// A human-readable summary of an imported scene: geometry, materials, textures, lights, cameras,
/// animations, bounds, features and warnings. Names from the file are printed with control
/// characters escaped, so that a file cannot send escape sequences to the terminal.
pub fn describe(scene: &LoadedScene, path_name: &str) -> String {
    let r = &scene.report;
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = writeln!(out, "{path_name}");
    let _ = writeln!(
        out,
        "  meshes:      {} ({} instances, {} primitives{})",
        r.meshes,
        r.mesh_instances,
        r.primitives,
        if r.skipped_primitives > 0 { format!(", {} skipped", r.skipped_primitives) } else { String::new() }
    );
    let _ = writeln!(
        out,
        "  triangles:   {} distinct, {} in the scene ({} dropped as degenerate)",
        r.triangles, r.scene_triangles, r.dropped_triangles
    );
    if r.welded_vertices > 0 {
        let _ = writeln!(out, "  vertices:    {} stored twice or more, merged", r.welded_vertices);
    }
    let _ = writeln!(out, "  materials:   {}", r.materials);
    let _ = writeln!(out, "  textures:    {}", r.textures);
    let l = &r.lights;
    let _ = writeln!(out, "  lights:      {} point, {} spot, {} directional", l.point, l.spot, l.directional);
    if r.default_light_added {
        let _ = writeln!(out, "               no lights in file: default light added");
    }
    let _ = writeln!(out, "  cameras:     {}", r.cameras.len());
    for c in &r.cameras {
        let name = if c.name.is_empty() { "(unnamed)".to_string() } else { printable(&c.name) };
        let _ = writeln!(out, "    camera {} '{}' {} (node {})", c.camera, name, c.kind, c.node);
    }
    let _ = writeln!(out, "  animations:  {}", r.animations.len());
    for (i, a) in r.animations.iter().enumerate() {
        let _ = writeln!(out, "    {i}: '{}' {:.3} s", printable(&a.name), a.duration);
    }
    match r.bounds {
        Some((lo, hi)) => {
            let _ = writeln!(
                out,
                "  bounds:      min ({:.4}, {:.4}, {:.4}) max ({:.4}, {:.4}, {:.4})",
                lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
            );
        }
        None => {
            let _ = writeln!(out, "  bounds:      (no geometry)");
        }
    }
    let features: Vec<&str> = r.features.iter().map(String::as_str).collect();
    let _ = writeln!(out, "  features:    {}", if features.is_empty() { "-".to_string() } else { features.join(", ") });
    if !r.extensions_used.is_empty() {
        let not_implemented = if r.unimplemented_extensions.is_empty() {
            String::new()
        } else {
            format!(" (not implemented: {})", r.unimplemented_extensions.join(", "))
        };
        let _ = writeln!(out, "  extensions used: {}{not_implemented}", r.extensions_used.join(", "));
    }
    if r.animation_pointer_channels > 0 {
        let _ = writeln!(
            out,
            "               {} KHR_animation_pointer channel(s) not imported: `render` refuses the file",
            r.animation_pointer_channels
        );
    }
    let _ = writeln!(out, "  warnings:    {}", r.warnings.len());
    for w in &r.warnings {
        let _ = writeln!(out, "    {}", printable(&w.to_string()));
    }
    out
}
