//! Writing a bake to a folder: one linear f32 RGBA EXR per lightmap or atlas page (alpha = 1 on valid
//! texels), optional sRGB PNG previews, for an atlas a self-contained GLB that shows it, per-vertex
//! colours (a glTF copy with `_BAKED_LIGHT`, or raw f32 RGB files), light probes (`probes.json` +
//! `probes.bin`, [`super::write_probes`]), and `manifest.json`. Every file is written under a temporary name and renamed only once all of them
//! have been written ([`Staged`]); on any failure the temporary files (and files already renamed) are
//! removed, so a failed or cancelled bake leaves no new file behind.

use std::collections::HashSet;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use hecs::World;

use crate::output::atomic::Staged;
use crate::output::srgb;

use super::gltf_colors::vertex_colors_gltf;
use super::*;

/// What [`write_bake`] writes besides the EXRs and the manifest.
#[derive(Clone, Debug)]
pub struct WriteOptions {
    /// Also write `<name>.png`: `srgb(clamp(exposure · value, 0, 1))`, 8 bits.
    pub png_previews: bool,
    pub preview_exposure: f32,
    /// The glTF the world was imported from: vertex-baked entities are written into
    /// `<stem>.baked.gltf`, a copy of it with `_BAKED_LIGHT` (see [`write_vertex_colors_gltf`]). `None`:
    /// each vertex-baked entity gets `<name>.colors.bin` (little-endian f32 RGB per vertex).
    pub source_gltf: Option<PathBuf>,
    /// Files the bake must not replace: the scene's inputs ([`crate::import::ImportReport::files_read`]).
    /// A bake that would write one of them fails with [`BakeError::OverwritesInput`] and writes nothing.
    pub inputs: Vec<PathBuf>,
    /// Vertex bakes: also write the light as `COLOR_0` in the glTF copy (it is always `_BAKED_LIGHT`).
    pub vertex_color_0: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self { png_previews: true, preview_exposure: 1.0, source_gltf: None, inputs: Vec::new(), vertex_color_0: false }
    }
}

/// One baked entity in `manifest.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ManifestEntry {
    /// `hecs::Entity::to_bits` of the entity.
    pub entity: u64,
    pub name: String,
    pub node_name: Option<String>,
    pub mesh: String,
    /// `"lightmap"` or `"vertex"`.
    pub mode: &'static str,
    /// File name (relative to the manifest) holding the baked values.
    pub file: String,
    pub preview: Option<String>,
    /// Lightmap `[width, height]`.
    pub resolution: Option<[u32; 2]>,
    /// `"TEXCOORD_1"` for lightmaps.
    pub uv_set: Option<&'static str>,
    /// Atlas entries: the page (index into [`Manifest::pages`]), the instance's rectangle on it in page
    /// coordinates, and whether its lightmap UVs were generated (else: its `TEXCOORD_1`, repacked).
    pub page: Option<u32>,
    pub rect: Option<[[f32; 2]; 2]>,
    pub uvs_generated: Option<bool>,
    pub vertices: Option<usize>,
    /// Lightmap entries of a directional bake and of a bake with a shadow mask: the files of the
    /// entity's [`Lightmap::direction`] and [`Lightmap::shadow_mask`] (for atlas entries, the page's).
    pub direction_file: Option<String>,
    pub shadow_mask_file: Option<String>,
    pub stats: BakeStats,
}

/// Contents of `manifest.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Manifest {
    pub version: u32,
    pub kind: BakeKind,
    /// The bounce light in the values (absent: direct light only), and whether the lightmaps' bounce
    /// light was denoised.
    pub bounce: Option<ManifestBounce>,
    pub denoised: bool,
    /// EXR channel layout and the meaning of alpha.
    pub layout: &'static str,
    /// The colour space of the values, and what they measure, in which units (for `kind`).
    pub color_space: &'static str,
    pub units: &'static str,
    /// Directional bakes: how the direction files are read ([`DIRECTION_ENCODING`]).
    pub directional: Option<&'static str>,
    /// Bakes with a shadow mask: the light of each channel (R, G, B, A in order), and how the mask
    /// files are read.
    pub shadow_mask: Option<ManifestShadowMask>,
    pub entries: Vec<ManifestEntry>,
    /// Atlas pages, in page order (empty without an atlas).
    pub pages: Vec<ManifestPage>,
    /// The self-contained glTF copy of an atlas bake (see the module doc of `atlas_glb`).
    pub gltf: Option<String>,
    /// The light probes' files (absent without probes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub probes: Option<ManifestProbes>,
    pub warnings: Vec<String>,
    /// Totals (seconds: wall time of the bake).
    pub stats: BakeStats,
}

