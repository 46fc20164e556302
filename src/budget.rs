//! The memory budget: the most memory that sizes declared by a file or a flag may ask for. Those
//! sizes are checked against it before anything is allocated, so that a small file claiming a huge
//! image (or a flag asking for a huge frame) is an error that names what asked, not an abort.
//!
//! What is budgeted: buffer files (their size before they are read), the decoded size of
//! compressed buffer views, sparse accessors without a buffer view (their count), decoded textures
//! (dimensions read from the image header, before decoding; the decoder's own allocation limit is
//! set from what is left), and the frame a render asks for (`width × height` ×
//! [`FRAME_BYTES_PER_PIXEL`], checked before the scene is loaded). Meshes, animations and the
//! scene graph are built from data inside those buffers or the JSON, so their memory grows with the
//! file's size (a few hundred bytes per triangle at most), not with a count the file only declares;
//! it is not charged.
//!
//! ```
//! use raylit::budget::{parse_size, MemoryBudget};
//! assert_eq!(parse_size("1.5G").unwrap(), 3 << 29);
//! let mut budget = MemoryBudget::new(1 << 20);
//! assert!(budget.charge(1 << 19).is_ok());
//! assert!(budget.charge(1 << 20).is_err());
//! assert_eq!(budget.used(), 1 << 19);
//! ```

/// Bytes a rendered frame takes per pixel at most, whatever the samples per pixel: the film, each
/// pixel's first hit and shadow mask, the tiles' results before they are resolved, and the encoded
/// image. `tests/programs/memory.rs` measures it (peak resident memory at two frame sizes).
pub const FRAME_BYTES_PER_PIXEL: u64 = 96;

/// Share of physical memory the default budget is.
pub const DEFAULT_SHARE: f64 = 0.5;
/// The default budget where physical memory cannot be read.
pub const FALLBACK_BYTES: u64 = 8 << 30;

/// Bytes a budget has left, and what it has handed out.
#[derive(Clone, Debug)]
pub struct MemoryBudget {
    limit: u64,
    used: u64,
}

/// A request the budget cannot grant: `requested` bytes with `used` of `limit` already taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OverBudget {
    pub requested: u64,
    pub used: u64,
    pub limit: u64,
}

impl std::fmt::Display for OverBudget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "needs {}", human(self.requested))?;
        if self.used > 0 {
            write!(f, " more, {} already taken,", human(self.used))?;
        }
        write!(f, " over the memory budget of {} (--max-memory)", human(self.limit))
    }
}

impl MemoryBudget {
    pub fn new(limit: u64) -> Self {
        Self { limit, used: 0 }
    }

    /// `limit`, or [`default_limit`] for `None`.
    pub fn with_limit(limit: Option<u64>) -> Self {
        Self::new(limit.unwrap_or_else(default_limit))
    }

    pub fn limit(&self) -> u64 {
        self.limit
    }

    pub fn used(&self) -> u64 {
        self.used
    }

    /// Bytes not yet handed out.
    pub fn left(&self) -> u64 {
        self.limit.saturating_sub(self.used)
    }

    /// Whether `bytes` more fit, without taking them.
    pub fn check(&self, bytes: u64) -> Result<(), OverBudget> {
        if bytes <= self.left() {
            Ok(())
        } else {
            Err(OverBudget { requested: bytes, used: self.used, limit: self.limit })
        }
    }

    /// Takes `bytes`, or refuses and takes nothing.
    pub fn charge(&mut self, bytes: u64) -> Result<(), OverBudget> {
        self.check(bytes)?;
        self.used += bytes;
        Ok(())
    }
}

/// [`DEFAULT_SHARE`] of this machine's physical memory, or [`FALLBACK_BYTES`] where it cannot be read.
pub fn default_limit() -> u64 {
    physical_memory().map_or(FALLBACK_BYTES, |m| (m as f64 * DEFAULT_SHARE) as u64)
}

