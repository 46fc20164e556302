//! Rendering an animation to numbered image files, ready for a render farm.
//!
//! - Frame `n` is rendered at `t = n / fps` seconds. Its content depends on `n` alone (the animation
//!   is sampled from its rest pose every frame, skinning starts from the rest mesh, and the BVH —
//!   however it was updated — finds the same hits), so machines rendering different frame ranges
//!   write the same bytes one machine would.
//! - Output names follow Blender's convention: each run of `#` in the file name becomes the frame
//!   number zero-padded to the run's length (`frame_####.png` → `frame_0012.png`); a file name
//!   without `#` gets `_####` before its extension.
//! - Every file is written atomically ([`crate::output::atomic`]: temporary file, then rename), so
//!   a frame on disk is always whole; with `skip_existing` such frames are left alone.
//! - A frame that fails is reported and the others still render; `stop` is checked between frames,
//!   so an interrupted run stops after the frame in flight.
//! - Every frame is written through the same [`ViewSettings`], so exposure never changes from frame
//!   to frame. [`Sequence::auto_exposure`] meters one EV for the whole sequence from a fixed set of
//!   times spanning the clip, not from the frames being rendered, so machines rendering different
//!   frame ranges pick the same EV.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use hecs::World;
use raylit_systems::{BvhCache, RenderError, RenderSettings};

use crate::animation::{render_animated_frame, AnimatedFrameStats, AnimationSet};
use crate::output::exposure::LogAverage;
use crate::output::{write_film_with, ViewSettings};

/// A `--frames` or `--step` value that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum FrameSpecError {
    /// A list entry is neither `N` nor `A..B` with whole numbers.
    #[error("--frames '{spec}': '{part}' is not a frame number or a range START..END")]
    Syntax { spec: String, part: String },
    /// A range ends before it starts.
    #[error("--frames '{spec}': range {start}..{end} ends before it starts")]
    Backwards { spec: String, start: u32, end: u32 },
    /// The step is zero.
    #[error("--step must be at least 1")]
    ZeroStep,
    /// The list names no frame.
    #[error("--frames '{spec}' names no frame")]
    Empty { spec: String },
    /// The list names more frames than [`MAX_FRAMES`].
    #[error("--frames '{spec}' names more than {MAX_FRAMES} frames")]
    TooMany { spec: String },
}

/// The most frames one `--frames` list may name (about 4.8 days at 24 fps): a longer list is a typo,
/// and the list itself is held in memory.
pub const MAX_FRAMES: u64 = 10_000_000;

/// Parses `--frames`: a comma-separated list of frame numbers and inclusive ranges `START..END`
/// (each range taken every `step` frames from START). Returns the frames sorted, without duplicates.
///
/// ```
/// use raylit::sequence::parse_frames;
/// assert_eq!(parse_frames("1,5,10..14", 2).unwrap(), vec![1, 5, 10, 12, 14]);
/// assert_eq!(parse_frames("0..3", 1).unwrap(), vec![0, 1, 2, 3]);
/// ```
pub fn parse_frames(spec: &str, step: u32) -> Result<Vec<u32>, FrameSpecError> {
    if step == 0 {
        return Err(FrameSpecError::ZeroStep);
    }
    let syntax = |part: &str| FrameSpecError::Syntax {
        spec: spec.to_string(),
        part: part.to_string(),
    };
    let mut frames = Vec::new();
    let mut named = 0u64;
    let too_many = || FrameSpecError::TooMany { spec: spec.to_string() };
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match part.split_once("..") {
            Some((a, b)) => {
                let start: u32 = a.trim().parse().map_err(|_| syntax(part))?;
                let end: u32 = b.trim().trim_start_matches('=').parse().map_err(|_| syntax(part))?;
                if end < start {
                    return Err(FrameSpecError::Backwards {
                        spec: spec.to_string(),
                        start,
                        end,
                    });
                }
                named += u64::from(end - start) / u64::from(step) + 1;
                if named > MAX_FRAMES {
                    return Err(too_many());
                }
                frames.extend((start..=end).step_by(step as usize));
            }
            None => {
                named += 1;
                if named > MAX_FRAMES {
                    return Err(too_many());
                }
                frames.push(part.parse().map_err(|_| syntax(part))?)
            }
        }
    }
    frames.sort_unstable();
    frames.dedup();
    if frames.is_empty() {
        return Err(FrameSpecError::Empty { spec: spec.to_string() });
    }
    Ok(frames)
}

