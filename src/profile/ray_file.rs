//! Ray and hit files in the format of the peers' Embree harness (`peers/embree/README.md`), so that
//! raylit can trace exactly the rays another tracer traced and compare its answers with that
//! tracer's.
//!
//! All little-endian:
//! - **rays**: `u32` magic `"RAYS"` (0x53594152), `u32` version 1, `u32` slot count S, `u32` 0; then S
//!   slots of eight `f32`: `origin.xyz, t_min, direction.xyz, t_max`. A slot is empty iff
//!   `t_max < t_min`. Slots keep the order the other tracer used (its packets are runs of
//!   consecutive slots).
//! - **hits**: `u32` magic `"HITS"` (0x53544948), `u32` version 1, `u32` S, `u32` kind (0 closest hit,
//!   1 occlusion); then S × (`f32` value, `u32` primitive). Closest hit: value = t (+∞ for a miss, −1 for
//!   an empty slot), primitive = triangle index (`u32::MAX` on a miss). Occlusion: value = 1 occluded,
//!   0 unoccluded, −1 empty slot.
//!
//! Reading checks the header and the exact file size; a bad file is an error naming it, never a panic.
//!
//! ```
//! use raylit::profile::ray_file::{read_rays, write_rays, RaySlots};
//! use raylit::systems::accel::ray::Ray;
//! use glam::Vec3;
//! let dir = std::env::temp_dir().join(format!("raylit-doc-rays-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("two.rays");
//! let slots = RaySlots { rays: vec![Ray::new(Vec3::ZERO, Vec3::Z, 0.0, 10.0), RaySlots::EMPTY] };
//! write_rays(&path, &slots).unwrap();
//! let back = read_rays(&path).unwrap();
//! assert_eq!(back.rays, slots.rays);
//! assert_eq!(back.ray_count(), 1);
//! ```

use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::output::{atomic, OutputError};
use crate::systems::accel::ray::Ray;

const RAYS_MAGIC: u32 = 0x5359_4152;
const HITS_MAGIC: u32 = 0x5354_4948;
const VERSION: u32 = 1;
const HEADER: usize = 16;

/// Why a ray or hit file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum RayFileError {
    /// The file could not be opened or read.
    #[error("{path}: could not read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// The file does not start with the expected magic number.
    #[error("{path}: not a {expected} file (magic {found:#010x})")]
    Magic { path: PathBuf, expected: &'static str, found: u32 },
    /// A version raylit does not read.
    #[error("{path}: version {found}; raylit reads version 1")]
    Version { path: PathBuf, found: u32 },
    /// The size does not match the slot count in the header.
    #[error("{path}: {size} bytes, but its header announces {slots} slots ({expected} bytes)")]
    Size { path: PathBuf, size: usize, slots: u32, expected: usize },
    /// A hit file whose kind is neither 0 (closest hit) nor 1 (occlusion).
    #[error("{path}: unknown hit kind {found} (0: closest hit, 1: occlusion)")]
    Kind { path: PathBuf, found: u32 },
    /// A slot of a hit file holds a value its kind does not allow.
    #[error("{path}: slot {slot} holds {value}, which is not {allowed}")]
    Value { path: PathBuf, slot: usize, value: f32, allowed: &'static str },
}

/// The slots of a ray file, empty ones included (as [`RaySlots::EMPTY`]-like rays, `t_max < t_min`),
/// so that slot `i` of the file is `rays[i]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RaySlots {
    pub rays: Vec<Ray>,
}

impl RaySlots {
    /// How an empty slot is written: zeros and `t_max = −1`.
    pub const EMPTY: Ray = Ray { origin: Vec3::ZERO, direction: Vec3::ZERO, t_min: 0.0, t_max: -1.0 };

    pub fn is_empty_slot(r: &Ray) -> bool {
        r.t_max < r.t_min
    }

    /// Slots that hold a ray.
    pub fn ray_count(&self) -> usize {
        self.rays.iter().filter(|r| !Self::is_empty_slot(r)).count()
    }
}

/// What a hit file answers for each slot.
#[derive(Clone, Debug, PartialEq)]
pub enum ReferenceHits {
    /// Per slot: `Some((t, triangle))` for a hit, `None` for a miss; empty slots as `Empty`.
    Closest(Vec<SlotHit>),
    /// Per slot: `Some(occluded)`; `None` for an empty slot.
    Occlusion(Vec<Option<bool>>),
}

/// One slot of a closest-hit file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SlotHit {
    Empty,
    Miss,
    Hit { t: f32, triangle: u32 },
}

