//! Draws boxes and labels (class, score, distance in metres) onto a frame.

use image::Rgb;

use super::canvas::Canvas;
use super::font::{draw_text, line_height, text_width};
use super::{FrameResult, MeasuredObject};

/// A class's colour in every drawing of it (the video, the recordings' annotations).
pub(super) fn class_color(class_name: &str) -> Rgb<u8> {
    match class_name {
        "car" => Rgb([0, 200, 255]),
        "truck" => Rgb([255, 160, 0]),
        "bus" => Rgb([255, 220, 0]),
        "person" => Rgb([255, 60, 60]),
        "bicycle" | "cyclist" => Rgb([80, 255, 80]),
        "motorcycle" | "motorcyclist" => Rgb([200, 80, 255]),
        _ => Rgb([220, 220, 220]),
    }
}

/// The label above a box: `car 0.91 12.3 m`; with tracking `#4 car 12.3 m TTC 3.2s`
/// (the id replaces the score, to keep labels about as wide as their boxes).
pub fn label_text(object: &MeasuredObject) -> String {
    let d = &object.detection;
    let mut text = match &object.track {
        Some(t) => format!("#{} {}", t.id.0, d.class_name),
        None => format!("{} {:.2}", d.class_name, d.score),
    };
    if let Some(dist) = &object.distance {
        text.push_str(&format!(" {:.1} m", dist.meters));
    }
    match object.track.as_ref().and_then(|t| t.ttc_s) {
        Some(ttc) if ttc < 10.0 => text.push_str(&format!(" TTC {ttc:.1}s")),
        Some(ttc) => text.push_str(&format!(" TTC {ttc:.0}s")),
        None => {}
    }
    text
}

/// Shorter labels for crowded scenes, longest first; the distance stays in all of
/// them (it is what the label is for).
fn label_variants(object: &MeasuredObject) -> Vec<String> {
    let full = label_text(object);
    let distance = object.distance.as_ref().map(|d| format!("{:.1} m", d.meters));
    let ttc = object
        .track
        .as_ref()
        .and_then(|t| t.ttc_s)
        .map(|ttc| format!(" TTC {ttc:.0}s"))
        .unwrap_or_default();
    let mut out = vec![full];
    if let Some(d) = distance {
        let id = object
            .track
            .as_ref()
            .map(|t| format!("#{} ", t.id.0))
            .unwrap_or_default();
        for short in [format!("{id}{d}{ttc}"), d] {
            if !out.contains(&short) {
                out.push(short);
            }
        }
    }
    out
}

/// The lead vehicle is outlined in this colour, and warnings written in it.
const LEAD_COLOR: Rgb<u8> = Rgb([255, 0, 0]);

/// Text height for a frame: 14 px on KITTI's 375 rows, 20 px at 720, 30 px at 1080.
fn text_px(height: u32) -> f32 {
    (height as f32 / 36.0).max(14.0)
}

/// A label's rectangle, for keeping labels apart.
#[derive(Clone, Copy)]
struct Rect {
    x1: i64,
    y1: i64,
    x2: i64,
    y2: i64,
}

impl Rect {
    fn overlaps(&self, o: &Rect) -> bool {
        self.x1 < o.x2 && o.x1 < self.x2 && self.y1 < o.y2 && o.y1 < self.y2
    }
}

/// The places a label may take for a box, best first: just above it, stacked
/// higher, just inside its top edge, below it, each also slid left or right.
fn candidate_places(b: (i64, i64, i64, i64), tw: i64, th: i64, image_w: i64, image_h: i64) -> Vec<Rect> {
    let (x1, y1, x2, y2) = b;
    let xs = [x1, x2 - tw, x1 - tw / 2, x1 + tw / 2];
    let ys = [y1 - th, y1 - 2 * th, y1 - 3 * th, y1, y1 + th, y2, y2 - th];
    let mut out = Vec::new();
    for y in ys {
        for x in xs {
            let x = x.min(image_w - tw).max(0);
            let y = y.min(image_h - th).max(0);
            let r = Rect {
                x1: x,
                y1: y,
                x2: x + tw,
                y2: y + th,
            };
            out.push(r);
        }
    }
    out
}

