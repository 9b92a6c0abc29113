//! Still images read with the `image` crate.

use std::path::PathBuf;

use super::{Frame, FrameSource, SourceKind};
use crate::error::{Error, Result};

/// A list of image files, one frame each.
pub struct ImageFiles {
    paths: Vec<PathBuf>,
    next: usize,
}

impl ImageFiles {
    pub fn new(paths: Vec<PathBuf>) -> Self {
        ImageFiles { paths, next: 0 }
    }
}

impl FrameSource for ImageFiles {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let Some(path) = self.paths.get(self.next).cloned() else {
            return Ok(None);
        };
        self.next += 1;
        let bytes = std::fs::read(&path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::NotFound { path: path.clone() },
            _ => Error::io(&path, e),
        })?;
        let image = image::load_from_memory(&bytes)
            .map_err(|e| Error::Image {
                path: path.clone(),
                reason: e.to_string(),
            })?
            .to_rgb8();
        Ok(Some(Frame {
            image,
            source: path.display().to_string(),
            index: 0,
            ts_ms: 0.0,
            kind: SourceKind::Image,
        }))
    }

    fn len_hint(&self) -> Option<u64> {
        Some((self.paths.len() - self.next) as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corrupt_image_is_an_error_and_the_next_one_still_loads() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.png");
        let good = dir.path().join("good.png");
        std::fs::write(&bad, b"not a png").unwrap();
        image::RgbImage::new(4, 3).save(&good).unwrap();
        let mut src = ImageFiles::new(vec![bad.clone(), good]);
        let err = src.next_frame().unwrap_err().to_string();
        assert!(err.contains("bad.png") && err.contains("not a readable image"), "{err}");
        let frame = src.next_frame().unwrap().unwrap();
        assert_eq!((frame.width(), frame.height()), (4, 3));
        assert!(src.next_frame().unwrap().is_none());
    }
}
