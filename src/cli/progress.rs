//! Progress reporting of the commands that run long: a bar on stderr (indicatif) when stderr is a
//! terminal, nothing drawn otherwise; for sequences also one JSON line per finished frame on stdout
//! when stdout is not a terminal (a pipe, a log file: what a render farm collects). The library
//! reports through callbacks ([`raylit::sequence::render_sequence`]'s `on_frame`,
//! [`raylit::bake::bake_to_dir_with_progress`]'s `progress`); only this module draws.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use raylit::sequence::FrameOutcome;

/// A bar on stderr with `total` steps, drawn only when stderr is a terminal. `template` is
/// indicatif's (`{bar}`, `{pos}`, `{len}`, `{percent}`, `{eta}`, ...) with `keys` added.
pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    pub fn new(total: u64, template: &str, keys: Vec<(&'static str, Key)>) -> Self {
        if !std::io::stderr().is_terminal() {
            return Self { bar: ProgressBar::hidden() };
        }
        let mut style = ProgressStyle::with_template(template).expect("the templates here are valid").progress_chars("#-");
        for (name, key) in keys {
            style = style.with_key(name, move |s: &ProgressState, w: &mut dyn std::fmt::Write| key(s, w));
        }
        Self { bar: ProgressBar::new(total).with_style(style) }
    }

    /// Whether the bar is drawn (stderr is a terminal).
    pub fn drawn(&self) -> bool {
        !self.bar.is_hidden()
    }

    pub fn set(&self, position: u64, total: u64) {
        self.bar.set_length(total);
        self.bar.set_position(position);
    }

    pub fn inc(&self) {
        self.bar.inc(1);
    }

    /// Prints `line` on stderr, above the bar when one is drawn.
    pub fn eprintln(&self, line: &str) {
        self.bar.suspend(|| eprintln!("{line}"));
    }

    /// Leaves the bar as it is, on its own line (a bar that never got a length is cleared).
    pub fn finish(&self) {
        if self.drawn() && self.bar.length().is_some_and(|n| n > 0) {
            self.bar.abandon();
            eprintln!();
        } else {
            self.bar.finish_and_clear();
        }
    }
}

/// A template key: writes its value from the bar's state.
pub type Key = Arc<dyn Fn(&ProgressState, &mut dyn std::fmt::Write) + Send + Sync>;

/// The bake's bar: sample points lit of `samples`, over `entities` entities.
pub fn bake_bar(samples: u64, entities: usize) -> Bar {
    Bar::new(samples, &format!("baking {entities} entities [{{bar:30}}] {{percent:>3}}%  {{eta}} left"), Vec::new())
}

/// Per-frame reporting of a sequence: the bar (frames done of all, frames rendered per second and
/// the time left at that rate), the `--stats` line per frame on stderr, and the JSON line per frame
/// on stdout when stdout is not a terminal (otherwise `wrote FILE` when no bar is drawn).
pub struct FrameProgress {
    bar: Bar,
    /// Frames rendered (not skipped), read by the bar's keys.
    rendered: Arc<AtomicU64>,
    json: bool,
    stats: bool,
}

impl FrameProgress {
    pub fn new(total: usize, stats: bool) -> Self {
        let rendered = Arc::new(AtomicU64::new(0));
        let rate = {
            let rendered = rendered.clone();
            move |s: &ProgressState| {
                let elapsed = s.elapsed().as_secs_f64();
                if elapsed > 0.0 { rendered.load(Ordering::Relaxed) as f64 / elapsed } else { 0.0 }
            }
        };
        let rate_key: Key = {
            let rate = rate.clone();
            Arc::new(move |s, w| {
                let _ = write!(w, "{:.2} frames/s", rate(s));
            })
        };
        let left_key: Key = Arc::new(move |s, w| {
            let r = rate(s);
            let left = s.len().unwrap_or(0).saturating_sub(s.pos());
            let _ = if r > 0.0 { write!(w, "{:.0} s left", left as f64 / r) } else { write!(w, "-") };
        });
        let bar = Bar::new(total as u64, "[{bar:30}] {pos}/{len} frames  {rate}  {left}", vec![("rate", rate_key), ("left", left_key)]);
        Self { bar, rendered, json: !std::io::stdout().is_terminal(), stats }
    }

    /// Reports the start of the run: a `started` JSON line (when stdout is not a terminal) with the
    /// frames to render, the shard, the frame rate, whether the clip loops and the worker threads.
    pub fn started(&self, frames: &[u32], shard: Option<raylit::shard::Shard>, fps: f64, looped: bool, threads: usize) {
        if self.json {
            let line = serde_json::json!({
                "status": "started", "frames": frames.len(), "first": frames.first(), "last": frames.last(),
                "shard": shard.map(|s| s.to_string()), "fps": fps, "loop": looped, "threads": threads, "pid": std::process::id(),
            });
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{line}");
            let _ = out.flush();
        }
    }

    /// Reports one finished (written, skipped or failed) frame.
    pub fn frame(&mut self, outcome: &FrameOutcome) {
        let line = match outcome {
            FrameOutcome::Written(r) => {
                self.rendered.fetch_add(1, Ordering::Relaxed);
                let t = &r.stats.times;
                if self.stats {
                    self.bar.eprintln(&format!(
                        "frame {} t={:.4} s: animation {:.2} ms | skin/morph {:.2} ms ({} meshes) | bvh {:.2} ms | trace {:.2} ms | write {:.2} ms | {} rays",
                        r.frame, r.time, ms(t.animation), ms(t.deform), r.stats.deform.deformed, ms(t.bvh), ms(t.trace), ms(r.write), r.rays
                    ));
                }
                serde_json::json!({
                    "frame": r.frame, "file": r.path.display().to_string(), "status": "written",
                    "seconds": r.seconds, "rays": r.rays, "time": r.time,
                    "animation_ms": ms(t.animation), "deform_ms": ms(t.deform), "bvh_ms": ms(t.bvh),
                    "trace_ms": ms(t.trace), "write_ms": ms(r.write),
                    "blas_builds": r.stats.counters.blas_builds, "blas_refits": r.stats.counters.blas_refits,
                    "tlas_builds": r.stats.counters.tlas_builds,
                })
            }
            FrameOutcome::Skipped { frame, path } => {
                serde_json::json!({"frame": frame, "file": path.display().to_string(), "status": "skipped"})
            }
            FrameOutcome::Failed { frame, path, error } => {
                self.bar.eprintln(&format!("raylit: frame {frame} ({}): {error}", path.display()));
                serde_json::json!({"frame": frame, "file": path.display().to_string(), "status": "failed", "error": error})
            }
        };
        if self.json {
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{line}");
            let _ = out.flush();
        } else if !self.bar.drawn() {
            if let FrameOutcome::Written(r) = outcome {
                println!("wrote {}", r.path.display());
            }
        }
        self.bar.inc();
    }

    pub fn finish(&self) {
        self.bar.finish();
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
