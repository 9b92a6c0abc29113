//! Names for files that must not replace one already there: a recording made by a
//! server that restarts, a clip kept for an alert.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The UTC time as `YYYYMMDDTHHMMSSZ` (ISO 8601's basic form: sorts as it reads,
/// and has no `:` for file systems that refuse one).
pub fn utc_stamp(at: SystemTime) -> String {
    let secs = at.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rest) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rest / 3600,
        rest % 3600 / 60,
        rest % 60
    )
}

/// The calendar date of a day count from 1970-01-01 (proleptic Gregorian).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// `path` if nothing is there, else the same name with the UTC time of `at` before
/// its extension (`drive.mcap` → `drive-20261222T093000Z.mcap`), and a count after
/// it when even that is taken.
pub fn fresh_path(path: &Path, at: SystemTime) -> PathBuf {
    if !path.exists() {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let stamp = utc_stamp(at);
    let named = |n: u32| {
        let count = if n == 0 { String::new() } else { format!("-{n}") };
        path.with_file_name(format!("{stem}-{stamp}{count}{ext}"))
    };
    (0..).map(named).find(|p| !p.exists()).unwrap_or_else(|| named(0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn utc_stamps_match_known_dates() {
        assert_eq!(utc_stamp(UNIX_EPOCH), "19700101T000000Z");
        // 2026-12-22 09:30:05 UTC.
        let t = UNIX_EPOCH + Duration::from_secs(1_797_931_805);
        assert_eq!(utc_stamp(t), "20261222T093005Z");
        // A leap day.
        let t = UNIX_EPOCH + Duration::from_secs(951_782_400);
        assert_eq!(utc_stamp(t), "20000229T000000Z");
    }

    #[test]
    fn a_taken_name_gets_the_time_and_then_a_count() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("drive.mcap");
        let at = UNIX_EPOCH + Duration::from_secs(1_797_931_805);
        assert_eq!(fresh_path(&path, at), path);
        std::fs::write(&path, b"kept").unwrap();
        let second = fresh_path(&path, at);
        assert_eq!(second, dir.path().join("drive-20261222T093005Z.mcap"));
        std::fs::write(&second, b"kept too").unwrap();
        assert_eq!(fresh_path(&path, at), dir.path().join("drive-20261222T093005Z-1.mcap"));
    }
}
