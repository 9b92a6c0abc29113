//! One model at every input size a run asks for. A model with dynamic height and
//! width runs at any size as it is; a static export is rewritten for each new size
//! (see [`super::resize`]), the rewrite kept on disk so a second start reuses it; a
//! model the rewrite does not understand runs at its own size, with a note saying so.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use super::{head, resize};
use super::{Backend, ModelInfo, Tensor};
use crate::error::{Error, Result};

/// Loads one file on the chosen runtime.
pub type Loader = Box<dyn Fn(&Path) -> Result<Box<dyn Backend>> + Send>;

/// Sizes kept loaded, most recently used last: enough for the frame shapes of one
/// run and for every fixed shape (`fixed:640`, a server's), bounded for a folder of
/// photos of every shape.
const MAX_LOADED_SIZES: usize = 3;

enum Sizes {
    /// The runtime takes any size.
    Dynamic,
    /// Rewritten per size from the model file, whose bytes hash to `model_hash`.
    /// The bytes are read again for each new size rather than kept for the run.
    Rewrite {
        model_hash: u64,
        cache_dir: Option<PathBuf>,
    },
    /// Its own size only.
    Own,
}

/// A backend per network input size: the model rewritten for each size a frame asks for, loaded once.
pub struct SizedBackend {
    info: ModelInfo,
    model: PathBuf,
    sizes: Sizes,
    loader: Loader,
    /// Loaded sizes, most recently used last. Dynamic models and models of one size
    /// have exactly one entry.
    loaded: Vec<((usize, usize), Box<dyn Backend>)>,
    /// The model's own size was loaded to read the model and has not been used.
    own_unused: bool,
    /// Sizes of the inferences started and not yet finished, oldest first.
    running: VecDeque<(usize, usize)>,
    note: Option<String>,
}

impl SizedBackend {
    /// Loads `model` at its own size (so that a model or runtime that does not load
    /// fails now), and finds out whether it can run at others. Rewritten copies go
    /// to `cache_dir` when there is one.
    pub fn load(model: &Path, loader: Loader, cache_dir: Option<PathBuf>) -> Result<SizedBackend> {
        let own = loader(model)?;
        let info = own.model_info().clone();
        let own_hw = info.input_hw();
        let (sizes, note) = if own.resizable() {
            (Sizes::Dynamic, None)
        } else {
            let bytes = std::fs::read(model).map_err(|e| Error::io(model, e))?;
            let (h, w) = own_hw;
            // A trial rewrite at the model's own size finds what it does not understand.
            match resize::resize(&bytes, h, w) {
                Ok(_) => (
                    Sizes::Rewrite {
                        model_hash: fnv1a(&bytes),
                        cache_dir,
                    },
                    None,
                ),
                Err(why) => (
                    Sizes::Own,
                    Some(format!(
                        "{} runs at its own input size {h}x{w} only: {why}; export it with dynamic=True \
                         for fitted sizes",
                        model.display()
                    )),
                ),
            }
        };
        Ok(SizedBackend {
            info,
            model: model.to_path_buf(),
            sizes,
            loader,
            loaded: vec![(own_hw, own)],
            own_unused: true,
            running: VecDeque::new(),
            note,
        })
    }

    /// The backend for inputs of `hw`, loaded (and the model rewritten) on first use.
    fn at(&mut self, hw: (usize, usize)) -> Result<&mut Box<dyn Backend>> {
        let own_hw = self.info.input_hw();
        let Sizes::Rewrite { model_hash, cache_dir } = &self.sizes else {
            return Ok(&mut self.loaded[0].1);
        };
        if let Some(i) = self.loaded.iter().position(|(s, _)| *s == hw) {
            let entry = self.loaded.remove(i);
            self.loaded.push(entry);
        } else {
            // Room is made before the new size compiles, not after: two compiled
            // models at once were the run's peak memory. The own size, loaded only to
            // read the model, goes once another is used.
            if std::mem::take(&mut self.own_unused) && !self.running.contains(&own_hw) {
                self.loaded.retain(|(s, _)| *s != own_hw);
            }
            if self.loaded.len() >= MAX_LOADED_SIZES {
                // Only a size with nothing in flight may go.
                if let Some(i) = self.loaded.iter().position(|(s, _)| !self.running.contains(s)) {
                    self.loaded.remove(i);
                }
            }
            let backend = if hw == own_hw {
                (self.loader)(&self.model)?
            } else {
                load_size(&self.model, *model_hash, cache_dir.as_deref(), hw, &self.loader)?
            };
            self.loaded.push((hw, backend));
        }
        if hw == own_hw {
            self.own_unused = false;
        }
        let last = self.loaded.len() - 1;
        Ok(&mut self.loaded[last].1)
    }
}

