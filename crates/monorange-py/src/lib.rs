//! Python bindings: `monorange._native`, wrapped by the pure-Python package
//! `monorange` (keyword settings, numpy images, iterators). Frames are processed
//! with the interpreter released, so other Python threads run meanwhile.

use std::sync::mpsc::{self, Receiver};
use std::sync::Mutex;
use std::time::Instant;

use monorange::frame::{Frame, SourceKind};
use monorange::pipeline::Event;
use monorange::sink::FrameRecord;
use monorange::{Input, Pipeline, Settings};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

create_exception!(
    _native,
    Error,
    PyException,
    "A monorange error; its message names the input and what is wrong."
);
create_exception!(
    _native,
    InputError,
    Error,
    "A bad input: a file, an image, a video, a setting or a camera."
);
create_exception!(
    _native,
    RuntimeMissingError,
    Error,
    "An inference runtime or the model is not installed (run scripts/setup)."
);

fn to_py(e: monorange::Error) -> PyErr {
    let text = e.to_string();
    match e {
        monorange::Error::MissingAsset { .. } | monorange::Error::Runtime { .. } => RuntimeMissingError::new_err(text),
        monorange::Error::Inference(_) | monorange::Error::Vlm { .. } => Error::new_err(text),
        _ => InputError::new_err(text),
    }
}

fn json_err(e: serde_json::Error) -> PyErr {
    Error::new_err(format!("a frame record could not be written as JSON: {e}"))
}

/// Every setting, with its defaults, as JSON (the wrapper maps keyword arguments
/// onto its keys).
#[pyfunction]
fn default_settings_json() -> PyResult<String> {
    serde_json::to_string(&Settings::default()).map_err(json_err)
}

/// Settings from a JSON object of sections (missing keys take their defaults),
/// checked; the wrapper builds it from keyword arguments.
fn settings_from_json(text: &str) -> PyResult<Settings> {
    Settings::from_json(text).map_err(to_py)
}

/// A settings file's contents.
#[pyclass(module = "monorange._native", name = "Settings")]
#[derive(Clone)]
struct PySettings {
    inner: Settings,
}

#[pymethods]
impl PySettings {
    /// Reads a settings TOML file (the `--config` format).
    #[staticmethod]
    fn from_toml(path: &str) -> PyResult<PySettings> {
        let inner = Settings::from_file(path.as_ref()).map_err(to_py)?;
        Ok(PySettings { inner })
    }

    /// From a JSON object of sections.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<PySettings> {
        Ok(PySettings {
            inner: settings_from_json(text)?,
        })
    }

    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner).map_err(json_err)
    }

    fn __repr__(&self) -> String {
        format!("Settings(\n{})", self.inner.to_toml())
    }
}

/// The pipeline, for frames one at a time and for whole inputs.
#[pyclass(module = "monorange._native", name = "Ranger")]
struct PyRanger {
    pipeline: Mutex<Pipeline>,
    settings: Settings,
    started: Instant,
    frames: u64,
    last_process_ms: f64,
}

#[pymethods]
impl PyRanger {
    #[new]
    fn new(py: Python<'_>, settings: &PySettings) -> PyResult<PyRanger> {
        let s = settings.inner.clone();
        let pipeline = py.detach(|| Pipeline::from_settings(&s)).map_err(to_py)?;
        Ok(PyRanger {
            pipeline: Mutex::new(pipeline),
            settings: settings.inner.clone(),
            started: Instant::now(),
            frames: 0,
            last_process_ms: 0.0,
        })
    }

    /// One RGB frame (`height` x `width` x 3 bytes, row-major, anything with the
    /// buffer protocol: bytes, a C-contiguous numpy array) -> its frame record as
    /// JSON; its pixels are copied once. `ts_ms` is the frame's time for tracking (default: the wall clock since
    /// this Ranger was made).
    #[pyo3(signature = (rgb, height, width, ts_ms=None, source="array"))]
    fn measure_rgb(
        &mut self,
        py: Python<'_>,
        rgb: &Bound<'_, PyAny>,
        height: u32,
        width: u32,
        ts_ms: Option<f64>,
        source: &str,
    ) -> PyResult<String> {
        let buffer = pyo3::buffer::PyBuffer::<u8>::get(rgb)
            .map_err(|e| InputError::new_err(format!("{source}: not a buffer of bytes ({e})")))?;
        let expected = height as usize * width as usize * 3;
        if buffer.item_count() != expected || height == 0 || width == 0 {
            return Err(InputError::new_err(format!(
                "{source}: an image of {height}x{width}x3 needs {expected} bytes, got {}",
                buffer.item_count()
            )));
        }
        let pixels = buffer.to_vec(py)?;
        let image = monorange::picture::RgbImage::from_raw(width, height, pixels)
            .ok_or_else(|| InputError::new_err(format!("{source}: not an RGB image")))?;
        let ts_ms = ts_ms.unwrap_or_else(|| self.started.elapsed().as_secs_f64() * 1e3);
        let frame = Frame {
            image: image.into(),
            source: source.to_string(),
            index: self.frames,
            ts_ms,
            kind: SourceKind::Video { fps: 30.0 },
        };
        self.frames += 1;
        let pipeline = &self.pipeline;
        let t0 = Instant::now();
        let result = py
            .detach(|| match pipeline.lock() {
                Ok(mut p) => p.process(&frame),
                Err(_) => Err(monorange::Error::InvalidArgument("the pipeline failed earlier".into())),
            })
            .map_err(to_py)?;
        self.last_process_ms = t0.elapsed().as_secs_f64() * 1e3;
        serde_json::to_string(&FrameRecord::new(&frame, &result)).map_err(json_err)
    }

