//! Boundaries kept steady from frame to frame: a Kalman filter on each line's three
//! coefficients (a random walk: a lane drifts sideways as we steer, bends as the
//! road does), matched to the frame's lines by where they lie ahead. A line that
//! vanishes for a few frames (a dash gap, a truck passing over it) is predicted.

use super::boundaries::Observed;
use super::curve::{invert, Curve};
use crate::frame::LineKind;

/// A line not seen for this many frames is dropped (0.3 s at 25 frames/s).
const MAX_MISSED_FRAMES: u32 = 8;
/// Per frame, how far each coefficient may wander: offset (m), heading, curvature.
const DRIFT_SD: [f64; 3] = [0.04, 0.004, 0.000_15];
/// The least spread a frame's own fit is trusted with (marks are not independent).
const MIN_OBSERVATION_SD: [f64; 3] = [0.03, 0.003, 0.000_1];
/// A frame's line belongs to a kept one when they lie this close at 10 m, metres.
const MATCH_M: f64 = 0.6;
/// How quickly the solid/dashed vote follows the frames (a share per frame).
const KIND_RATE: f64 = 0.2;
/// Confidence kept per frame a line is predicted.
const PREDICTED_DECAY: f64 = 0.8;

/// One kept line.
#[derive(Debug, Clone, PartialEq)]
pub struct KeptLine {
    /// The filtered curve.
    pub curve: Curve,
    /// Nearest and farthest `z` it was seen over, metres.
    pub z_range_m: [f64; 2],
    /// 0 (solid) to 1 (dashed): the frames' vote.
    dashed: f64,
    /// Its confidence.
    pub confidence: f64,
    /// Frames since it was last seen.
    pub missed: u32,
    /// Frames it was seen in.
    pub hits: u32,
}

impl KeptLine {
    /// A line `width_m` to the right of this one (left if negative), parallel to it.
    pub fn beside(&self, width_m: f64) -> KeptLine {
        KeptLine {
            curve: self.curve.beside(width_m),
            ..self.clone()
        }
    }

    /// Solid or dashed by the frames' vote.
    pub fn kind(&self) -> LineKind {
        if self.dashed > 0.5 {
            LineKind::Dashed
        } else {
            LineKind::Solid
        }
    }
}

/// The lines of one source's frames.
#[derive(Debug, Clone, Default)]
pub struct LaneFilter {
    lines: Vec<KeptLine>,
}

impl LaneFilter {
    /// Forgets every line (a new source).
    pub fn reset(&mut self) {
        self.lines.clear();
    }

    /// Where the kept lines are expected in the next frame.
    pub fn predicted(&self) -> Vec<Curve> {
        self.lines.iter().map(|l| predict(&l.curve)).collect()
    }

    /// Takes one frame's lines: each kept line is moved on, updated by the frame's
    /// line that matches it, or predicted; new lines are kept too.
    pub fn step(&mut self, observed: Vec<Observed>) -> &[KeptLine] {
        for l in &mut self.lines {
            l.curve = predict(&l.curve);
            l.missed += 1;
            l.confidence *= PREDICTED_DECAY;
        }
        for o in observed {
            let at = |c: &Curve| c.x_at(10.0);
            let best = self
                .lines
                .iter_mut()
                .filter(|l| l.missed > 0 && (at(&l.curve) - at(&o.curve)).abs() < MATCH_M)
                .min_by(|a, b| {
                    (at(&a.curve) - at(&o.curve))
                        .abs()
                        .total_cmp(&(at(&b.curve) - at(&o.curve)).abs())
                });
            let vote = if o.kind == LineKind::Dashed { 1.0 } else { 0.0 };
            match best {
                Some(l) => {
                    l.curve = update(&l.curve, &o.curve);
                    l.z_range_m = o.z_range_m;
                    l.dashed += KIND_RATE * (vote - l.dashed);
                    l.confidence = o.confidence;
                    l.missed = 0;
                    l.hits += 1;
                }
                None => self.lines.push(KeptLine {
                    curve: o.curve,
                    z_range_m: o.z_range_m,
                    dashed: vote,
                    confidence: o.confidence,
                    missed: 0,
                    hits: 1,
                }),
            }
        }
        self.lines.retain(|l| l.missed <= MAX_MISSED_FRAMES);
        &self.lines
    }
}

/// The curve a frame later: the same, a little less certain.
fn predict(c: &Curve) -> Curve {
    let mut cov = c.cov;
    for (k, sd) in DRIFT_SD.iter().enumerate() {
        cov[k][k] += sd * sd;
    }
    Curve { coeffs: c.coeffs, cov }
}

/// The Kalman update of `prior` by the frame's fit `seen` (the state is observed
/// directly, so the gain is `P (P + R)⁻¹`).
fn update(prior: &Curve, seen: &Curve) -> Curve {
    let mut r = seen.cov;
    for (k, sd) in MIN_OBSERVATION_SD.iter().enumerate() {
        r[k][k] = r[k][k].max(sd * sd);
    }
    let p = prior.cov;
    let mut s = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            s[a][b] = p[a][b] + r[a][b];
        }
    }
    let Some(s_inv) = invert(&s) else { return *seen };
    let k = mul(&p, &s_inv);
    let mut coeffs = prior.coeffs;
    for (a, c) in coeffs.iter_mut().enumerate() {
        *c += (0..3)
            .map(|b| k[a][b] * (seen.coeffs[b] - prior.coeffs[b]))
            .sum::<f64>();
    }
    let kp = mul(&k, &p);
    let mut cov = p;
    for a in 0..3 {
        for b in 0..3 {
            cov[a][b] -= kp[a][b];
        }
    }
    Curve { coeffs, cov }
}

fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[r][k] * b[k][c]).sum();
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(x0: f64, sd: f64) -> Observed {
        let mut cov = [[0.0; 3]; 3];
        cov[0][0] = sd * sd;
        cov[1][1] = 1e-6;
        cov[2][2] = 1e-9;
        Observed {
            curve: Curve {
                coeffs: [x0, 0.0, 0.0],
                cov,
            },
            z_range_m: [5.0, 40.0],
            kind: LineKind::Dashed,
            confidence: 0.9,
        }
    }

    #[test]
    fn noisy_frames_are_smoothed_and_a_line_missing_a_few_frames_is_predicted() {
        let mut filter = LaneFilter::default();
        let mut spread = Vec::new();
        for k in 0..40 {
            let noise = if k % 2 == 0 { 0.1 } else { -0.1 };
            let lines = filter.step(vec![seen(-1.8 + noise, 0.1)]);
            assert_eq!(lines.len(), 1);
            spread.push(lines[0].curve.coeffs[0]);
        }
        let last = &spread[20..];
        let jitter = last.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
        assert!(jitter < 0.1, "frame-to-frame {jitter}");
        for _ in 0..MAX_MISSED_FRAMES {
            let lines = filter.step(vec![]);
            assert_eq!(lines.len(), 1);
            assert!((lines[0].curve.coeffs[0] + 1.8).abs() < 0.1 && lines[0].kind() == LineKind::Dashed);
        }
        assert!(filter.step(vec![]).is_empty());
    }
}