/// The model rewritten for `hw` (or its cached rewrite), loaded.
fn load_size(
    model: &Path,
    model_hash: u64,
    cache_dir: Option<&Path>,
    (h, w): (usize, usize),
    loader: &Loader,
) -> Result<Box<dyn Backend>> {
    let refuse = |reason: String| Error::Model {
        path: model.to_path_buf(),
        reason: format!("cannot run it at {h}x{w}: {reason}; choose another size with detector.imgsz"),
    };
    let file = resized_file(model, model_hash, (h, w), cache_dir);
    let cut_file = file.with_extension(head::file_extension());
    let mut rewritten = None;
    if !file.exists() {
        let model_bytes = std::fs::read(model).map_err(|e| refuse(format!("cannot read it again ({e})")))?;
        // A rewrite named by the old bytes must not hold the new ones.
        if fnv1a(&model_bytes) != model_hash {
            return Err(refuse("the file changed during this run".into()));
        }
        let bytes = resize::resize(&model_bytes, h, w).map_err(refuse)?;
        write_atomically(&file, &bytes).map_err(|e| refuse(format!("cannot write {} ({e})", file.display())))?;
        rewritten = Some(bytes);
    }
    if !cut_file.exists() {
        // The rewrite with its head cut, decoded for candidates only (see
        // `head`); a head this does not recognise keeps the export's decoding.
        let bytes = match rewritten {
            Some(bytes) => bytes,
            None => std::fs::read(&file).map_err(|e| refuse(format!("cannot read {} ({e})", file.display())))?,
        };
        if let Ok(cut) = head::cut(&bytes) {
            write_atomically(&cut_file, &cut)
                .map_err(|e| refuse(format!("cannot write {} ({e})", cut_file.display())))?;
        }
    }
    loader(if cut_file.exists() { &cut_file } else { &file })
}

/// Where the rewrite of `model` for `hw` lives: named by the model and a hash of its
/// bytes, so that an edited model never meets a stale copy.
fn resized_file(model: &Path, model_hash: u64, (h, w): (usize, usize), cache_dir: Option<&Path>) -> PathBuf {
    let stem = model.file_stem().and_then(|s| s.to_str()).unwrap_or("model");
    let dir = cache_dir.map_or_else(std::env::temp_dir, Path::to_path_buf);
    dir.join(format!("{stem}-{model_hash:016x}-{h}x{w}.onnx"))
}