/// The bounce light of a bake in `manifest.json` (see [`super::BounceLight`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ManifestBounce {
    pub bounces: u32,
    pub samples: u32,
    /// Linear RGB, on the scale of the baked values.
    pub sky: [f32; 3],
    /// The environment map that replaced the sky colour, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub environment: Option<ManifestEnvironment>,
}

impl ManifestBounce {
    /// The manifest's record of bounce light `b` seeing `environment` (if any) instead of its sky.
    pub(crate) fn of(b: BounceLight, environment: Option<&Environment>) -> Self {
        let environment = environment.map(|e| ManifestEnvironment { name: e.name.clone(), resolution: [e.width, e.height] });
        Self { bounces: b.bounces, samples: b.samples, sky: b.sky.to_array(), environment }
    }
}

/// An environment map in `manifest.json`: its file name and size (equirectangular, see
/// [`super::Environment`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ManifestEnvironment {
    pub name: String,
    pub resolution: [u32; 2],
}

/// The shadow mask of a bake in `manifest.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ManifestShadowMask {
    pub lights: Vec<MaskLight>,
    pub layout: &'static str,
}

/// One atlas page in `manifest.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ManifestPage {
    pub file: String,
    pub preview: Option<String>,
    pub resolution: [u32; 2],
    /// The page's direction and shadow-mask layers, when the bake has them.
    pub direction_file: Option<String>,
    pub shadow_mask_file: Option<String>,
}

/// What [`bake_to_dir`] did.
#[derive(Clone, Debug)]
pub struct BakeSummary {
    pub manifest_path: PathBuf,
    /// Every file written (manifest last).
    pub files: Vec<PathBuf>,
    pub manifest: Manifest,
    pub output: BakeOutput,
}

/// Bakes `world` and writes the result into `dir` (created if missing): everything the `raylit bake`
/// command does after loading the scene. See [`bake_to_dir_with_progress`] for a cancellable version.
pub fn bake_to_dir(world: &World, settings: &BakeSettings, dir: &Path, options: &WriteOptions) -> Result<BakeSummary, BakeError> {
    bake_to_dir_with_progress(world, settings, dir, options, &mut |_| ControlFlow::Continue(()))
}

/// [`bake_to_dir`] with a progress callback (as [`bake`]'s). Nothing is written unless the bake finishes.
pub fn bake_to_dir_with_progress(
    world: &World,
    settings: &BakeSettings,
    dir: &Path,
    options: &WriteOptions,
    progress: &mut dyn FnMut(BakeProgress) -> ControlFlow<()>,
) -> Result<BakeSummary, BakeError> {
    let output = bake(world, settings, progress)?;
    let (manifest, files) = write_bake(&output, dir, options)?;
    let manifest_path = dir.join(MANIFEST);
    Ok(BakeSummary { manifest_path, files, manifest, output })
}

/// File name of the manifest.
pub const MANIFEST: &str = "manifest.json";

/// Writes `output` into `dir` (see the module doc). Returns the manifest and the files written.
pub fn write_bake(output: &BakeOutput, dir: &Path, options: &WriteOptions) -> Result<(Manifest, Vec<PathBuf>), BakeError> {
    std::fs::create_dir_all(dir).map_err(|source| BakeError::Io { path: dir.to_path_buf(), source })?;
    // Temporary files of an earlier bake into `dir` that was killed before its rename.
    crate::output::atomic::remove_stale(dir);
    // Dropped on an error, the staging removes every temporary file it wrote.
    let mut staged = Staged::new();
    let manifest = stage_all(output, dir, options, &mut staged)?;
    if let Some(path) = staged.targets().find_map(|t| crate::output::overwrites_input(t, &options.inputs)) {
        return Err(BakeError::OverwritesInput { path: path.to_path_buf() });
    }
    let files = staged.commit().map_err(|e| BakeError::Io { path: e.path, source: e.source })?;
    Ok((manifest, files))
}

