//! Draws the road onto a frame: our lane lightly filled between its boundaries, and
//! each boundary as a line (dashed where the paint is).
//!
//! The fill is a span per image row between two curves, blended: `imageproc`'s
//! polygon fill paints opaque, and a row span is also what a YUV frame's planes
//! need.

use image::Rgb;

use super::canvas::Canvas;
use crate::frame::{BoundarySide, LaneBoundary, LineKind, RoadReading};

/// Our lane's fill and boundaries.
const EGO_COLOR: [f32; 3] = [0.0, 230.0, 120.0];
/// The neighbouring lanes' boundaries.
const NEXT_COLOR: Rgb<u8> = Rgb([220, 220, 220]);
/// How much of the fill colour a pixel of our lane takes.
const FILL_ALPHA: f32 = 0.25;
/// Dashes of a dashed boundary, image pixels along the line.
const DASH_PX: f32 = 14.0;
/// Dots of an inferred boundary: one on, two off.
const DOT_PX: f32 = 5.0;

/// Draws `road`'s lanes onto `image`.
pub fn draw_road<C: Canvas + ?Sized>(image: &mut C, road: &RoadReading) {
    let thickness = (image.height() / 180).max(2) as i64;
    if let (Some(l), Some(r)) = (
        road.boundary(BoundarySide::EgoLeft),
        road.boundary(BoundarySide::EgoRight),
    ) {
        fill_between(image, &l.polyline_px, &r.polyline_px);
    }
    let ego = Rgb(EGO_COLOR.map(|c| c as u8));
    for b in &road.boundaries {
        let mine = matches!(b.side, BoundarySide::EgoLeft | BoundarySide::EgoRight);
        let (color, t) = if mine {
            (ego, thickness)
        } else {
            (NEXT_COLOR, (thickness / 2).max(1))
        };
        // An inferred boundary is no paint: drawn thin and dotted, never as a line seen.
        let t = if b.predicted || b.inferred { (t / 2).max(1) } else { t };
        draw_boundary(image, b, color, t);
    }
}

/// `u` of a polyline at row `v`, when the polyline spans that row.
fn u_at(line: &[[f32; 2]], v: f32) -> Option<f32> {
    line.windows(2).find_map(|w| {
        let ([u0, v0], [u1, v1]) = (w[0], w[1]);
        let (lo, hi) = if v0 <= v1 { (v0, v1) } else { (v1, v0) };
        (v >= lo && v <= hi && hi > lo).then(|| u0 + (u1 - u0) * (v - v0) / (v1 - v0))
    })
}

fn fill_between<C: Canvas + ?Sized>(image: &mut C, left: &[[f32; 2]], right: &[[f32; 2]]) {
    let h = i64::from(image.height());
    let rows = |l: &[[f32; 2]]| {
        l.iter()
            .fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])))
    };
    let ((top_l, bottom_l), (top_r, bottom_r)) = (rows(left), rows(right));
    let top = top_l.max(top_r).max(0.0) as i64;
    let bottom = (bottom_l.min(bottom_r) as i64).min(h - 1);
    for v in top..=bottom {
        let (Some(ul), Some(ur)) = (u_at(left, v as f32), u_at(right, v as f32)) else {
            continue;
        };
        image.blend_span(v, ul.ceil() as i64, ur.floor() as i64, EGO_COLOR, FILL_ALPHA);
    }
}

fn draw_boundary<C: Canvas + ?Sized>(image: &mut C, b: &LaneBoundary, color: Rgb<u8>, thickness: i64) {
    let mut along = 0.0f32;
    for seg in b.polyline_px.windows(2) {
        let ([u0, v0], [u1, v1]) = (seg[0], seg[1]);
        let len = (u1 - u0).hypot(v1 - v0);
        let steps = len.ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f32 / steps as f32;
            let on = match (b.inferred, b.kind) {
                (true, _) => ((along + t * len) / DOT_PX) as i64 % 3 == 0,
                (false, LineKind::Solid) => true,
                (false, LineKind::Dashed) => ((along + t * len) / DASH_PX) as i64 % 2 == 0,
            };
            if !on {
                continue;
            }
            let (u, v) = ((u0 + t * (u1 - u0)) as i64, (v0 + t * (v1 - v0)) as i64);
            let (x1, y1) = (u - thickness / 2, v - thickness / 2);
            image.fill_rect(x1, y1, x1 + thickness, y1 + thickness, color);
        }
        along += len;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::PathSource;
    use crate::picture::RgbImage;

    fn line(side: BoundarySide, kind: LineKind, points: Vec<[f32; 2]>) -> LaneBoundary {
        LaneBoundary {
            side,
            coeffs: [0.0; 3],
            z_range_m: [5.0, 40.0],
            polyline_px: points,
            kind,
            confidence: 1.0,
            predicted: false,
            inferred: false,
        }
    }

    #[test]
    fn our_lane_is_tinted_between_its_lines_and_a_dashed_line_has_gaps() {
        let mut image = RgbImage::from_pixel(200, 100, Rgb([100, 100, 100]));
        let road = RoadReading {
            boundaries: vec![
                line(
                    BoundarySide::EgoLeft,
                    LineKind::Dashed,
                    vec![[20.0, 99.0], [90.0, 20.0]],
                ),
                line(
                    BoundarySide::EgoRight,
                    LineKind::Solid,
                    vec![[180.0, 99.0], [110.0, 20.0]],
                ),
            ],
            missing: None,
            lane_width_m: Some(3.6),
            ego_offset_m: Some(0.0),
            path: PathSource::Lanes,
            ego_speed: None,
            scale_ready: true,
        };
        draw_road(&mut image, &road);
        // Inside the lane: tinted green; outside: untouched.
        let inside = image.get_pixel(100, 80).0;
        assert!(inside[1] > 120 && inside[0] < 100, "{inside:?}");
        assert_eq!(image.get_pixel(5, 50).0, [100, 100, 100]);
        // The solid line is drawn all along; the dashed one only in part.
        let drawn = |u_of: &dyn Fn(f32) -> f32| {
            (25..95)
                .filter(|&v| image.get_pixel(u_of(v as f32) as u32, v).0 == [0, 230, 120])
                .count()
        };
        let solid = drawn(&|v| 180.0 - (99.0 - v) * 70.0 / 79.0);
        let dashed = drawn(&|v| 20.0 + (99.0 - v) * 70.0 / 79.0);
        assert!(solid >= 68, "{solid}");
        assert!(dashed > 15 && dashed < 55, "{dashed}");
    }
}
