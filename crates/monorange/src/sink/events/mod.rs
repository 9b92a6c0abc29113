//! Event clips, as a dashcam keeps them: on each alert's start (a headway alert, a
//! forward collision, a lane departure) the seconds from `pre_s` before it to `post_s`
//! after, as an MP4 a person can play and send, with a JSON sidecar and a thumbnail.
//!
//! Every frame is drawn as the annotated video draws it and encoded once (x264
//! `ultrafast`, a key frame each second); the last seconds of encoded frames wait in
//! a ring, and a clip is those frames copied into a file by ffmpeg, not encoded again.
//! An alert while a clip is being written makes that clip longer.

mod ring;
mod sidecar;
mod store;

pub use store::{enforce_cap, is_clip_file_name, list_clips, ClipInfo, CLIP_EXTENSIONS};

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use ring::Ring;
use sidecar::{Sidecar, TrackSample};

use super::planes::DrawnPlanes;
use super::video::DEFAULT_X264_PRESET;
use super::{draw_frame, utc_stamp, FrameResult, Sink, IMAGE_SEQUENCE_FPS};
use crate::error::{Error, Result};
#[cfg(not(feature = "libav"))]
use crate::ffmpeg::PacketEncoder;
use crate::ffmpeg::{AccessUnit, ClipWriter};
use crate::frame::{AlertEvent, AlertKind, AlertLevel, CameraEstimate, EventKind, Frame, SourceKind};
#[cfg(feature = "libav")]
use crate::libav::PacketEncoder;

/// How much of the road around an alert a clip keeps, and how much room clips take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventConfig {
    /// Seconds kept before the alert.
    pub pre_s: f64,
    /// Seconds kept after the last alert of the clip.
    pub post_s: f64,
    /// The most all clips in the folder take together, bytes; the oldest go first.
    pub max_bytes: u64,
}

/// A thumbnail's longest side, pixels.
const THUMBNAIL_MAX_PX: u32 = 640;
const THUMBNAIL_QUALITY: u8 = 80;

/// What a clip keeps of one frame.
#[derive(Debug, Clone, Default)]
struct Moment {
    frame: u64,
    ts_ms: f64,
    alert_events: Vec<AlertEvent>,
    tracks: Vec<TrackSample>,
    camera: Option<CameraEstimate>,
    /// The alert events that start or extend a clip.
    triggers: Vec<AlertEvent>,
    /// This frame drawn, as JPEG, when it has a trigger.
    thumbnail: Option<Vec<u8>>,
    /// A frame the pipeline dropped (a live source it could not keep up with),
    /// shown as the last one processed so that the clip keeps the source's time.
    repeated: bool,
}

impl Moment {
    fn of(frame: &Frame, result: &FrameResult) -> Self {
        let triggers: Vec<AlertEvent> = result
            .alert_events
            .iter()
            .filter(|e| starts_a_clip(e))
            .cloned()
            .collect();
        let thumbnail = (!triggers.is_empty()).then(|| thumbnail(frame, result)).flatten();
        Moment {
            frame: frame.index,
            ts_ms: frame.ts_ms,
            alert_events: result.alert_events.clone(),
            tracks: result
                .objects
                .iter()
                .filter_map(|o| {
                    let track = o.track.as_ref()?;
                    Some(TrackSample {
                        track_id: track.id,
                        ts_ms: frame.ts_ms,
                        distance_m: o.distance.as_ref().map(|d| d.meters),
                        ttc_s: track.ttc_s,
                        closing_speed_mps: track.closing_speed_mps,
                    })
                })
                .collect(),
            camera: result.camera_estimate,
            triggers,
            thumbnail,
            repeated: false,
        }
    }

    /// The frame slot at `ts_ms` that the pipeline dropped.
    fn repeated(frame: u64, ts_ms: f64) -> Self {
        Moment {
            frame,
            ts_ms,
            repeated: true,
            ..Moment::default()
        }
    }
}

/// The most dropped frame slots filled at once, seconds: a longer gap is a pause
/// (a stream that came back), not frames to show.
const MAX_FILL_S: f64 = 2.0;

/// A headway alert (not the advisory before it), a forward collision or a lane
/// departure coming on.
fn starts_a_clip(e: &AlertEvent) -> bool {
    match (e.kind, e.event) {
        (AlertKind::Headway, EventKind::Start | EventKind::Level) => e.level == AlertLevel::Alert,
        (_, EventKind::Start) => true,
        _ => false,
    }
}

