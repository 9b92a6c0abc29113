//! Pure decoding of a detector output into scored boxes in network-input pixels.

use super::layout::OutputLayout;
use crate::geometry::BBox;

/// A scored box before NMS, in network-input pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub bbox: BBox,
    pub score: f32,
    pub class_id: usize,
}

/// Keeps candidates with score ≥ `conf` whose class passes `keep_class`. An output
/// whose shape does not fit the layout is an error (a wrong model), never "nothing found".
pub fn decode(
    layout: OutputLayout,
    data: &[f32],
    shape: &[usize],
    conf: f32,
    keep_class: &dyn Fn(usize) -> bool,
) -> Result<Vec<Candidate>, String> {
    let (rows, cols) = match shape {
        [1, a, b] | [a, b] => (*a, *b),
        _ => {
            return Err(format!(
                "the model's output has shape {shape:?}; expected [1, rows, columns]"
            ))
        }
    };
    if data.len() < rows * cols {
        return Err(format!(
            "the model's output has {} values, fewer than its shape {shape:?} needs",
            data.len()
        ));
    }
    let min_cols = match layout {
        OutputLayout::EndToEnd => 6,
        OutputLayout::ChannelsLast { num_classes } => 4 + num_classes.min(1),
        OutputLayout::WithObjectness { num_classes } => 5 + num_classes.min(1),
        OutputLayout::ChannelsFirst { .. } => 0,
    };
    let min_rows = match layout {
        OutputLayout::ChannelsFirst { num_classes } => 4 + num_classes.min(1),
        _ => 0,
    };
    if cols < min_cols || rows < min_rows {
        return Err(format!(
            "the model's output shape {shape:?} does not fit the {layout:?} layout"
        ));
    }
    let mut out = Vec::new();
    match layout {
        OutputLayout::ChannelsFirst { num_classes } => {
            // rows = 4 + C values, cols = N anchors. Scan class planes row by row so
            // memory is read in order.
            let n = cols;
            let mut best = vec![(f32::MIN, 0usize); n];
            for c in 0..num_classes.min(rows.saturating_sub(4)) {
                if !keep_class(c) {
                    continue;
                }
                let plane = &data[(4 + c) * n..(5 + c) * n];
                for (slot, &s) in best.iter_mut().zip(plane) {
                    if s > slot.0 {
                        *slot = (s, c);
                    }
                }
            }
            for (j, &(score, class_id)) in best.iter().enumerate() {
                if score >= conf {
                    let bbox = BBox::from_center_size(data[j], data[n + j], data[2 * n + j], data[3 * n + j]);
                    out.push(Candidate { bbox, score, class_id });
                }
            }
        }
        OutputLayout::ChannelsLast { num_classes } | OutputLayout::WithObjectness { num_classes } => {
            let first = if matches!(layout, OutputLayout::WithObjectness { .. }) {
                5
            } else {
                4
            };
            for row in data.chunks_exact(cols).take(rows) {
                let objectness = if first == 5 { row[4] } else { 1.0 };
                if objectness < conf {
                    continue;
                }
                let mut best = (f32::MIN, 0usize);
                for (c, &s) in row[first..].iter().take(num_classes).enumerate() {
                    if s > best.0 && keep_class(c) {
                        best = (s, c);
                    }
                }
                let score = best.0 * objectness;
                if score >= conf {
                    let bbox = BBox::from_center_size(row[0], row[1], row[2], row[3]);
                    out.push(Candidate {
                        bbox,
                        score,
                        class_id: best.1,
                    });
                }
            }
        }
        OutputLayout::EndToEnd => {
            for row in data.chunks_exact(cols).take(rows) {
                if row[4] < conf || !row[5].is_finite() || row[5] < 0.0 {
                    continue;
                }
                let class_id = row[5].round() as usize;
                if keep_class(class_id) {
                    out.push(Candidate {
                        bbox: BBox::new(row[0], row[1], row[2], row[3]),
                        score: row[4],
                        class_id,
                    });
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: &dyn Fn(usize) -> bool = &|_| true;

    /// Builds a [1, 4+C, N] tensor from per-anchor rows.
    fn channels_first(anchors: &[[f32; 7]]) -> (Vec<f32>, Vec<usize>) {
        let n = anchors.len();
        let mut data = vec![0.0; 7 * n];
        for (j, a) in anchors.iter().enumerate() {
            for (r, v) in a.iter().enumerate() {
                data[r * n + j] = *v;
            }
        }
        (data, vec![1, 7, n])
    }

    #[test]
    fn decodes_channels_first() {
        let (data, shape) = channels_first(&[
            [100.0, 50.0, 20.0, 10.0, 0.1, 0.9, 0.2],
            [10.0, 10.0, 4.0, 4.0, 0.1, 0.1, 0.1],
        ]);
        let out = decode(OutputLayout::ChannelsFirst { num_classes: 3 }, &data, &shape, 0.25, ALL).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].class_id, 1);
        assert!((out[0].score - 0.9).abs() < 1e-6);
        assert_eq!(out[0].bbox, BBox::new(90.0, 45.0, 110.0, 55.0));
    }

    #[test]
    fn class_filter_picks_best_allowed_class() {
        let (data, shape) = channels_first(&[[100.0, 50.0, 20.0, 10.0, 0.3, 0.9, 0.2]]);
        let only_zero = |c: usize| c == 0;
        let out = decode(
            OutputLayout::ChannelsFirst { num_classes: 3 },
            &data,
            &shape,
            0.25,
            &only_zero,
        )
        .unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].class_id, 0);
        assert!((out[0].score - 0.3).abs() < 1e-6);
    }

    #[test]
    fn decodes_channels_last() {
        let data = vec![100.0, 50.0, 20.0, 10.0, 0.1, 0.9, 0.2];
        let out = decode(
            OutputLayout::ChannelsLast { num_classes: 3 },
            &data,
            &[1, 1, 7],
            0.25,
            ALL,
        )
        .unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].class_id, 1);
    }

    #[test]
    fn decodes_objectness_layout() {
        // objectness 0.8 x class score 0.5 = 0.4
        let data = vec![
            100.0, 50.0, 20.0, 10.0, 0.8, 0.1, 0.5, //
            10.0, 10.0, 4.0, 4.0, 0.2, 0.9, 0.9, // objectness below threshold
        ];
        let out = decode(
            OutputLayout::WithObjectness { num_classes: 2 },
            &data,
            &[1, 2, 7],
            0.25,
            ALL,
        )
        .unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].class_id, 1);
        assert!((out[0].score - 0.4).abs() < 1e-6);
    }

    #[test]
    fn decodes_end_to_end() {
        let data = vec![
            1.0, 2.0, 30.0, 40.0, 0.9, 2.0, //
            5.0, 5.0, 9.0, 9.0, 0.1, 0.0,
        ];
        let out = decode(OutputLayout::EndToEnd, &data, &[1, 2, 6], 0.25, ALL).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].class_id, 2);
        assert_eq!(out[0].bbox, BBox::new(1.0, 2.0, 30.0, 40.0));
    }

    #[test]
    fn wrong_shapes_are_errors_not_empty_frames() {
        let err = decode(OutputLayout::EndToEnd, &[1.0, 2.0], &[1, 2, 6], 0.25, ALL).unwrap_err();
        assert!(err.contains("fewer"), "{err}");
        let err = decode(OutputLayout::EndToEnd, &[0.0; 8], &[2, 2, 2], 0.25, ALL).unwrap_err();
        assert!(err.contains("[2, 2, 2]"), "{err}");
        let err = decode(OutputLayout::EndToEnd, &[0.0; 8], &[1, 2, 4], 0.25, ALL).unwrap_err();
        assert!(err.contains("layout"), "{err}");
    }
}
