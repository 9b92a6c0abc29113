//! Annotated still images written into an output folder.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::{draw_frame, FrameResult, Sink};
use crate::error::{Error, Result};
use crate::frame::Frame;

/// Annotated images written into a folder, named after their inputs.
pub struct AnnotatedImages {
    dir: PathBuf,
    used: HashSet<PathBuf>,
    /// Files written so far.
    pub written: Vec<PathBuf>,
}

impl AnnotatedImages {
    /// Writes into `dir`, created when missing.
    pub fn new(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        Ok(AnnotatedImages {
            dir: dir.to_path_buf(),
            used: HashSet::new(),
            written: Vec::new(),
        })
    }

    /// `<dir>/<stem>.<ext>`, keeping the input's format; a repeated name gets `-2`, `-3`, ...
    fn output_path(&mut self, source: &str) -> PathBuf {
        let src = Path::new(source);
        let stem = src.file_stem().and_then(|s| s.to_str()).unwrap_or("frame");
        let ext = match src.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase) {
            Some(e) if e == "jpg" || e == "jpeg" => "jpg",
            _ => "png",
        };
        let mut path = self.dir.join(format!("{stem}.{ext}"));
        let mut n = 2;
        while self.used.contains(&path) {
            path = self.dir.join(format!("{stem}-{n}.{ext}"));
            n += 1;
        }
        self.used.insert(path.clone());
        path
    }
}

impl Sink for AnnotatedImages {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        let mut image = frame.image.rgb().clone();
        draw_frame(&mut image, result);
        let path = self.output_path(&frame.source);
        image.save(&path).map_err(|e| Error::Output {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        self.written.push(path);
        Ok(())
    }
}