/// `frame` drawn as the video draws it, at most [`THUMBNAIL_MAX_PX`] wide, as JPEG.
fn thumbnail(frame: &Frame, result: &FrameResult) -> Option<Vec<u8>> {
    let mut drawn = frame.image.rgb().clone();
    draw_frame(&mut drawn, result);
    let (w, h) = drawn.dimensions();
    let scale = (f64::from(THUMBNAIL_MAX_PX) / f64::from(w.max(h))).min(1.0);
    if scale < 1.0 {
        let (tw, th) = (
            (f64::from(w) * scale).round() as u32,
            (f64::from(h) * scale).round() as u32,
        );
        drawn = image::imageops::resize(&drawn, tw.max(1), th.max(1), image::imageops::FilterType::Triangle);
    }
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, THUMBNAIL_QUALITY)
        .encode_image(&drawn)
        .ok()?;
    Some(jpeg)
}

/// A clip being written.
struct OpenClip {
    /// Taken when the clip is finished.
    writer: Option<ClipWriter>,
    /// `<UTC time>-<kind>-<track or side>`, without extension.
    stem: String,
    /// The alert that opened it and the wall-clock time it did.
    first: AlertEvent,
    utc: SystemTime,
    /// It ends at the first frame after this, source milliseconds.
    end_ms: f64,
    moments: Vec<Moment>,
    /// The alerts that opened or extended it.
    triggers: Vec<AlertEvent>,
    thumbnail: Option<Vec<u8>>,
    camera: Option<CameraEstimate>,
}

/// One input's encoding: the drawing, x264, the ring, and the clip being written.
struct Stream {
    source: String,
    fps: f64,
    planes: DrawnPlanes,
    encoder: Option<PacketEncoder>,
    /// Frames given to x264 whose access unit has not come back yet, in order.
    pending: VecDeque<Moment>,
    /// The frame slot (source time × frame rate) of the last frame encoded.
    last_slot: Option<i64>,
    ring: Ring,
    clip: Option<OpenClip>,
}

/// The event clips sink: `DIR/<UTC time>-<kind>-track<N>.mp4` (or `-left`/`-right`
/// for a lane departure) with `.json` and `.jpg` beside it.
pub struct EventClips {
    dir: PathBuf,
    config: EventConfig,
    stream: Option<Stream>,
    /// Clips finished so far.
    pub written: Vec<PathBuf>,
    /// Clips the size cap removed so far.
    pub removed: Vec<PathBuf>,
}

impl EventClips {
    /// Clips into `dir`, made now if missing; a folder that cannot be written is an
    /// error naming it.
    pub fn create(dir: &Path, config: EventConfig) -> Result<Self> {
        let unusable = |e: std::io::Error| Error::Output {
            path: dir.to_path_buf(),
            reason: format!("the event clips' folder cannot be written: {e}"),
        };
        if !(config.pre_s >= 0.0 && config.post_s >= 0.0 && config.pre_s.is_finite() && config.post_s.is_finite()) {
            return Err(Error::setting(
                "output.events_pre_s",
                "the seconds before and after an alert are numbers of 0 or more",
            ));
        }
        std::fs::create_dir_all(dir).map_err(unusable)?;
        // Written once now, so that a read-only folder is said before the first alert.
        let probe = dir.join(".monorange-write-check");
        std::fs::write(&probe, b"").map_err(unusable)?;
        let _ = std::fs::remove_file(&probe);
        Ok(EventClips {
            dir: dir.to_path_buf(),
            config,
            stream: None,
            written: Vec::new(),
            removed: Vec::new(),
        })
    }

    fn start(&self, frame: &Frame) -> Result<Stream> {
        let fps = match frame.kind {
            SourceKind::Video { fps } if fps.is_finite() && fps > 0.0 => fps,
            SourceKind::Video { .. } => 30.0,
            SourceKind::Image => IMAGE_SEQUENCE_FPS,
        };
        let planes = DrawnPlanes::for_frame(frame);
        // A key frame a second: a clip starts at most a second before its pre-roll.
        let gop = fps.round().max(1.0) as u32;
        let encoder = PacketEncoder::create(planes.even_size(), fps, DEFAULT_X264_PRESET, planes.matrix(), gop)
            .map_err(encode_error(&self.dir))?;
        // The pre-roll, a second for the key frame, and a margin.
        let max_frames = ((self.config.pre_s + 2.0) * fps).ceil() as usize + 2 * gop as usize;
        Ok(Stream {
            source: frame.source.clone(),
            fps,
            planes,
            encoder: Some(encoder),
            pending: VecDeque::new(),
            last_slot: None,
            ring: Ring::new(max_frames),
            clip: None,
        })
    }