/// FNV-1a: stable across builds and platforms, unlike std's hasher.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Another process may be writing the same file: write beside it, then rename.
fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = path.with_extension(format!("{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

impl Backend for SizedBackend {
    fn name(&self) -> &str {
        self.loaded.first().map_or("none", |(_, b)| b.name())
    }

    fn model_info(&self) -> &ModelInfo {
        &self.info
    }

    fn resizable(&self) -> bool {
        !matches!(self.sizes, Sizes::Own)
    }

    fn note(&self) -> Option<&str> {
        self.note.as_deref()
    }

    fn infer_at(&mut self, input: &[f32], hw: (usize, usize), output: &mut Tensor) -> Result<()> {
        self.at(hw)?.infer_at(input, hw, output)
    }

    fn max_in_flight(&self) -> usize {
        self.loaded.first().map_or(1, |(_, b)| b.max_in_flight())
    }

    fn start(&mut self, input: &[f32], hw: (usize, usize)) -> Result<()> {
        self.at(hw)?.start(input, hw)?;
        self.running.push_back(hw);
        Ok(())
    }

    fn finish(&mut self, output: &mut Tensor) -> Result<()> {
        let hw = self
            .running
            .pop_front()
            .ok_or_else(|| Error::Inference("no inference is running".into()))?;
        self.at(hw)?.finish(output)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    #[test]
    fn cache_names_change_with_the_bytes_and_the_size() {
        let dir = Path::new("/cache");
        let a = resized_file(Path::new("m/yolo.onnx"), fnv1a(b"one"), (384, 640), Some(dir));
        let b = resized_file(Path::new("m/yolo.onnx"), fnv1a(b"two"), (384, 640), Some(dir));
        let c = resized_file(Path::new("m/yolo.onnx"), fnv1a(b"one"), (224, 640), Some(dir));
        assert!(a.starts_with(dir) && a.to_string_lossy().ends_with("-384x640.onnx"));
        assert!(a != b && a != c);
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    }

    /// A backend that counts how many of its kind are alive.
    struct Counted {
        info: ModelInfo,
        alive: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    }

    impl Drop for Counted {
        fn drop(&mut self) {
            self.alive.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
        }
    }

    impl Backend for Counted {
        fn name(&self) -> &str {
            "counted"
        }
        fn model_info(&self) -> &ModelInfo {
            &self.info
        }
        fn infer_at(&mut self, _: &[f32], _: (usize, usize), _: &mut Tensor) -> Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_size_loaded_only_to_read_the_model_goes_before_the_next_loads() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::{Arc, Mutex};
        let cache = tempfile::tempdir().unwrap();
        let (model, bytes) = (Path::new("m/yolo.onnx"), b"model bytes".to_vec());
        // A rewrite already cached, so that loading 384x640 only calls the loader.
        let rewrite = resized_file(model, fnv1a(&bytes), (384, 640), Some(cache.path()));
        std::fs::write(&rewrite, b"a rewrite").unwrap();
        std::fs::write(rewrite.with_extension(head::file_extension()), b"a cut").unwrap();
        let info = ModelInfo::from_declared(&[1, 3, 640, 640], &[1, 84, 8400], HashMap::new()).unwrap();
        let alive = Arc::new(AtomicUsize::new(0));
        let alive_at_loads = Arc::new(Mutex::new(Vec::new()));
        let loader: Loader = {
            let (alive, at_loads, info) = (alive.clone(), alive_at_loads.clone(), info.clone());
            Box::new(move |_: &Path| {
                // Compiled models are large: how many exist while another compiles.
                at_loads.lock().unwrap().push(alive.fetch_add(1, Ordering::SeqCst));
                Ok(Box::new(Counted {
                    info: info.clone(),
                    alive: alive.clone(),
                }) as Box<dyn Backend>)
            })
        };
        let own = loader(model).unwrap();
        let mut sized = SizedBackend {
            info,
            model: model.to_path_buf(),
            sizes: Sizes::Rewrite {
                model_hash: fnv1a(&bytes),
                cache_dir: Some(cache.path().to_path_buf()),
            },
            loader,
            loaded: vec![((640, 640), own)],
            own_unused: true,
            running: VecDeque::new(),
            note: None,
        };
        let mut out = Tensor::default();
        sized.infer_at(&[], (384, 640), &mut out).unwrap();
        assert_eq!(*alive_at_loads.lock().unwrap(), vec![0, 0]);
        assert_eq!(alive.load(Ordering::SeqCst), 1);
    }

    #[test]
    fn a_cut_cached_by_another_version_is_not_loaded() {
        let cache = tempfile::tempdir().unwrap();
        let (model, bytes) = (Path::new("m/yolo.onnx"), b"not a model".as_slice());
        let rewrite = resized_file(model, fnv1a(bytes), (384, 640), Some(cache.path()));
        std::fs::write(&rewrite, b"a rewrite").unwrap();
        // The name cuts had before their version was part of it.
        std::fs::write(rewrite.with_extension("head.onnx"), b"a stale cut").unwrap();
        let loader: Loader = Box::new(|path: &Path| {
            Err(Error::Inference(format!(
                "loaded {}",
                std::fs::read_to_string(path).unwrap()
            )))
        });
        let err = load_size(model, fnv1a(bytes), Some(cache.path()), (384, 640), &loader)
            .err()
            .unwrap();
        // These bytes have no head to cut, so the rewrite itself is what runs.
        assert!(err.to_string().contains("loaded a rewrite"), "{err}");
    }

    #[test]
    fn a_model_edited_during_the_run_is_not_rewritten_under_its_old_name() {
        let dir = tempfile::tempdir().unwrap();
        let model = dir.path().join("yolo.onnx");
        std::fs::write(&model, b"the bytes it started with").unwrap();
        let started = fnv1a(b"the bytes it started with");
        std::fs::write(&model, b"bytes written since").unwrap();
        let loader: Loader = Box::new(|path: &Path| Err(Error::Inference(format!("loaded {}", path.display()))));
        let err = load_size(&model, started, Some(dir.path()), (384, 640), &loader)
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("changed during this run") && err.contains("yolo.onnx"),
            "{err}"
        );
        assert!(!resized_file(&model, started, (384, 640), Some(dir.path())).exists());
    }
}