/// Physical memory in bytes, where the system says.
pub fn physical_memory() -> Option<u64> {
    #[cfg(unix)]
    {
        // SAFETY: sysconf has no preconditions; a negative result means "unknown".
        let (pages, page) = unsafe { (libc::sysconf(libc::_SC_PHYS_PAGES), libc::sysconf(libc::_SC_PAGESIZE)) };
        (pages > 0 && page > 0).then(|| pages as u64 * page as u64)
    }
    #[cfg(not(unix))]
    None
}

/// A size in bytes: a number with an optional binary suffix `K`, `M`, `G`, `T` (powers of 1024;
/// `KiB`/`KB` forms too), e.g. `512M`, `1.5G`, `1000000`.
pub fn parse_size(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let digits = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (number, unit) = t.split_at(digits);
    let value: f64 = number.parse().map_err(|_| format!("'{text}' is not a size (e.g. 512M, 8G)"))?;
    let shift = match unit.trim().to_ascii_uppercase().trim_end_matches("IB").trim_end_matches('B') {
        "" => 0,
        "K" => 10,
        "M" => 20,
        "G" => 30,
        "T" => 40,
        _ => return Err(format!("'{text}': unknown unit '{unit}' (use K, M, G or T)")),
    };
    let bytes = value * (1u64 << shift) as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("'{text}' is not a size of at least 1 byte"));
    }
    Ok(bytes as u64)
}

/// An allocation the system refused: `bytes` could not be reserved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AllocationRefused {
    pub bytes: u64,
}

impl std::fmt::Display for AllocationRefused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "could not allocate {}", human(self.bytes))
    }
}

/// `items` in a vector whose room for `len` of them is reserved first, fallibly: a size the input
/// declares that this process cannot hold is an error instead of the end of the process. The budget
/// refuses what it knows to be too large before this is reached; this catches what the system
/// refuses beyond it (address space, a container's limit). Items past `len` grow the vector as usual.
pub fn try_collect<T>(items: impl IntoIterator<Item = T>, len: usize) -> Result<Vec<T>, AllocationRefused> {
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| AllocationRefused { bytes: (len as u64).saturating_mul(std::mem::size_of::<T>() as u64) })?;
    v.extend(items);
    Ok(v)
}

/// The process's peak resident memory (`VmHWM` of /proc/self/status), where the system reports it.
pub fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kib * 1024)
}

/// `bytes` for people: `1.5 GiB`, `300.0 MiB`, `12 B`.
pub fn human(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["KiB", "MiB", "GiB", "TiB", "PiB"];
    if bytes < 1024 {
        return format!("{bytes} B");
    }
    let mut v = bytes as f64 / 1024.0;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    format!("{v:.1} {}", UNITS[unit])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_units_and_bad_ones_are_refused() {
        assert_eq!(parse_size("1000000").unwrap(), 1_000_000);
        assert_eq!(parse_size("512M").unwrap(), 512 << 20);
        assert_eq!(parse_size("512MiB").unwrap(), 512 << 20);
        assert_eq!(parse_size("8g").unwrap(), 8 << 30);
        assert_eq!(parse_size("2 TB").unwrap(), 2 << 40);
        for bad in ["", "G", "-1G", "0", "1X", "1.2.3M", "1e3"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn an_impossible_reservation_is_an_error_not_an_abort() {
        let refused = try_collect(std::iter::empty::<[f32; 3]>(), usize::MAX / 4).unwrap_err();
        assert_eq!(refused.bytes, u64::MAX);
        assert!(refused.to_string().starts_with("could not allocate "));
        assert_eq!(try_collect(0..5u32, 5).unwrap(), vec![0, 1, 2, 3, 4]);
        assert_eq!(try_collect(0..5u32, 2).unwrap().len(), 5);
    }

    #[test]
    fn a_refused_charge_takes_nothing() {
        let mut b = MemoryBudget::new(100);
        b.charge(60).unwrap();
        assert_eq!(b.charge(41), Err(OverBudget { requested: 41, used: 60, limit: 100 }));
        assert_eq!(b.used(), 60);
        b.charge(40).unwrap();
        assert_eq!(b.left(), 0);
        assert!(default_limit() > 0);
        assert_eq!(human(3 << 29), "1.5 GiB");
    }
}