fn stage_all(output: &BakeOutput, dir: &Path, options: &WriteOptions, staged: &mut Staged) -> Result<Manifest, BakeError> {
    let stems = unique_stems(&output.entities);
    let mut entries = Vec::new();
    let mut any_vertex = false;
    let gltf_name = options.source_gltf.as_ref().map(|src| {
        let stem = src.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scene".into());
        format!("{}.baked.gltf", sanitize(&stem))
    });
    for (e, stem) in output.entities.iter().zip(&stems) {
        let mut entry = ManifestEntry {
            entity: e.entity.to_bits().get(),
            name: e.name.clone(),
            node_name: e.node_name.clone(),
            mesh: e.mesh_name.clone(),
            mode: "lightmap",
            file: String::new(),
            preview: None,
            resolution: None,
            uv_set: None,
            page: None,
            rect: None,
            uvs_generated: None,
            vertices: None,
            direction_file: None,
            shadow_mask_file: None,
            stats: e.stats,
        };
        match &e.result {
            Baked::Lightmap(map) => {
                entry.file = format!("{stem}.exr");
                entry.resolution = Some([map.width, map.height]);
                entry.uv_set = Some("TEXCOORD_1");
                stage(dir, &entry.file, staged, |w| write_exr(map, w))?;
                (entry.direction_file, entry.shadow_mask_file) = stage_layers(dir, stem, map, staged)?;
                if options.png_previews {
                    let name = format!("{stem}.png");
                    stage(dir, &name, staged, |w| write_png(map, options.preview_exposure, w))?;
                    entry.preview = Some(name);
                }
            }
            Baked::Atlas(p) => {
                entry.mode = "atlas";
                entry.file = page_file(p.page, "exr");
                entry.uv_set = Some("TEXCOORD_1");
                entry.page = Some(p.page);
                entry.rect = Some([p.rect_min.to_array(), p.rect_max.to_array()]);
                entry.uvs_generated = Some(p.layout.generated);
                if let Some(map) = output.pages.get(p.page as usize) {
                    entry.resolution = Some([map.width, map.height]);
                    entry.direction_file = (!map.direction.is_empty()).then(|| layer_file(&page_stem(p.page), DIRECTION));
                    entry.shadow_mask_file = (!map.shadow_mask.is_empty()).then(|| layer_file(&page_stem(p.page), SHADOW_MASK));
                }
            }
            Baked::Vertex(colors) => {
                entry.mode = "vertex";
                entry.vertices = Some(colors.len());
                any_vertex = true;
                match &gltf_name {
                    Some(name) => entry.file = name.clone(),
                    None => {
                        entry.file = format!("{stem}.colors.bin");
                        let bytes: Vec<u8> = colors.iter().flat_map(|c| c.to_array()).flat_map(f32::to_le_bytes).collect();
                        stage(dir, &entry.file, staged, |w| w.write_all(&bytes).map_err(ImageOrIo::Io))?;
                    }
                }
            }
        }
        entries.push(entry);
    }
    let mut pages = Vec::new();
    let mut page_png = Vec::new();
    for (k, map) in output.pages.iter().enumerate() {
        let file = page_file(k as u32, "exr");
        stage(dir, &file, staged, |w| write_exr(map, w))?;
        let (direction_file, shadow_mask_file) = stage_layers(dir, &page_stem(k as u32), map, staged)?;
        let mut png = Vec::new();
        encode_png(map, options.preview_exposure, &mut std::io::Cursor::new(&mut png)).map_err(|source| BakeError::Image { path: dir.join(&file), source })?;
        let preview = options.png_previews.then(|| page_file(k as u32, "png"));
        if let Some(name) = &preview {
            stage(dir, name, staged, |w| w.write_all(&png).map_err(ImageOrIo::Io))?;
        }
        pages.push(ManifestPage { file, preview, resolution: [map.width, map.height], direction_file, shadow_mask_file });
        page_png.push(png);
    }
    let mut atlas_gltf = None;
    if !pages.is_empty() {
        let stem = options.source_gltf.as_ref().and_then(|s| s.file_stem()).map(|s| s.to_string_lossy().into_owned());
        let name = format!("{}.baked.glb", sanitize(stem.as_deref().unwrap_or("scene")));
        let files: Vec<String> = pages.iter().map(|p| p.file.clone()).collect();
        let bytes = super::atlas_glb::atlas_glb(output, &page_png, &files);
        stage(dir, &name, staged, |w| w.write_all(&bytes).map_err(ImageOrIo::Io))?;
        atlas_gltf = Some(name);
    }
    let mut warnings: Vec<String> = output.warnings.iter().map(|w| w.to_string()).collect();
    if let (true, Some(src), Some(name)) = (any_vertex, &options.source_gltf, &gltf_name) {
        let (bytes, report) = vertex_colors_gltf(src, output, dir, options.vertex_color_0)?;
        for (who, why) in &report.skipped {
            warnings.push(format!("'{who}': vertex colours not written to {name}: {why}"));
        }
        for (what, why) in &report.not_embedded {
            warnings.push(format!("{name}: {what} not embedded (its URI now points at the source's file): {why}"));
        }
        stage(dir, name, staged, |w| w.write_all(&bytes).map_err(ImageOrIo::Io))?;
    }
    let probes = match &output.probes {
        Some(p) => Some(super::probes::stage_probes(p, dir, staged)?),
        None => None,
    };
    let manifest = Manifest {
        version: 1,
        kind: output.kind,
        bounce: output.bounce.map(|b| ManifestBounce::of(b, output.environment.as_deref())),
        denoised: output.denoised,
        layout: "EXR: linear RGBA f32, rows top to bottom (row 0 = v 0), alpha 1 where the texel is valid",
        color_space: "linear, Rec. 709 primaries (not sRGB-encoded; the PNG previews are sRGB-encoded and clamped)",
        units: match output.kind {
            BakeKind::Irradiance => {
                "irradiance on the renderer's scale: a point light of intensity I (candela) at distance d (metres) gives I*cos/d^2, a directional light of illuminance E (lux) gives E*cos; no albedo; the scene's ambient only with --ambient"
            }
            BakeKind::Radiance => {
                "diffuse outgoing radiance on the renderer's scale: albedo times the irradiance (see irradiance) plus emission, pi times the physical radiance of a Lambertian surface"
            }
        },
        directional: output.directional.then_some(DIRECTION_ENCODING),
        shadow_mask: output.shadow_mask_lights.clone().map(|lights| ManifestShadowMask {
            lights,
            layout: "EXR: RGBA f32, channel k = the fraction of the texel's sample points that light k reaches unblocked (facing away or out of range counts as reached); channels without a light are 0",
        }),
        entries,
        pages,
        gltf: atlas_gltf,
        probes,
        warnings,
        stats: output.stats,
    };
    let json = serde_json::to_vec_pretty(&manifest).map_err(|source| BakeError::Json { path: dir.join(MANIFEST), source })?;
    stage(dir, MANIFEST, staged, |w| w.write_all(&json).map_err(ImageOrIo::Io))?;
    Ok(manifest)
}

