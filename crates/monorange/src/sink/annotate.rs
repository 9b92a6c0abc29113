//! Draws boxes and labels (class, score, distance in metres) onto a frame.

use image::Rgb;

use super::font::{draw_text, text_width, GLYPH_PX};
use super::{FrameResult, MeasuredObject};
use crate::frame::RgbImage;

fn class_color(class_name: &str) -> Rgb<u8> {
    match class_name {
        "car" => Rgb([0, 200, 255]),
        "truck" => Rgb([255, 160, 0]),
        "bus" => Rgb([255, 220, 0]),
        "person" => Rgb([255, 60, 60]),
        "bicycle" => Rgb([80, 255, 80]),
        "motorcycle" => Rgb([200, 80, 255]),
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

/// Objects in our path are outlined in this colour, and warnings written in it.
const IN_PATH_COLOR: Rgb<u8> = Rgb([255, 0, 0]);

fn fill_rect(image: &mut RgbImage, x1: i64, y1: i64, x2: i64, y2: i64, color: Rgb<u8>) {
    let (w, h) = (image.width() as i64, image.height() as i64);
    for y in y1.max(0)..y2.min(h) {
        for x in x1.max(0)..x2.min(w) {
            image.put_pixel(x as u32, y as u32, color);
        }
    }
}

/// Text scale for a frame: 16 px glyphs up to 720 rows, 24 px at 1080.
fn text_scale(height: u32) -> u32 {
    (height / 360).max(2)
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

/// Where a label goes: above its box, else stacked higher, else just inside the
/// box's top edge, choosing the first place that hides no earlier label.
fn place_label(placed: &[Rect], box_x1: i64, box_y1: i64, tw: i64, th: i64, image_w: i64) -> Rect {
    let x1 = box_x1.min(image_w - tw).max(0);
    let at = |y: i64| Rect {
        x1,
        y1: y,
        x2: x1 + tw,
        y2: y + th,
    };
    let candidates = (1..=3)
        .map(|k| box_y1 - k * th)
        .filter(|y| *y >= 0)
        .chain([box_y1, box_y1 + th]);
    let mut first = None;
    for y in candidates {
        let r = at(y);
        if !placed.iter().any(|p| p.overlaps(&r)) {
            return r;
        }
        first.get_or_insert(r);
    }
    first.unwrap_or_else(|| at(box_y1.max(0)))
}

/// Draws every object of `result` onto `image`.
pub fn draw_frame(image: &mut RgbImage, result: &FrameResult) {
    let scale = text_scale(image.height());
    let thickness = (image.height() as i64 / 250).max(2);
    let pad = scale as i64;
    for object in &result.objects {
        let b = &object.detection.bbox;
        let color = class_color(&object.detection.class_name);
        let (x1, y1, x2, y2) = (b.x1 as i64, b.y1 as i64, b.x2 as i64, b.y2 as i64);
        fill_rect(image, x1, y1, x2, y1 + thickness, color);
        fill_rect(image, x1, y2 - thickness, x2, y2, color);
        fill_rect(image, x1, y1, x1 + thickness, y2, color);
        fill_rect(image, x2 - thickness, y1, x2, y2, color);
        if object.track.as_ref().is_some_and(|t| t.in_path) {
            // A second, outer frame marks the object in our lane.
            let t2 = 2 * thickness;
            fill_rect(image, x1 - t2, y1 - t2, x2 + t2, y1 - thickness, IN_PATH_COLOR);
            fill_rect(image, x1 - t2, y2 + thickness, x2 + t2, y2 + t2, IN_PATH_COLOR);
            fill_rect(image, x1 - t2, y1 - t2, x1 - thickness, y2 + t2, IN_PATH_COLOR);
            fill_rect(image, x2 + thickness, y1 - t2, x2 + t2, y2 + t2, IN_PATH_COLOR);
        }
    }
    // Labels after all boxes, nearest objects first so theirs get the best places.
    let mut order: Vec<&MeasuredObject> = result.objects.iter().collect();
    order.sort_by(|a, b| {
        let d = |o: &MeasuredObject| o.distance.as_ref().map_or(f64::INFINITY, |d| d.meters);
        d(a).total_cmp(&d(b))
    });
    let mut placed: Vec<Rect> = Vec::new();
    for object in order {
        let b = &object.detection.bbox;
        let color = class_color(&object.detection.class_name);
        let text = label_text(object);
        let tw = text_width(&text, scale) as i64 + 2 * pad;
        let th = (GLYPH_PX * scale) as i64 + 2 * pad;
        let r = place_label(&placed, b.x1 as i64, b.y1 as i64, tw, th, image.width() as i64);
        fill_rect(image, r.x1, r.y1, r.x2, r.y2, color);
        draw_text(image, r.x1 + pad, r.y1 + pad, &text, scale, Rgb([0, 0, 0]));
        placed.push(r);
    }
    // Warnings as a banner across the top, over everything else.
    let th = (GLYPH_PX * scale) as i64 + 2 * pad;
    for (k, w) in result.warnings.iter().enumerate() {
        let text = w.message.to_uppercase();
        let y = k as i64 * th;
        fill_rect(
            image,
            0,
            y,
            text_width(&text, scale) as i64 + 2 * pad,
            y + th,
            IN_PATH_COLOR,
        );
        draw_text(image, pad, y + pad, &text, scale, Rgb([255, 255, 255]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Detection;
    use crate::frame::Distance;
    use crate::geometry::BBox;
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

    #[test]
    fn labels_of_neighbouring_boxes_do_not_overlap() {
        let first = place_label(&[], 100, 100, 200, 20, 1280);
        let second = place_label(&[first], 150, 100, 200, 20, 1280);
        assert!(!first.overlaps(&second));
        assert_eq!(first.y1, 80);
        assert_eq!(second.y1, 60);
    }
}
