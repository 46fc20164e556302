//! `render --summary FILE`: one JSON object, written atomically when the process ends, saying what
//! became of every frame it was given (the keys are documented in docs/cli.md, "Farm summary").

use std::path::Path;

use raylit::sequence::FrameOutcome;
use raylit::shard::Shard;
use serde::Serialize;

#[derive(Serialize, Default)]
pub struct Summary {
    /// This process's shard, `None` without `--shard`.
    pub shard: Option<ShardJson>,
    /// The frames this process was to render (after sharding); `None` for a single image.
    pub frames: Option<Vec<u32>>,
    pub written: Vec<u32>,
    pub skipped: Vec<u32>,
    pub failed: Vec<Failed>,
    pub not_rendered: Vec<u32>,
    pub interrupted_by: Option<&'static str>,
    pub exit_code: u8,
    pub seconds_per_frame: Option<MinMedianMax>,
    /// Seconds spent reading the scene and its animations, before the first frame; `None` when the
    /// process ended before the scene was loaded.
    pub load_seconds: Option<f64>,
    /// The sum of the written frames' seconds (each frame: pose, BVH, trace, shade, encode, write).
    pub frame_seconds: f64,
    /// Seconds from the start of `render` to the summary.
    pub wall_seconds: f64,
    /// When `render` started and when the summary was written, in seconds since the Unix epoch
    /// (a farm's tasks on one timeline).
    pub started_unix: f64,
    pub ended_unix: f64,
    pub peak_memory_bytes: Option<u64>,
    #[serde(skip)]
    seconds: Vec<f64>,
}

#[derive(Serialize)]
pub struct ShardJson {
    pub index: u32,
    pub count: u32,
}

#[derive(Serialize)]
pub struct Failed {
    pub frame: u32,
    pub file: String,
    pub error: String,
}

#[derive(Serialize)]
pub struct MinMedianMax {
    pub min: f64,
    pub median: f64,
    pub max: f64,
}

impl Summary {
    pub fn new(shard: Option<Shard>, frames: Option<Vec<u32>>) -> Self {
        Self { shard: shard.map(|s| ShardJson { index: s.index, count: s.count }), frames, ..Default::default() }
    }

    /// Records a finished frame.
    pub fn frame(&mut self, outcome: &FrameOutcome) {
        match outcome {
            FrameOutcome::Written(r) => {
                self.written.push(r.frame);
                self.seconds.push(r.seconds);
            }
            FrameOutcome::Skipped { frame, .. } => self.skipped.push(*frame),
            FrameOutcome::Failed { frame, path, error } => {
                self.failed.push(Failed { frame: *frame, file: path.display().to_string(), error: error.clone() })
            }
        }
    }

    /// Records a single image written in `seconds`.
    pub fn image(&mut self, seconds: f64) {
        self.seconds.push(seconds);
    }

    /// Fills in how the process ends and writes the summary to `path` atomically.
    pub fn write(mut self, path: &Path, exit_code: u8, interrupted_by: Option<&'static str>, wall_seconds: f64) -> Result<(), String> {
        self.exit_code = exit_code;
        self.wall_seconds = wall_seconds;
        self.ended_unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
        self.started_unix = self.ended_unix - wall_seconds;
        self.frame_seconds = self.seconds.iter().sum();
        self.interrupted_by = interrupted_by;
        let mut s = self.seconds.clone();
        s.sort_by(f64::total_cmp);
        self.seconds_per_frame = (!s.is_empty()).then(|| {
            let n = s.len();
            let median = if n % 2 == 1 { s[n / 2] } else { 0.5 * (s[n / 2 - 1] + s[n / 2]) };
            MinMedianMax { min: s[0], median, max: s[n - 1] }
        });
        self.peak_memory_bytes = raylit::budget::peak_resident_bytes();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        let json = serde_json::to_vec_pretty(&self).map_err(|e| e.to_string())?;
        raylit::output::atomic::write(path, &json).map_err(|e| format!("{}: {e}", path.display()))
    }
}