/// Where each label goes and what it says, in the order given (the nearest objects
/// first get the best places): the longest text that fits somewhere free; failing
/// that, the shortest at its best place (only scenes of dozens of objects get there).
fn layout_labels(
    objects: Vec<&MeasuredObject>,
    width: u32,
    height: u32,
    px: f32,
) -> Vec<(&MeasuredObject, Rect, String)> {
    let pad = (px / 6.0).round() as i64;
    let th = line_height(px).ceil() as i64 + 2 * pad;
    let (w, h) = (width as i64, height as i64);
    let mut out: Vec<(&MeasuredObject, Rect, String)> = Vec::new();
    for object in objects {
        let b = &object.detection.bbox;
        let bounds = (b.x1 as i64, b.y1 as i64, b.x2 as i64, b.y2 as i64);
        let sized: Vec<(String, i64)> = label_variants(object)
            .into_iter()
            .map(|t| {
                let tw = text_width(&t, px).ceil() as i64 + 2 * pad;
                (t, tw)
            })
            .collect();
        let free = sized.iter().find_map(|(text, tw)| {
            candidate_places(bounds, *tw, th, w, h)
                .into_iter()
                .find(|r| !out.iter().any(|(_, p, _)| p.overlaps(r)))
                .map(|r| (text.clone(), r))
        });
        let (text, r) = free.unwrap_or_else(|| {
            let (text, tw) = sized.last().cloned().unwrap_or_default();
            (text, candidate_places(bounds, tw, th, w, h)[0])
        });
        out.push((object, r, text));
    }
    out
}

