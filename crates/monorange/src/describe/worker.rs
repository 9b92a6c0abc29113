//! Descriptions during `run`, off the frame loop. Every `every_s` seconds of source
//! time a frame gets the template description at once; when a model is configured
//! the frame is also handed to a worker thread, if it is idle. The model's reply,
//! whenever it comes, is attached to the frame being processed then, naming the frame
//! it describes. A slow or dead model therefore never slows detection: frames carry
//! the template description and a note saying why.

use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};

use super::check::check_distances;
use super::prompt::render;
use super::scene::Scene;
use super::{jpeg, narrate, VlmClient};
use crate::camera::Camera;
use crate::frame::Frame;
use crate::frame::{DescriptionSource, FrameDescription, FrameResult};

struct Job {
    frame: u64,
    prompt: String,
    jpeg: Vec<u8>,
    scene: Scene,
}

struct Reply {
    frame: u64,
    outcome: Result<String, crate::error::Error>,
    scene: Scene,
}

pub struct DescribeStage {
    every_s: f64,
    last_s: Option<f64>,
    template: String,
    jobs: Option<SyncSender<Job>>,
    replies: Option<Receiver<Reply>>,
    ego_speed_mps: Option<f64>,
    /// Model failures not yet taken by [`DescribeStage::take_failures`].
    failures: Vec<crate::error::Error>,
}

impl DescribeStage {
    /// Template descriptions every `every_s` seconds; with a client, model ones too.
    /// `prompt_template` is the prompt with `{objects}` and `{count}` placeholders.
    pub fn new(every_s: f64, client: Option<VlmClient>, prompt_template: String) -> Self {
        let (jobs, replies) = match client {
            Some(client) => {
                let (job_tx, job_rx) = mpsc::sync_channel::<Job>(0);
                let (reply_tx, reply_rx) = mpsc::channel::<Reply>();
                std::thread::spawn(move || {
                    for job in job_rx {
                        let outcome = client.describe(&job.prompt, &job.jpeg);
                        if reply_tx
                            .send(Reply {
                                frame: job.frame,
                                outcome,
                                scene: job.scene,
                            })
                            .is_err()
                        {
                            break;
                        }
                    }
                });
                (Some(job_tx), Some(reply_rx))
            }
            None => (None, None),
        };
        DescribeStage {
            every_s,
            last_s: None,
            template: prompt_template,
            jobs,
            replies,
            ego_speed_mps: None,
            failures: Vec::new(),
        }
    }

    pub fn with_ego_speed(mut self, mps: Option<f64>) -> Self {
        self.ego_speed_mps = mps;
        self
    }

    /// The model's failures since the last call, so that they are said, not only
    /// noted in the JSON.
    pub fn take_failures(&mut self) -> Vec<crate::error::Error> {
        std::mem::take(&mut self.failures)
    }

    /// Starts the interval afresh for a new source.
    pub fn reset(&mut self) {
        self.last_s = None;
    }

    pub fn apply(&mut self, frame: &Frame, camera: &Camera, result: &mut FrameResult) {
        if let Some(reply) = self.replies.as_ref().and_then(|r| r.try_recv().ok()) {
            result.description = Some(match reply.outcome {
                Ok(text) => FrameDescription {
                    unverified_distances: check_distances(&text, &reply.scene)
                        .into_iter()
                        .filter(|d| !d.matches_measurement)
                        .map(|d| d.text)
                        .collect(),
                    text,
                    source: DescriptionSource::Vlm,
                    of_frame: reply.frame,
                    note: None,
                },
                Err(e) => {
                    let note = Some(format!("the model failed: {e}"));
                    self.failures.push(e);
                    FrameDescription {
                        text: narrate(&reply.scene),
                        source: DescriptionSource::Template,
                        of_frame: reply.frame,
                        note,
                        unverified_distances: vec![],
                    }
                }
            });
            return;
        }
        let ts_s = frame.ts_ms / 1000.0;
        if self.last_s.is_some_and(|last| ts_s - last < self.every_s) {
            return;
        }
        self.last_s = Some(ts_s);
        let scene = Scene::from_result(result, camera, self.ego_speed_mps);
        let mut note = None;
        if let Some(jobs) = &self.jobs {
            let job = jpeg(frame.image.rgb(), 85).map(|jpeg| Job {
                frame: frame.index,
                prompt: render(&self.template, &scene),
                jpeg,
                scene: scene.clone(),
            });
            note = Some(match job {
                Err(e) => format!("no model description: {e}"),
                Ok(job) => match jobs.try_send(job) {
                    Ok(()) => "the model was asked; its reply comes with a later frame".to_string(),
                    Err(TrySendError::Full(_)) => "the model is still busy with an earlier frame".to_string(),
                    Err(TrySendError::Disconnected(_)) => "the model worker stopped".to_string(),
                },
            });
        }
        result.description = Some(FrameDescription {
            text: narrate(&scene),
            source: DescriptionSource::Template,
            of_frame: frame.index,
            note,
            unverified_distances: vec![],
        });
    }
}
