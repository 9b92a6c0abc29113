//! The outputs of a run, each on its own: one that fails is reported once, naming the
//! input and the output, and closed for the rest of the run, while the others (the
//! JSON above all) go on.

use std::path::PathBuf;

use super::Sink;
use crate::error::{Error, Result};
use crate::frame::{Frame, FrameResult};

struct Slot {
    sink: Box<dyn Sink + Send>,
    /// Where it writes, when it is a file or folder the settings named.
    path: Option<PathBuf>,
    /// Failed in this run: closed for the rest of it.
    broken: bool,
    /// Failed at any point of this run, the closing included.
    failed: bool,
    /// Never opened: it writes nothing in any run.
    unopened: bool,
}

impl Slot {
    fn new(sink: Box<dyn Sink + Send>, path: Option<PathBuf>, unopened: bool) -> Self {
        Slot {
            sink,
            path,
            broken: false,
            failed: false,
            unopened,
        }
    }
}

/// What became of one output in a run: where it is, and whether all of it was
/// written (an output that failed once is closed for the rest of the run).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputFate {
    /// The file or folder, as the settings named it (`-` for standard output);
    /// `None` for a sink of the caller's own.
    pub path: Option<PathBuf>,
    /// Every frame of the run was written and the output closed cleanly.
    pub written: bool,
}

/// The sinks of a run.
#[derive(Default)]
pub struct Outputs {
    slots: Vec<Slot>,
}

impl Outputs {
    /// These sinks, none of them a named file.
    pub fn new(sinks: Vec<Box<dyn Sink + Send>>) -> Self {
        Outputs {
            slots: sinks.into_iter().map(|sink| Slot::new(sink, None, false)).collect(),
        }
    }

    /// Another sink of the caller's own.
    pub fn push(&mut self, sink: Box<dyn Sink + Send>) {
        self.slots.push(Slot::new(sink, None, false));
    }

    /// The output the settings name at `path`: its sink, or why it could not be
    /// opened (said at its first write, while the other outputs go on).
    pub fn push_file(&mut self, path: PathBuf, opened: Result<Box<dyn Sink + Send>>) {
        let slot = match opened {
            Ok(sink) => Slot::new(sink, Some(path), false),
            Err(e) => Slot::new(Box::new(Unopened::new(e)), Some(path), true),
        };
        self.slots.push(slot);
    }

    /// How many outputs there are.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Writes the frame to every output still open; the failures of this frame come
    /// back, each naming the frame's input.
    pub fn write(&mut self, frame: &Frame, result: &FrameResult) -> Vec<Error> {
        let mut failed = Vec::new();
        for slot in self.slots.iter_mut().filter(|s| !s.broken) {
            if let Err(e) = slot.sink.write(frame, result) {
                slot.broken = true;
                slot.failed = true;
                failed.push(Error::OutputFailed {
                    input: frame.source.clone(),
                    reason: e.to_string(),
                });
            }
        }
        failed
    }

    /// Closes every output (also the broken ones, so that their files are closed);
    /// the failures come back, with what became of each output in this run.
    pub fn finish(&mut self) -> (Vec<Error>, Vec<OutputFate>) {
        let mut failed = Vec::new();
        let mut fates = Vec::new();
        for slot in &mut self.slots {
            let was_broken = slot.broken;
            if let Err(e) = slot.sink.finish() {
                slot.failed = true;
                if !was_broken {
                    failed.push(e);
                }
            }
            fates.push(OutputFate {
                path: slot.path.clone(),
                written: !slot.failed && !slot.unopened,
            });
            slot.broken = false;
            slot.failed = false;
        }
        (failed, fates)
    }
}

/// An output that could not be opened: its first write says why.
pub struct Unopened(Option<Error>);

impl Unopened {
    /// An output that failed to open with `error`.
    pub fn new(error: Error) -> Self {
        Unopened(Some(error))
    }
}

impl Sink for Unopened {
    fn write(&mut self, _frame: &Frame, _result: &FrameResult) -> Result<()> {
        match self.0.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::SourceKind;
    use crate::picture::RgbImage;

    fn frame() -> Frame {
        Frame {
            image: RgbImage::new(2, 2).into(),
            source: "a.mp4".into(),
            index: 0,
            ts_ms: 0.0,
            kind: SourceKind::Image,
        }
    }

    struct Failing(u32);
    impl Sink for Failing {
        fn write(&mut self, _: &Frame, _: &FrameResult) -> Result<()> {
            self.0 += 1;
            Err(Error::InvalidArgument("disk full".into()))
        }
    }

    struct Counting(std::sync::Arc<std::sync::Mutex<u32>>);
    impl Sink for Counting {
        fn write(&mut self, _: &Frame, _: &FrameResult) -> Result<()> {
            *self.0.lock().map_err(|_| Error::InvalidArgument("poisoned".into()))? += 1;
            Ok(())
        }
    }

    #[test]
    fn a_failing_output_is_reported_once_and_the_others_go_on() {
        let count = std::sync::Arc::new(std::sync::Mutex::new(0));
        let mut outputs = Outputs::new(vec![Box::new(Failing(0)), Box::new(Counting(count.clone()))]);
        let frame = frame();
        let first = outputs.write(&frame, &FrameResult::default());
        assert_eq!(first.len(), 1);
        assert!(first[0].to_string().starts_with("a.mp4: "), "{}", first[0]);
        for _ in 0..9 {
            assert!(outputs.write(&frame, &FrameResult::default()).is_empty());
        }
        assert_eq!(*count.lock().unwrap(), 10);
        let (failed, fates) = outputs.finish();
        assert!(failed.is_empty());
        let written: Vec<bool> = fates.iter().map(|f| f.written).collect();
        assert_eq!(written, [false, true]);
    }

    #[test]
    fn each_output_says_its_own_fate_whatever_its_error_says() {
        // The error of the unopened output names no path at all: the fate does not
        // depend on what a message says.
        let mut outputs = Outputs::default();
        outputs.push_file("out".into(), Err(Error::InvalidArgument("no room".into())));
        outputs.push_file("r.jsonl".into(), Ok(Box::new(Counting(Default::default()))));
        outputs.push_file("v.mp4".into(), Ok(Box::new(Failing(0))));
        let frame = frame();
        assert_eq!(outputs.write(&frame, &FrameResult::default()).len(), 2);
        let (_, fates) = outputs.finish();
        let by_path: Vec<(String, bool)> = fates
            .iter()
            .map(|f| (f.path.as_ref().unwrap().display().to_string(), f.written))
            .collect();
        assert_eq!(
            by_path,
            [("out".into(), false), ("r.jsonl".into(), true), ("v.mp4".into(), false)]
        );
        // A later run starts afresh, but an output never opened stays unwritten.
        let (_, again) = outputs.finish();
        assert_eq!(again.iter().map(|f| f.written).collect::<Vec<_>>(), [false, true, true]);
    }
}