    fn failed(&self, reason: String) -> Error {
        output_error(&self.dir, reason)
    }

    /// One encoded frame with its moment: into the ring, into the clip being written
    /// (which it may end), and the start of a clip when it has an alert.
    fn take(&mut self, moment: Moment, unit: AccessUnit) -> Result<()> {
        let Some(stream) = self.stream.as_mut() else {
            return Ok(());
        };
        if stream.clip.as_ref().is_some_and(|c| moment.ts_ms > c.end_ms) {
            let clip = stream.clip.take();
            self.close(clip)?;
        }
        let Some(stream) = self.stream.as_mut() else {
            return Ok(());
        };
        let keep_from_ms = moment.ts_ms - self.config.pre_s * 1000.0;
        let triggers = moment.triggers.clone();
        stream.ring.push(moment, unit, keep_from_ms);
        let post_ms = self.config.post_s * 1000.0;
        if let Some(clip) = stream.clip.as_mut() {
            let Some((moment, unit)) = stream.ring.last() else {
                return Ok(());
            };
            let Some(writer) = clip.writer.as_mut() else {
                return Ok(());
            };
            writer
                .write(unit)
                .map_err(clip_write_error(&self.dir.join(format!("{}.mp4", clip.stem))))?;
            clip.moments.push(moment.clone());
            if let Some(last) = triggers.last() {
                clip.end_ms = clip.end_ms.max(last.ts_ms + post_ms);
                clip.triggers.extend(triggers);
            }
            return Ok(());
        }
        let Some(first) = triggers.first().cloned() else {
            return Ok(());
        };
        let utc = SystemTime::now();
        let stem = fresh_stem(&self.dir, &utc_stamp(utc), &first);
        let path = self.dir.join(format!("{stem}.mp4"));
        let mut writer = ClipWriter::create(&path, stream.fps).map_err(clip_write_error(&path))?;
        let mut moments = Vec::new();
        for (moment, unit) in stream.ring.startable() {
            writer.write(unit).map_err(clip_write_error(&path))?;
            moments.push(moment.clone());
        }
        let (thumbnail, camera) = stream
            .ring
            .last()
            .map(|(m, _)| (m.thumbnail.clone(), m.camera))
            .unwrap_or_default();
        stream.clip = Some(OpenClip {
            writer: Some(writer),
            stem,
            end_ms: first.ts_ms + post_ms,
            first,
            utc,
            moments,
            triggers,
            thumbnail,
            camera,
        });
        Ok(())
    }

    /// Finishes a clip: the video, its sidecar and thumbnail, then the size cap.
    fn close(&mut self, clip: Option<OpenClip>) -> Result<()> {
        let Some(clip) = clip else {
            return Ok(());
        };
        let (source, fps) = self
            .stream
            .as_ref()
            .map(|s| (s.source.clone(), s.fps))
            .unwrap_or_default();
        let video = self.dir.join(format!("{}.mp4", clip.stem));
        let mut clip = clip;
        let finished = clip.writer.take().map(ClipWriter::finish).unwrap_or(Ok(video.clone()));
        let written = finished.map_err(|r| Error::Output {
            path: video.clone(),
            reason: format!("ffmpeg could not finish the clip: {r}"),
        })?;
        let sidecar = Sidecar::new(&clip, &source, fps, &self.config);
        let write = |path: PathBuf, bytes: &[u8]| {
            std::fs::write(&path, bytes).map_err(|e| Error::Output {
                path: path.clone(),
                reason: format!("the clip's file could not be written: {e}"),
            })
        };
        let json = serde_json::to_vec_pretty(&sidecar)
            .map_err(|e| self.failed(format!("the clip's sidecar could not be made: {e}")))?;
        write(self.dir.join(format!("{}.json", clip.stem)), &json)?;
        if let Some(jpeg) = &clip.thumbnail {
            write(self.dir.join(format!("{}.jpg", clip.stem)), jpeg)?;
        }
        self.written.push(written);
        let removed = enforce_cap(&self.dir, self.config.max_bytes, &format!("{}.mp4", clip.stem))
            .map_err(|e| self.failed(format!("an old clip could not be removed: {e}")))?;
        self.removed.extend(removed);
        Ok(())
    }