/// Every frame of a clip of `duration` seconds at `fps`: 0 to the last frame whose time is within the
/// clip, `⌊duration·fps⌋` (with a relative tolerance of 1e-9, so that exactly 2 s at 24 fps ends on
/// frame 48). Played in a loop (`looped`) the frame at the clip's end is the next loop's first, so
/// the list stops before it: frames whose time is below the duration. `None` when that is more than
/// [`MAX_FRAMES`] frames or the inputs are not finite (a duration of 0 gives frame 0 alone).
///
/// ```
/// use raylit::sequence::clip_frames;
/// assert_eq!(clip_frames(2.0, 24.0, false).unwrap().len(), 49);
/// assert_eq!(clip_frames(2.0, 24.0, true).unwrap().len(), 48);
/// assert_eq!(clip_frames(1.158, 24.0, false).unwrap().last(), Some(&27));
/// assert_eq!(clip_frames(0.0, 24.0, true).unwrap(), vec![0]);
/// ```
pub fn clip_frames(duration: f64, fps: f64, looped: bool) -> Option<Vec<u32>> {
    if !(duration >= 0.0 && duration.is_finite() && fps > 0.0 && fps.is_finite()) {
        return None;
    }
    let x = duration * fps;
    let last = if looped { ((x * (1.0 - 1e-9)).ceil() - 1.0).max(0.0) } else { (x * (1.0 + 1e-9)).floor() };
    (last < MAX_FRAMES as f64).then(|| (0..=last as u32).collect())
}

/// Where each frame is written: an output path with `#` runs in its file name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutputPattern {
    dir: PathBuf,
    name: String,
}

impl OutputPattern {
    /// The pattern for `path`; a file name without `#` gets `_####` inserted before its extension.
    ///
    /// ```
    /// use raylit::sequence::OutputPattern;
    /// use std::path::Path;
    /// assert_eq!(OutputPattern::new(Path::new("out/f_###.png")).path(7), Path::new("out/f_007.png"));
    /// assert_eq!(OutputPattern::new(Path::new("out/f.png")).path(12), Path::new("out/f_0012.png"));
    /// assert_eq!(OutputPattern::new(Path::new("f_##.png")).path(12345), Path::new("f_12345.png"));
    /// ```
    pub fn new(path: &Path) -> Self {
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if !name.contains('#') {
            name = match name.rfind('.') {
                Some(dot) if dot > 0 => format!("{}_####{}", &name[..dot], &name[dot..]),
                _ => format!("{name}_####"),
            };
        }
        Self { dir, name }
    }

    /// The file of frame `frame`.
    pub fn path(&self, frame: u32) -> PathBuf {
        let mut out = String::with_capacity(self.name.len() + 4);
        let mut chars = self.name.chars().peekable();
        while let Some(c) = chars.next() {
            if c == '#' {
                let mut width = 1;
                while chars.peek() == Some(&'#') {
                    chars.next();
                    width += 1;
                }
                out.push_str(&format!("{frame:0width$}"));
            } else {
                out.push(c);
            }
        }
        self.dir.join(out)
    }
}

/// How a sequence is rendered.
#[derive(Clone, Debug)]
pub struct SequenceOptions {
    /// Frames per second: frame `n` is at `n / fps` seconds.
    pub fps: f64,
    /// Play the clip in a loop: frame `n` is at `(n / fps) mod duration` (`Some(duration)`, a
    /// positive duration); `None`: times past the clip's end hold its last pose.
    pub loop_duration: Option<f64>,
    /// Leave frames that are already on disk alone: files that decode as an image of the size
    /// rendered ([`frame_is_complete`]). Any other file under a frame's name is rendered over.
    pub skip_existing: bool,
    /// Exposure and tone map of every frame.
    pub view: ViewSettings,
}

/// A frame that was rendered and written.
#[derive(Clone, Debug)]
pub struct FrameReport {
    pub frame: u32,
    pub path: PathBuf,
    /// Seconds into the animation.
    pub time: f64,
    /// Wall time of the whole frame (animation, render, encoding and writing).
    pub seconds: f64,
    /// Primary plus shadow rays.
    pub rays: u64,
    pub stats: AnimatedFrameStats,
    /// Encoding and writing the image.
    pub write: Duration,
}