/// Draws the road's lanes and every object of `result` onto `image`.
pub fn draw_frame<C: Canvas + ?Sized>(image: &mut C, result: &FrameResult) {
    if let Some(road) = &result.road {
        super::road_overlay::draw_road(image, road);
    }
    let px = text_px(image.height());
    let thickness = (image.height() as i64 / 250).max(2);
    let pad = (px / 6.0).round() as i64;
    let th = line_height(px).ceil() as i64 + 2 * pad;
    for object in &result.objects {
        let b = &object.detection.bbox;
        let color = class_color(&object.detection.class_name);
        let (x1, y1, x2, y2) = (b.x1 as i64, b.y1 as i64, b.x2 as i64, b.y2 as i64);
        image.fill_rect(x1, y1, x2, y1 + thickness, color);
        image.fill_rect(x1, y2 - thickness, x2, y2, color);
        image.fill_rect(x1, y1, x1 + thickness, y2, color);
        image.fill_rect(x2 - thickness, y1, x2, y2, color);
        if object.place.lead {
            // A second, outer frame and a tag under it mark the vehicle we follow.
            let t2 = 2 * thickness;
            let tag = "LEAD";
            let tw = text_width(tag, px).ceil() as i64 + 2 * pad;
            let mid = (x1 + x2) / 2;
            image.fill_rect(mid - tw / 2, y2 + t2, mid - tw / 2 + tw, y2 + t2 + th, LEAD_COLOR);
            draw_text(
                image,
                (mid - tw / 2 + pad) as f32,
                (y2 + t2 + pad) as f32,
                tag,
                px,
                Rgb([255, 255, 255]),
            );
            image.fill_rect(x1 - t2, y1 - t2, x2 + t2, y1 - thickness, LEAD_COLOR);
            image.fill_rect(x1 - t2, y2 + thickness, x2 + t2, y2 + t2, LEAD_COLOR);
            image.fill_rect(x1 - t2, y1 - t2, x1 - thickness, y2 + t2, LEAD_COLOR);
            image.fill_rect(x2 + thickness, y1 - t2, x2 + t2, y2 + t2, LEAD_COLOR);
        }
    }
    // Labels after all boxes, nearest objects first so theirs get the best places.
    let mut order: Vec<&MeasuredObject> = result.objects.iter().collect();
    order.sort_by(|a, b| {
        let d = |o: &MeasuredObject| o.distance.as_ref().map_or(f64::INFINITY, |d| d.meters);
        d(a).total_cmp(&d(b))
    });
    for (object, r, text) in layout_labels(order, image.width(), image.height(), px) {
        image.fill_rect(r.x1, r.y1, r.x2, r.y2, class_color(&object.detection.class_name));
        draw_text(
            image,
            (r.x1 + pad) as f32,
            (r.y1 + pad) as f32,
            &text,
            px,
            Rgb([0, 0, 0]),
        );
    }
    // Warnings as a banner across the top, over everything else.
    for (k, w) in result.warnings.iter().enumerate() {
        let text = w.message.to_uppercase();
        let y = k as i64 * th;
        image.fill_rect(0, y, text_width(&text, px).ceil() as i64 + 2 * pad, y + th, LEAD_COLOR);
        draw_text(image, pad as f32, (y + pad) as f32, &text, px, Rgb([255, 255, 255]));
    }
    super::alerts_overlay::draw_alerts(image, result);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Detection;
    use crate::frame::Distance;
    use crate::geometry::BBox;
    use crate::picture::RgbImage;
    use std::sync::Arc;

    #[test]
    fn label_carries_distance() {
        let object = MeasuredObject {
            detection: Detection {
                bbox: BBox::new(10.0, 40.0, 60.0, 80.0),
                score: 0.914,
                class_id: 2,
                class_name: Arc::from("car"),
            },
            distance: Some(Distance {
                meters: 12.34,
                sigma_m: None,
                method: crate::frame::DistanceMethod::PinholeHeight,
            }),
            track: None,
            bearing: None,
            place: Default::default(),
        };
        assert_eq!(label_text(&object), "car 0.91 12.3 m");
        let mut tracked = object.clone();
        tracked.track = Some(crate::frame::TrackInfo {
            id: crate::frame::TrackId(4),
            closing_speed_mps: Some(3.0),
            ttc_s: Some(4.11),
            in_path: true,
            raw_distance_m: Some(12.0),
        });
        assert_eq!(label_text(&tracked), "#4 car 12.3 m TTC 4.1s");
        let mut img = RgbImage::new(200, 100);
        draw_frame(
            &mut img,
            &FrameResult {
                objects: vec![object],
                ..Default::default()
            },
        );
        assert_eq!(img.get_pixel(30, 40).0, [0, 200, 255]);
    }

    fn car(x: f32, y: f32, meters: f64) -> MeasuredObject {
        MeasuredObject {
            detection: Detection {
                bbox: BBox::new(x, y, x + 40.0, y + 30.0),
                score: 0.8,
                class_id: 2,
                class_name: Arc::from("car"),
            },
            distance: Some(Distance {
                meters,
                sigma_m: None,
                method: crate::frame::DistanceMethod::Learned,
            }),
            track: None,
            bearing: None,
            place: Default::default(),
        }
    }

    #[test]
    fn a_dozen_crowded_cars_get_labels_that_cover_no_other_and_keep_their_distance() {
        // Twelve small cars shoulder to shoulder in a row, as down a parked street.
        let cars: Vec<MeasuredObject> = (0..12)
            .map(|i| car(400.0 + 35.0 * i as f32, 170.0, 10.0 + i as f64))
            .collect();
        let labels = layout_labels(cars.iter().collect(), 1242, 375, text_px(375));
        assert_eq!(labels.len(), 12);
        for (i, (_, a, text)) in labels.iter().enumerate() {
            assert!(text.ends_with(" m"), "{text}");
            assert!(a.x1 >= 0 && a.y1 >= 0 && a.x2 <= 1242 && a.y2 <= 375);
            for (_, b, other) in &labels[i + 1..] {
                assert!(!a.overlaps(b), "'{text}' covers '{other}'");
            }
        }
        // The nearest keep their whole label.
        assert_eq!(labels[0].2, "car 0.80 10.0 m");
    }
}