    /// How long the pipeline itself took for the last `measure_rgb`, milliseconds
    /// (what the Python call adds is the rest).
    #[getter]
    fn last_process_ms(&self) -> f64 {
        self.last_process_ms
    }

    /// Starts tracks and description intervals afresh (a new camera or video).
    fn reset(&mut self) {
        if let Ok(mut p) = self.pipeline.lock() {
            p.reset();
        }
        self.frames = 0;
    }

    /// Runs a file, folder or camera through its own pipeline on a thread of its
    /// own; the iterator yields each frame record as JSON. With `mcap` (or the
    /// settings' `output.mcap`) the run is also recorded there, and with `events`
    /// (or `output.events`) the seconds around each alert are kept as clips there;
    /// the other outputs are the caller's to write from the records.
    #[pyo3(signature = (path, mcap=None, events=None))]
    fn run(&self, path: &str, mcap: Option<std::path::PathBuf>, events: Option<std::path::PathBuf>) -> PyResult<PyRun> {
        let input = Input::from_path(path.as_ref()).map_err(to_py)?;
        let mut settings = self.settings.clone();
        settings.output = monorange::settings::OutputSettings {
            mcap: mcap.or(settings.output.mcap.take()),
            events: events.or(settings.output.events.take()),
            ..settings.output.clone()
        };
        settings.output.out = None;
        settings.output.json = None;
        let (tx, rx) = mpsc::sync_channel::<Result<String, monorange::Error>>(16);
        std::thread::spawn(move || {
            let built = Pipeline::builder(&settings)
                .for_inputs(std::slice::from_ref(&input))
                .build();
            let mut pipeline = match built {
                Ok(p) => p,
                Err(e) => {
                    let _ = tx.send(Err(e));
                    return;
                }
            };
            let mut failed = None;
            let outcome = pipeline.run(&[input], &mut |event| match event {
                Event::Frame { frame, result } => {
                    let line = serde_json::to_string(&FrameRecord::new(frame, result))
                        .map_err(|e| monorange::Error::InvalidArgument(format!("a frame record: {e}")));
                    let _ = tx.send(line);
                }
                Event::SourceError(e) => failed = failed.take().or_else(|| Some(e.to_string())),
                _ => {}
            });
            // An item that could not be read is raised after the good frames.
            let end = match (outcome, failed) {
                (Err(e), _) => Some(e),
                (Ok(_), Some(reason)) => Some(monorange::Error::InvalidArgument(reason)),
                _ => None,
            };
            if let Some(e) = end {
                let _ = tx.send(Err(e));
            }
        });
        Ok(PyRun { rx: Mutex::new(rx) })
    }
}

/// The frame records of one run, as they come.
#[pyclass(module = "monorange._native", name = "Run")]
struct PyRun {
    rx: Mutex<Receiver<Result<String, monorange::Error>>>,
}

#[pymethods]
impl PyRun {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&self, py: Python<'_>) -> PyResult<Option<String>> {
        let rx = &self.rx;
        let next = py.detach(|| rx.lock().ok().and_then(|r| r.recv().ok()));
        match next {
            None => Ok(None),
            Some(Ok(line)) => Ok(Some(line)),
            Some(Err(monorange::Error::InvalidArgument(reason))) => Err(InputError::new_err(reason)),
            Some(Err(e)) => Err(to_py(e)),
        }
    }
}

/// Decodes an image file (EXIF orientation applied) -> (RGB bytes, height, width).
#[pyfunction]
fn read_image(py: Python<'_>, path: &str) -> PyResult<(Py<PyBytes>, u32, u32)> {
    let bytes = std::fs::read(path).map_err(|e| InputError::new_err(format!("{path}: {e}")))?;
    let image = py
        .detach(|| monorange::source::decode_image(&bytes))
        .map_err(|reason| InputError::new_err(format!("{path}: not a readable image ({reason})")))?;
    let (w, h) = (image.width(), image.height());
    Ok((PyBytes::new(py, image.as_raw()).unbind(), h, w))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySettings>()?;
    m.add_class::<PyRanger>()?;
    m.add_class::<PyRun>()?;
    m.add_function(wrap_pyfunction!(default_settings_json, m)?)?;
    m.add_function(wrap_pyfunction!(read_image, m)?)?;
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("RuntimeMissingError", py.get_type::<RuntimeMissingError>())?;
    Ok(())
}