pub(crate) enum ImageOrIo {
    Io(std::io::Error),
    Image(image::ImageError),
}

impl From<std::io::Error> for ImageOrIo {
    fn from(e: std::io::Error) -> Self {
        ImageOrIo::Io(e)
    }
}

/// Writes one file of the bake under a temporary name beside its final one ([`Staged::write`]).
fn stage(
    dir: &Path,
    name: &str,
    staged: &mut Staged,
    write: impl FnOnce(&mut BufWriter<File>) -> Result<(), ImageOrIo>,
) -> Result<(), BakeError> {
    let path = dir.join(name);
    staged.write(&path, write).map_err(|e| match e {
        ImageOrIo::Io(source) => BakeError::Io { path: path.clone(), source },
        ImageOrIo::Image(source) => BakeError::Image { path: path.clone(), source },
    })
}

fn write_exr(map: &Lightmap, w: &mut BufWriter<File>) -> Result<(), ImageOrIo> {
    let data: Vec<f32> = map
        .texels
        .iter()
        .zip(&map.mask)
        .flat_map(|(t, &m)| [t.x, t.y, t.z, if Lightmap::is_valid(m) { 1.0 } else { 0.0 }])
        .collect();
    let img = image::Rgba32FImage::from_raw(map.width, map.height, data).expect("width × height × 4 values");
    img.write_to(w, image::ImageFormat::OpenExr).map_err(ImageOrIo::Image)
}

