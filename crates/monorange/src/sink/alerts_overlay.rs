//! The driver's figures over the video: the headway to the lead, large in the top
//! right corner once it is 2.5 s or less (grey, amber for an advisory, red for an
//! alert), and a lane departure as a banner naming the side.

use image::Rgb;

use super::canvas::Canvas;
use super::font::{draw_text, line_height, text_width};
use crate::frame::FrameResult;
use crate::frame::{AlertKind, AlertLevel, DepartureSide};

const SHOWN: Rgb<u8> = Rgb([70, 70, 70]);
const ADVISORY: Rgb<u8> = Rgb([230, 150, 0]);
const ALERT: Rgb<u8> = Rgb([220, 0, 0]);
const WHITE: Rgb<u8> = Rgb([255, 255, 255]);

/// Text `text` at `px` on a box of `color`, its top right corner at (`right`, `top`).
fn tag<C: Canvas + ?Sized>(image: &mut C, right: i64, top: i64, text: &str, px: f32, color: Rgb<u8>) -> i64 {
    let pad = (px / 4.0).round() as i64;
    let w = text_width(text, px).ceil() as i64 + 2 * pad;
    let h = line_height(px).ceil() as i64 + 2 * pad;
    image.fill_rect(right - w, top, right, top + h, color);
    draw_text(image, (right - w + pad) as f32, (top + pad) as f32, text, px, WHITE);
    h
}

/// Draws the headway figure and any lane departure onto `image`.
pub fn draw_alerts<C: Canvas + ?Sized>(image: &mut C, result: &FrameResult) {
    let big = (image.height() as f32 / 12.0).max(24.0);
    let right = image.width() as i64 - (big / 3.0) as i64;
    let mut top = (big / 3.0) as i64;
    if let Some(h) = result.headway.filter(|h| h.shown) {
        let level = result
            .alerts
            .iter()
            .find(|a| a.kind == AlertKind::Headway)
            .map(|a| a.level)
            .or(h.level);
        let color = match level {
            Some(AlertLevel::Alert) => ALERT,
            Some(AlertLevel::Advisory) => ADVISORY,
            None => SHOWN,
        };
        top += tag(image, right, top, &format!("{:.1} s", h.headway_s), big, color) + (big / 4.0) as i64;
    }
    for a in result.alerts.iter().filter(|a| a.kind == AlertKind::LaneDeparture) {
        let text = match a.side {
            Some(DepartureSide::Left) => "< LANE",
            Some(DepartureSide::Right) => "LANE >",
            None => "LANE",
        };
        top += tag(image, right, top, text, big * 0.7, ALERT);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::TrackId;
    use crate::frame::{Alert, Headway};
    use crate::picture::RgbImage;

    fn headway(headway_s: f64, shown: bool, level: Option<AlertLevel>) -> Headway {
        Headway {
            track_id: TrackId(1),
            headway_s,
            shown,
            level,
        }
    }

    /// The colour in the figure's corner.
    fn corner(result: &FrameResult) -> [u8; 3] {
        let mut image = RgbImage::new(640, 360);
        draw_alerts(&mut image, result);
        image.get_pixel(626, 14).0
    }

    #[test]
    fn the_headway_figure_shows_its_level_and_only_when_shown() {
        let mut r = FrameResult {
            headway: Some(headway(3.0, false, None)),
            ..Default::default()
        };
        assert_eq!(corner(&r), [0, 0, 0], "above 2.5 s: nothing drawn");
        r.headway = Some(headway(1.8, true, Some(AlertLevel::Advisory)));
        assert_eq!(corner(&r), ADVISORY.0);
        // The alert's held level wins over the frame's.
        r.alerts.push(Alert {
            kind: AlertKind::Headway,
            level: AlertLevel::Alert,
            since_ms: 0.0,
            track_id: Some(TrackId(1)),
            side: None,
        });
        assert_eq!(corner(&r), ALERT.0);
        r.headway = Some(headway(2.3, true, None));
        r.alerts.clear();
        assert_eq!(corner(&r), SHOWN.0);
    }
}
