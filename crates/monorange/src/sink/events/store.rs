//! The event clips in a folder: their names, the list a server shows, and the size
//! cap that removes the oldest first, as a dashcam's loop recording does.

use std::path::{Path, PathBuf};

use serde::Serialize;

/// The files a clip is made of, after its name: the video, its sidecar, its thumbnail.
pub const CLIP_EXTENSIONS: [&str; 3] = ["mp4", "json", "jpg"];

/// One clip in an events folder; `GET /v1/clips` lists these.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ClipInfo {
    /// The video's file name, `<UTC time>-<kind>-<track or side>.mp4`.
    pub name: String,
    /// `headway`, `forward_collision` or `lane_departure`.
    pub kind: String,
    /// When the alert started, UTC, `YYYYMMDDTHHMMSSZ`.
    pub utc: String,
    /// The video's size, bytes.
    pub bytes: u64,
    /// The sidecar's file name (the alert, the track's series), when there is one.
    pub sidecar: Option<String>,
    /// The thumbnail's file name, when there is one.
    pub thumbnail: Option<String>,
}

/// Whether `stem` is a clip's: a UTC stamp, then a dash and the alert's kind.
fn clip_stem(stem: &str) -> Option<(&str, &str)> {
    let (stamp, rest) = (stem.get(..16)?, stem.get(16..)?);
    let b = stamp.as_bytes();
    let stamped = b[..8].iter().all(u8::is_ascii_digit)
        && b[8] == b'T'
        && b[9..15].iter().all(u8::is_ascii_digit)
        && b[15] == b'Z';
    let kind = rest.strip_prefix('-')?.split('-').next()?;
    (stamped && !kind.is_empty()).then_some((stamp, kind))
}

/// A file name a client may ask for: one of a clip's files, no folder, no hidden
/// or partial file.
pub fn is_clip_file_name(name: &str) -> bool {
    let Some((stem, ext)) = name.rsplit_once('.') else {
        return false;
    };
    name.bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_' || b == b'.')
        && CLIP_EXTENSIONS.contains(&ext)
        && !stem.contains('.')
        && clip_stem(stem).is_some()
}

/// The clips in `dir`, newest first; an unreadable folder is an empty list.
pub fn list_clips(dir: &Path) -> Vec<ClipInfo> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let names: Vec<String> = entries
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| is_clip_file_name(n))
        .collect();
    let mut clips: Vec<(ClipInfo, Option<std::time::SystemTime>)> = names
        .iter()
        .filter_map(|name| {
            let stem = name.strip_suffix(".mp4")?;
            let (utc, kind) = clip_stem(stem)?;
            let other = |ext: &str| {
                let n = format!("{stem}.{ext}");
                names.contains(&n).then_some(n)
            };
            let meta = std::fs::metadata(dir.join(name)).ok();
            let info = ClipInfo {
                name: name.clone(),
                kind: kind.to_string(),
                utc: utc.to_string(),
                bytes: meta.as_ref().map_or(0, std::fs::Metadata::len),
                sidecar: other("json"),
                thumbnail: other("jpg"),
            };
            Some((info, meta.and_then(|m| m.modified().ok())))
        })
        .collect();
    // By the stamp, then by when written: clips of the same second (`-2`, `-3`)
    // in the order they were made.
    clips.sort_by(|(a, at), (b, bt)| (&b.utc, bt, &b.name).cmp(&(&a.utc, at, &a.name)));
    clips.into_iter().map(|(c, _)| c).collect()
}

/// Removes the oldest clips (each with its sidecar and thumbnail) until the clips
/// in `dir` take at most `max_bytes`; `keep`, the clip just written, stays whatever
/// its size. The files removed come back.
pub fn enforce_cap(dir: &Path, max_bytes: u64, keep: &str) -> std::io::Result<Vec<PathBuf>> {
    let clips = list_clips(dir);
    let size_of = |name: &Option<String>| {
        name.as_ref()
            .and_then(|n| std::fs::metadata(dir.join(n)).ok())
            .map_or(0, |m| m.len())
    };
    let mut total: u64 = clips
        .iter()
        .map(|c| c.bytes + size_of(&c.sidecar) + size_of(&c.thumbnail))
        .sum();
    let mut removed = Vec::new();
    // Oldest first: the list is newest first.
    for clip in clips.iter().rev() {
        if total <= max_bytes {
            break;
        }
        if clip.name == keep {
            continue;
        }
        for name in [Some(clip.name.clone()), clip.sidecar.clone(), clip.thumbnail.clone()]
            .into_iter()
            .flatten()
        {
            let path = dir.join(&name);
            let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
            std::fs::remove_file(&path)?;
            total = total.saturating_sub(bytes);
            removed.push(path);
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_clips_own_files_are_names_a_client_may_ask_for() {
        for good in [
            "20261222T093000Z-headway-track3.mp4",
            "20261222T093000Z-lane_departure-left.json",
            "20261222T093000Z-forward_collision-track12-2.jpg",
        ] {
            assert!(is_clip_file_name(good), "{good}");
        }
        for bad in [
            "../20261222T093000Z-headway-track3.mp4",
            "20261222T093000Z-headway-track3.mp4.part",
            "20261222T093000Z-headway-track3.toml",
            ".20261222T093000Z-headway.mp4",
            "2026122T093000Z-headway.mp4",
            "20261222T093000Z.mp4",
            "20261222T093000Z-headway/x.mp4",
            "run.mp4",
        ] {
            assert!(!is_clip_file_name(bad), "{bad}");
        }
    }

    #[test]
    fn the_cap_removes_the_oldest_clips_with_their_files_and_keeps_the_newest() {
        let dir = tempfile::tempdir().unwrap();
        let put = |name: &str, bytes: usize| std::fs::write(dir.path().join(name), vec![0u8; bytes]).unwrap();
        for (i, stamp) in ["20261222T090000Z", "20261222T090100Z", "20261222T090200Z"]
            .iter()
            .enumerate()
        {
            put(&format!("{stamp}-headway-track{i}.mp4"), 1000);
            put(&format!("{stamp}-headway-track{i}.json"), 100);
            put(&format!("{stamp}-headway-track{i}.jpg"), 100);
        }
        put("notes.txt", 5000);
        let listed = list_clips(dir.path());
        assert_eq!(listed.len(), 3);
        assert_eq!(listed[0].name, "20261222T090200Z-headway-track2.mp4", "newest first");
        assert_eq!(
            listed[0].sidecar.as_deref(),
            Some("20261222T090200Z-headway-track2.json")
        );
        let removed = enforce_cap(dir.path(), 2500, "20261222T090200Z-headway-track2.mp4").unwrap();
        assert_eq!(removed.len(), 3, "{removed:?}");
        let left: Vec<String> = list_clips(dir.path()).into_iter().map(|c| c.name).collect();
        assert_eq!(
            left,
            [
                "20261222T090200Z-headway-track2.mp4",
                "20261222T090100Z-headway-track1.mp4"
            ]
        );
        assert!(dir.path().join("notes.txt").exists(), "not a clip: left alone");
        // A cap below the newest clip keeps that one alone.
        enforce_cap(dir.path(), 10, "20261222T090200Z-headway-track2.mp4").unwrap();
        assert_eq!(list_clips(dir.path()).len(), 1);
    }
}