/// Suffixes of the layer files beside a lightmap's `<stem>.exr`.
const DIRECTION: &str = "direction";
const SHADOW_MASK: &str = "shadowmask";

fn layer_file(stem: &str, layer: &str) -> String {
    format!("{stem}.{layer}.exr")
}

/// Writes `map`'s direction and shadow-mask layers (those it has) as `<stem>.direction.exr` and
/// `<stem>.shadowmask.exr`; returns their names.
fn stage_layers(dir: &Path, stem: &str, map: &Lightmap, staged: &mut Staged) -> Result<(Option<String>, Option<String>), BakeError> {
    let mut names = [None, None];
    for (name, (layer, suffix)) in names.iter_mut().zip([(&map.direction, DIRECTION), (&map.shadow_mask, SHADOW_MASK)]) {
        if layer.is_empty() {
            continue;
        }
        let file = layer_file(stem, suffix);
        let data: Vec<f32> = layer.iter().flat_map(|v| v.to_array()).collect();
        let img = image::Rgba32FImage::from_raw(map.width, map.height, data).expect("width × height × 4 values");
        stage(dir, &file, staged, |w| img.write_to(w, image::ImageFormat::OpenExr).map_err(ImageOrIo::Image))?;
        *name = Some(file);
    }
    let [direction, mask] = names;
    Ok((direction, mask))
}

fn write_png(map: &Lightmap, exposure: f32, w: &mut BufWriter<File>) -> Result<(), ImageOrIo> {
    encode_png(map, exposure, w).map_err(ImageOrIo::Image)
}

/// `srgb(clamp(exposure · value, 0, 1))`, 8-bit RGB PNG.
fn encode_png<W: Write + std::io::Seek>(map: &Lightmap, exposure: f32, w: &mut W) -> Result<(), image::ImageError> {
    let encode = |v: f32| srgb::encode8(v * exposure);
    let data: Vec<u8> = map.texels.iter().flat_map(|t| [encode(t.x), encode(t.y), encode(t.z)]).collect();
    let img = image::RgbImage::from_raw(map.width, map.height, data).expect("width × height × 3 values");
    img.write_to(w, image::ImageFormat::Png)
}

/// File name of atlas page `k`.
fn page_file(k: u32, extension: &str) -> String {
    format!("{}.{extension}", page_stem(k))
}

fn page_stem(k: u32) -> String {
    format!("lightmap-{k}")
}

/// A file-name-safe version of `name` (letters, digits, `-`, `_`, `.`; others become `_`).
pub(crate) fn sanitize(name: &str) -> String {
    let s: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' }).collect();
    let s = s.trim_start_matches('.').to_string();
    if s.is_empty() { "entity".to_string() } else { s }
}

/// One distinct file stem per entity: its sanitised name, with `_<entity id>` added on a clash
/// (compared without case, for case-insensitive file systems).
fn unique_stems(entities: &[BakedEntity]) -> Vec<String> {
    let base: Vec<String> = entities.iter().map(|e| sanitize(&e.name)).collect();
    let mut seen = HashSet::new();
    let clashes: HashSet<String> = base.iter().filter(|b| !seen.insert(b.to_lowercase())).map(|b| b.to_lowercase()).collect();
    let mut used = HashSet::new();
    entities
        .iter()
        .zip(base)
        .map(|(e, b)| {
            let mut stem = if clashes.contains(&b.to_lowercase()) { format!("{b}_{}", e.entity.id()) } else { b };
            let mut k = 1;
            while !used.insert(stem.to_lowercase()) {
                stem = format!("{stem}_{k}");
                k += 1;
            }
            stem
        })
        .collect()
}