/// What happened to one frame.
#[derive(Clone, Debug)]
pub enum FrameOutcome {
    Written(FrameReport),
    /// Left alone: the frame was complete on disk and `skip_existing` was set.
    Skipped {
        frame: u32,
        path: PathBuf,
    },
    Failed {
        frame: u32,
        path: PathBuf,
        error: String,
    },
}

/// The result of a sequence run.
#[derive(Clone, Debug, Default)]
pub struct SequenceSummary {
    pub written: usize,
    pub skipped: usize,
    /// (frame, file, why)
    pub failed: Vec<(u32, PathBuf, String)>,
    /// Frames not attempted because `stop` was raised.
    pub not_rendered: Vec<u32>,
}

impl SequenceSummary {
    /// Every frame is on disk (written now or before).
    pub fn complete(&self) -> bool {
        self.failed.is_empty() && self.not_rendered.is_empty()
    }
}

/// A scene and its animation, ready to be rendered at any time.
pub struct Sequence<'a> {
    pub world: &'a mut World,
    pub animations: &'a AnimationSet,
    /// The clip played (`None`: nothing animated).
    pub clip: Option<usize>,
    pub cache: &'a mut BvhCache,
    pub settings: &'a RenderSettings,
}

/// Times the automatic exposure of a sequence is metered at: this many, evenly spaced from 0 to
/// the clip's duration (both included); one, t = 0, when nothing is animated.
pub const METER_FRAMES: u32 = 9;
/// The long side, in pixels, of the metering frames (the short side keeps the aspect ratio).
pub const METER_LONG_SIDE: u32 = 128;

impl Sequence<'_> {
    /// One automatic exposure (stops) for the whole sequence: the rule of
    /// [`crate::output::exposure`] applied to the hit pixels of [`METER_FRAMES`] frames at times
    /// spread evenly over the clip, `t = i / (METER_FRAMES − 1) · duration`, rendered at
    /// [`METER_LONG_SIDE`] pixels on the long side with one sample per pixel, pooled into one
    /// log-average. It depends on the scene, the clip and the render settings, never on which frames
    /// are rendered (nor on `fps`), so every machine of a farm picks the same EV. The metering frames
    /// have a BVH cache of their own: the sequence's cache and its counters are left as they were.
    pub fn auto_exposure(&mut self) -> Result<f32, RenderError> {
        let duration = self.clip.and_then(|c| self.animations.clips.get(c)).map_or(0.0, |c| c.duration);
        let times: Vec<f32> = if duration > 0.0 && duration.is_finite() {
            (0..METER_FRAMES).map(|i| duration * i as f32 / (METER_FRAMES - 1) as f32).collect()
        } else {
            vec![0.0]
        };
        let settings = meter_settings(self.settings);
        let mut cache = BvhCache::default();
        let mut avg = LogAverage::default();
        for t in times {
            let (out, _) = render_animated_frame(self.world, self.animations, self.clip, t, &mut cache, &settings)?;
            avg.add(&out.film, &out.first_hits);
        }
        Ok(avg.auto_ev())
    }
}

/// `settings` at metering size: the long side [`METER_LONG_SIDE`] (or less when the image is
/// smaller), one sample per pixel.
fn meter_settings(settings: &RenderSettings) -> RenderSettings {
    let long = settings.width.max(settings.height);
    let (width, height) = if long <= METER_LONG_SIDE {
        (settings.width, settings.height)
    } else {
        let side = |s: u32| ((u64::from(s) * u64::from(METER_LONG_SIDE) + u64::from(long) / 2) / u64::from(long)).max(1) as u32;
        (side(settings.width), side(settings.height))
    };
    RenderSettings { width, height, spp: 1, record_pixel_counts: false, ..settings.clone() }
}

/// Renders `frames` to `pattern`, calling `on_frame` after each one (in order). Stops before the
/// next frame once `stop` is set.
pub fn render_sequence(
    seq: &mut Sequence<'_>,
    frames: &[u32],
    pattern: &OutputPattern,
    options: &SequenceOptions,
    stop: &AtomicBool,
    mut on_frame: impl FnMut(&FrameOutcome),
) -> SequenceSummary {
    let mut summary = SequenceSummary::default();
    for (i, &frame) in frames.iter().enumerate() {
        if stop.load(Ordering::SeqCst) {
            summary.not_rendered = frames[i..].to_vec();
            break;
        }
        let path = pattern.path(frame);
        let outcome = if options.skip_existing && frame_is_complete(&path, seq.settings.width, seq.settings.height) {
            summary.skipped += 1;
            FrameOutcome::Skipped { frame, path }
        } else {
            match render_one(seq, frame, path.clone(), options) {
                Ok(report) => {
                    summary.written += 1;
                    FrameOutcome::Written(report)
                }
                Err(error) => {
                    summary.failed.push((frame, path.clone(), error.clone()));
                    FrameOutcome::Failed { frame, path, error }
                }
            }
        };
        on_frame(&outcome);
    }
    summary
}