    /// Flushes x264 and closes the input's clip: its last frames, up to the input's end.
    fn end_stream(&mut self) -> Result<()> {
        let Some(stream) = self.stream.as_mut() else {
            return Ok(());
        };
        let units = match stream.encoder.take() {
            Some(encoder) => encoder.finish().map_err(encode_error(&self.dir))?,
            None => Vec::new(),
        };
        self.pair(units)?;
        let clip = self.stream.as_mut().and_then(|s| s.clip.take());
        let closed = self.close(clip);
        self.stream = None;
        closed
    }

    /// Each access unit with the frame it is, in order.
    fn pair(&mut self, units: Vec<AccessUnit>) -> Result<()> {
        for unit in units {
            let Some(moment) = self.stream.as_mut().and_then(|s| s.pending.pop_front()) else {
                break;
            };
            self.take(moment, unit)?;
        }
        Ok(())
    }
}

fn output_error(path: &Path, reason: String) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        reason,
    }
}

/// What ffmpeg said while a clip at `path` was written.
fn clip_write_error(path: &Path) -> impl Fn(String) -> Error + '_ {
    move |r| output_error(path, format!("ffmpeg could not write the clip: {r}"))
}

/// What ffmpeg said while the frames were encoded.
fn encode_error(dir: &Path) -> impl Fn(String) -> Error + '_ {
    move |r| output_error(dir, format!("ffmpeg could not encode the frames: {r}"))
}

/// `<stamp>-<kind>-track<N>` (or `-left`/`-right`), with `-2`, `-3`, ... when a clip
/// of the same second is there.
fn fresh_stem(dir: &Path, stamp: &str, first: &AlertEvent) -> String {
    let kind = match first.kind {
        AlertKind::Headway => "headway",
        AlertKind::ForwardCollision => "forward_collision",
        AlertKind::LaneDeparture => "lane_departure",
    };
    let what = match (first.track_id, first.side) {
        (Some(id), _) => format!("track{}", id.0),
        (None, Some(crate::frame::DepartureSide::Left)) => "left".into(),
        (None, Some(crate::frame::DepartureSide::Right)) => "right".into(),
        (None, None) => "alert".into(),
    };
    let base = format!("{stamp}-{kind}-{what}");
    let taken = |stem: &str| {
        CLIP_EXTENSIONS
            .iter()
            .chain(["mp4.part"].iter())
            .any(|ext| dir.join(format!("{stem}.{ext}")).exists())
    };
    let mut stem = base.clone();
    let mut n = 2;
    while taken(&stem) {
        stem = format!("{base}-{n}");
        n += 1;
    }
    stem
}

impl Sink for EventClips {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        if self.stream.as_ref().is_some_and(|s| s.source != frame.source) {
            self.end_stream()?;
        }
        if self.stream.is_none() {
            self.stream = Some(self.start(frame)?);
        }
        let moment = Moment::of(frame, result);
        let Some(stream) = self.stream.as_mut() else {
            return Ok(());
        };
        // The slots of frames dropped since the last one get the last one again: a
        // clip plays in the source's time, not faster where frames were dropped.
        let slot = (frame.ts_ms * stream.fps / 1000.0).round() as i64;
        let max_fill = (MAX_FILL_S * stream.fps).ceil() as i64;
        let mut units = Vec::new();
        if let (Some(last_slot), Some(encoder)) = (stream.last_slot, stream.encoder.as_mut()) {
            let gap = slot - last_slot - 1;
            if (1..=max_fill).contains(&gap) {
                for missed in last_slot + 1..slot {
                    let Some(planes) = stream.planes.last() else { break };
                    let encoded = encoder.write(planes).map_err(encode_error(&self.dir))?;
                    units.extend(encoded);
                    let ts_ms = missed as f64 * 1000.0 / stream.fps;
                    stream.pending.push_back(Moment::repeated(frame.index, ts_ms));
                }
            }
        }
        stream.last_slot = Some(slot);
        let planes = stream.planes.draw(frame, result);
        match stream.encoder.as_mut().map(|e| e.write(planes)) {
            Some(Ok(encoded)) => units.extend(encoded),
            Some(Err(reason)) => return Err(encode_error(&self.dir)(reason)),
            None => {}
        }
        stream.pending.push_back(moment);
        self.pair(units)
    }

    fn finish(&mut self) -> Result<()> {
        self.end_stream()
    }
}

#[cfg(test)]
mod tests;