impl ReferenceHits {
    pub fn slots(&self) -> usize {
        match self {
            ReferenceHits::Closest(v) => v.len(),
            ReferenceHits::Occlusion(v) => v.len(),
        }
    }
}

fn read_file(path: &Path, magic: u32, expected: &'static str, slot_bytes: usize) -> Result<(Vec<u8>, u32, u32), RayFileError> {
    let bytes = std::fs::read(path).map_err(|source| RayFileError::Io { path: path.to_owned(), source })?;
    let word = |i: usize| u32::from_le_bytes(bytes[4 * i..4 * i + 4].try_into().expect("four bytes"));
    if bytes.len() < HEADER {
        let found = if bytes.len() >= 4 { word(0) } else { 0 };
        if found != magic {
            return Err(RayFileError::Magic { path: path.to_owned(), expected, found });
        }
        return Err(RayFileError::Size { path: path.to_owned(), size: bytes.len(), slots: 0, expected: HEADER });
    }
    if word(0) != magic {
        return Err(RayFileError::Magic { path: path.to_owned(), expected, found: word(0) });
    }
    if word(1) != VERSION {
        return Err(RayFileError::Version { path: path.to_owned(), found: word(1) });
    }
    let slots = word(2);
    let expected_size = HEADER + slots as usize * slot_bytes;
    if bytes.len() != expected_size {
        return Err(RayFileError::Size { path: path.to_owned(), size: bytes.len(), slots, expected: expected_size });
    }
    let kind = word(3);
    Ok((bytes, slots, kind))
}

fn floats(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes[HEADER..].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("four bytes")))
}

/// Reads a ray file.
pub fn read_rays(path: &Path) -> Result<RaySlots, RayFileError> {
    let (bytes, _, _) = read_file(path, RAYS_MAGIC, "ray", 32)?;
    let f: Vec<f32> = floats(&bytes).collect();
    let rays = f
        .chunks_exact(8)
        .map(|s| Ray::new(Vec3::new(s[0], s[1], s[2]), Vec3::new(s[4], s[5], s[6]), s[3], s[7]))
        .collect();
    Ok(RaySlots { rays })
}

/// Reads a hit file.
pub fn read_hits(path: &Path) -> Result<ReferenceHits, RayFileError> {
    let (bytes, _, kind) = read_file(path, HITS_MAGIC, "hit", 8)?;
    let pairs = bytes[HEADER..].chunks_exact(8).map(|c| {
        (f32::from_le_bytes(c[..4].try_into().expect("four bytes")), u32::from_le_bytes(c[4..].try_into().expect("four bytes")))
    });
    let bad = |slot: usize, value: f32, allowed: &'static str| RayFileError::Value { path: path.to_owned(), slot, value, allowed };
    match kind {
        0 => pairs
            .enumerate()
            .map(|(slot, (t, triangle))| match t {
                -1.0 => Ok(SlotHit::Empty),
                f32::INFINITY => Ok(SlotHit::Miss),
                t if t >= 0.0 && t.is_finite() => Ok(SlotHit::Hit { t, triangle }),
                t => Err(bad(slot, t, "a distance t ≥ 0, +inf (a miss) or −1 (an empty slot)")),
            })
            .collect::<Result<_, _>>()
            .map(ReferenceHits::Closest),
        1 => pairs
            .enumerate()
            .map(|(slot, (v, _))| match v {
                -1.0 => Ok(None),
                0.0 => Ok(Some(false)),
                1.0 => Ok(Some(true)),
                v => Err(bad(slot, v, "1 (occluded), 0 (unoccluded) or −1 (an empty slot)")),
            })
            .collect::<Result<_, _>>()
            .map(ReferenceHits::Occlusion),
        found => Err(RayFileError::Kind { path: path.to_owned(), found }),
    }
}

