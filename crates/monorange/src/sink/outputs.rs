//! The outputs of a run, each on its own: one that fails is reported once, naming the
//! input and the output, and closed for the rest of the run, while the others (the
//! JSON above all) go on.

use super::Sink;
use crate::error::{Error, Result};
use crate::frame::{Frame, FrameResult};

struct Slot {
    sink: Box<dyn Sink + Send>,
    broken: bool,
}

/// The sinks of a run.
#[derive(Default)]
pub struct Outputs {
    slots: Vec<Slot>,
}

impl Outputs {
    pub fn new(sinks: Vec<Box<dyn Sink + Send>>) -> Self {
        Outputs {
            slots: sinks.into_iter().map(|sink| Slot { sink, broken: false }).collect(),
        }
    }

    pub fn push(&mut self, sink: Box<dyn Sink + Send>) {
        self.slots.push(Slot { sink, broken: false });
    }

    pub fn len(&self) -> usize {
        self.slots.len()
    }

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
                failed.push(Error::OutputFailed {
                    input: frame.source.clone(),
                    reason: e.to_string(),
                });
            }
        }
        failed
    }

    /// Closes every output (also the broken ones, so that their files are closed);
    /// the failures come back.
    pub fn finish(&mut self) -> Vec<Error> {
        let mut failed = Vec::new();
        for slot in &mut self.slots {
            let was_broken = slot.broken;
            if let Err(e) = slot.sink.finish() {
                if !was_broken {
                    failed.push(e);
                }
            }
            slot.broken = false;
        }
        failed
    }
}

/// An output that could not be opened: its first write says why.
pub struct Unopened(Option<Error>);

impl Unopened {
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
    use crate::frame::{RgbImage, SourceKind};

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
        let frame = Frame {
            image: RgbImage::new(2, 2),
            source: "a.mp4".into(),
            index: 0,
            ts_ms: 0.0,
            kind: SourceKind::Image,
        };
        let first = outputs.write(&frame, &FrameResult::default());
        assert_eq!(first.len(), 1);
        assert!(first[0].to_string().starts_with("a.mp4: "), "{}", first[0]);
        for _ in 0..9 {
            assert!(outputs.write(&frame, &FrameResult::default()).is_empty());
        }
        assert_eq!(*count.lock().unwrap(), 10);
        assert!(outputs.finish().is_empty());
    }
}