/// Whether `path` holds a whole frame of `width` × `height`: it decodes as an image of that size.
/// raylit's own writes are atomic, so this guards against what happens to files outside it: a copy
/// or a sync cut short, an empty placeholder, a frame of an earlier run at another size.
pub fn frame_is_complete(path: &Path, width: u32, height: u32) -> bool {
    if !path.is_file() {
        return false;
    }
    let Ok(reader) = image::ImageReader::open(path).and_then(|r| r.with_guessed_format()) else { return false };
    reader.decode().is_ok_and(|image| (image.width(), image.height()) == (width, height))
}

/// Frame `frame`'s time in seconds at `fps`, wrapped into `[0, duration)` when looping.
pub fn frame_time(frame: u32, fps: f64, loop_duration: Option<f64>) -> f64 {
    let t = frame as f64 / fps;
    match loop_duration {
        Some(d) if d > 0.0 => t.rem_euclid(d),
        _ => t,
    }
}

fn render_one(seq: &mut Sequence<'_>, frame: u32, path: PathBuf, options: &SequenceOptions) -> Result<FrameReport, String> {
    let start = Instant::now();
    let time = frame_time(frame, options.fps, options.loop_duration);
    let (out, stats) = render_animated_frame(
        seq.world,
        seq.animations,
        seq.clip,
        time as f32,
        seq.cache,
        seq.settings,
    )
    .map_err(|e| e.to_string())?;
    let t_write = Instant::now();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: could not create the folder: {e}", dir.display()))?;
    }
    write_film_with(&out.film, &path, &options.view).map_err(|e| e.to_string())?;
    let write = t_write.elapsed();
    Ok(FrameReport {
        frame,
        path,
        time,
        seconds: start.elapsed().as_secs_f64(),
        rays: out.stats.primary_rays + out.stats.shadow_rays,
        stats,
        write,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_lists_mix_numbers_and_ranges() {
        assert_eq!(parse_frames("1,5,10..20", 1).unwrap().len(), 13);
        assert_eq!(
            parse_frames("3..1", 1),
            Err(FrameSpecError::Backwards {
                spec: "3..1".into(),
                start: 3,
                end: 1
            })
        );
        assert!(matches!(parse_frames("a..3", 1), Err(FrameSpecError::Syntax { .. })));
        assert!(matches!(parse_frames("-1", 1), Err(FrameSpecError::Syntax { .. })));
        assert_eq!(parse_frames("1", 0), Err(FrameSpecError::ZeroStep));
        assert!(matches!(parse_frames(",", 1), Err(FrameSpecError::Empty { .. })));
        assert_eq!(parse_frames("2,1,1..2", 1).unwrap(), vec![1, 2]);
    }

    #[test]
    fn metering_frames_keep_the_aspect_ratio_at_128_pixels() {
        let at = |width, height| {
            let s = meter_settings(&RenderSettings { width, height, spp: 16, ..Default::default() });
            (s.width, s.height, s.spp)
        };
        assert_eq!(at(1280, 720), (128, 72, 1));
        assert_eq!(at(720, 1280), (72, 128, 1));
        assert_eq!(at(64, 48), (64, 48, 1), "small images are metered at their own size");
        assert_eq!(at(100_000, 10), (128, 1, 1));
    }

    #[test]
    fn every_hash_run_is_replaced() {
        let p = OutputPattern::new(Path::new("a/b_##_v#.exr"));
        assert_eq!(p.path(3), Path::new("a/b_03_v3.exr"));
        assert_eq!(OutputPattern::new(Path::new("noext")).path(1), Path::new("noext_0001"));
        assert_eq!(
            OutputPattern::new(Path::new(".hidden")).path(1),
            Path::new(".hidden_0001")
        );
    }
}