fn header(magic: u32, slots: usize, kind: u32) -> Vec<u8> {
    [magic, VERSION, slots as u32, kind].iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// Writes a ray file (atomically).
pub fn write_rays(path: &Path, slots: &RaySlots) -> Result<(), OutputError> {
    let mut bytes = header(RAYS_MAGIC, slots.rays.len(), 0);
    for r in &slots.rays {
        let r = if RaySlots::is_empty_slot(r) { RaySlots::EMPTY } else { *r };
        for x in [r.origin.x, r.origin.y, r.origin.z, r.t_min, r.direction.x, r.direction.y, r.direction.z, r.t_max] {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    atomic::write(path, &bytes).map_err(|source| OutputError::Io { path: path.to_owned(), source })
}

/// Writes a hit file (atomically).
pub fn write_hits(path: &Path, hits: &ReferenceHits) -> Result<(), OutputError> {
    let mut bytes;
    let pair = |bytes: &mut Vec<u8>, v: f32, p: u32| {
        bytes.extend_from_slice(&v.to_le_bytes());
        bytes.extend_from_slice(&p.to_le_bytes());
    };
    match hits {
        ReferenceHits::Closest(v) => {
            bytes = header(HITS_MAGIC, v.len(), 0);
            for h in v {
                match *h {
                    SlotHit::Empty => pair(&mut bytes, -1.0, u32::MAX),
                    SlotHit::Miss => pair(&mut bytes, f32::INFINITY, u32::MAX),
                    SlotHit::Hit { t, triangle } => pair(&mut bytes, t, triangle),
                }
            }
        }
        ReferenceHits::Occlusion(v) => {
            bytes = header(HITS_MAGIC, v.len(), 1);
            for o in v {
                pair(&mut bytes, o.map_or(-1.0, |o| if o { 1.0 } else { 0.0 }), 0);
            }
        }
    }
    atomic::write(path, &bytes).map_err(|source| OutputError::Io { path: path.to_owned(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("raylit-ray-file-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    #[test]
    fn rays_and_hits_round_trip_with_empty_slots() {
        let slots = RaySlots {
            rays: vec![Ray::new(Vec3::new(1.0, -2.0, 3.5), Vec3::new(0.0, 0.6, -0.8), 0.25, f32::INFINITY), RaySlots::EMPTY],
        };
        let p = temp("a.rays");
        write_rays(&p, &slots).unwrap();
        assert_eq!(read_rays(&p).unwrap(), slots);
        let closest = ReferenceHits::Closest(vec![SlotHit::Hit { t: 2.5, triangle: 7 }, SlotHit::Empty, SlotHit::Miss]);
        let occlusion = ReferenceHits::Occlusion(vec![Some(true), None, Some(false)]);
        for h in [closest, occlusion] {
            let p = temp("a.hits");
            write_hits(&p, &h).unwrap();
            assert_eq!(read_hits(&p).unwrap(), h);
        }
    }

    #[test]
    fn bad_files_are_errors_that_name_the_file() {
        let p = temp("bad.rays");
        let rays = RaySlots { rays: vec![RaySlots::EMPTY; 3] };
        write_rays(&p, &rays).unwrap();
        let good = std::fs::read(&p).unwrap();
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (good[..good.len() - 4].to_vec(), "header announces 3 slots"),
            (b"RAY".to_vec(), "not a ray file"),
            ([&b"HITS"[..], &good[4..]].concat(), "not a ray file"),
            ([&good[..4], &2u32.to_le_bytes()[..], &good[8..]].concat(), "version 2"),
            (good[..12].to_vec(), "12 bytes"),
        ];
        for (bytes, expect) in cases {
            std::fs::write(&p, &bytes).unwrap();
            let e = read_rays(&p).unwrap_err().to_string();
            assert!(e.contains(expect) && e.contains("bad.rays"), "{e}");
        }
        let h = temp("bad.hits");
        write_hits(&h, &ReferenceHits::Occlusion(vec![None])).unwrap();
        let mut bytes = std::fs::read(&h).unwrap();
        bytes[12] = 5;
        std::fs::write(&h, &bytes).unwrap();
        let e = read_hits(&h).unwrap_err().to_string();
        assert!(e.contains("unknown hit kind 5") && e.contains("bad.hits"), "{e}");
        for (kind, value, expect) in [(0u32, f32::NAN, "slot 0 holds NaN"), (0, -0.5, "slot 0 holds -0.5"), (1, 0.5, "slot 0 holds 0.5")] {
            let mut bytes = [0x5354_4948u32, 1, 1, kind].iter().flat_map(|w| w.to_le_bytes()).collect::<Vec<u8>>();
            bytes.extend_from_slice(&value.to_le_bytes());
            bytes.extend_from_slice(&0u32.to_le_bytes());
            std::fs::write(&h, &bytes).unwrap();
            let e = read_hits(&h).unwrap_err().to_string();
            assert!(e.contains(expect) && e.contains("bad.hits"), "{e}");
        }
        let e = read_rays(&temp("missing.rays").with_file_name("none")).unwrap_err().to_string();
        assert!(e.contains("could not read"), "{e}");
    }
}
