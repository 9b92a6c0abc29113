//! Pure decoding of a detector output into scored boxes in network-input pixels.

use super::layout::OutputLayout;
use crate::backend::head::{REG_MAX, STRIDES};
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
    if let OutputLayout::ChannelsFirst { num_classes } = layout {
        if rows == head_rows(num_classes) {
            // Its rows are bins and logits, not boxes and scores.
            return Err(format!(
                "the model's output {shape:?} is a cut detection head; decode it with decode_heads"
            ));
        }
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

/// Rows of a cut head's output for `num_classes` (see [`crate::backend::head`]).
pub fn head_rows(num_classes: usize) -> usize {
    4 * REG_MAX + num_classes
}

/// Candidates from a cut detection head, `[1, 4 x 16 + C, N]` for an input of
/// `input_hw`: per anchor the best kept class logit (the sigmoid keeps the order),
/// and for the anchors that pass `conf` only, the box from the softmax expectation
/// of each side's 16 distance bins, in strides from the anchor's cell centre.
pub fn decode_heads(
    data: &[f32],
    shape: &[usize],
    num_classes: usize,
    (input_h, input_w): (usize, usize),
    conf: f32,
    keep_class: &dyn Fn(usize) -> bool,
) -> Result<Vec<Candidate>, String> {
    let levels: Vec<(usize, usize, usize)> = STRIDES
        .iter()
        .map(|&s| (input_w.div_ceil(s), input_h.div_ceil(s), s))
        .collect();
    let n: usize = levels.iter().map(|(w, h, _)| w * h).sum();
    let rows = head_rows(num_classes);
    if shape != [1, rows, n] || data.len() != rows * n {
        return Err(format!(
            "the model's head output has shape {shape:?} and {} values; a {input_h}x{input_w} input \
             gives [1, {rows}, {n}]",
            data.len()
        ));
    }
    let mut best = vec![(f32::MIN, 0usize); n];
    for c in (0..num_classes).filter(|&c| keep_class(c)) {
        let plane = &data[(4 * REG_MAX + c) * n..(4 * REG_MAX + c + 1) * n];
        for (slot, &logit) in best.iter_mut().zip(plane) {
            if logit > slot.0 {
                *slot = (logit, c);
            }
        }
    }
    let mut out = Vec::new();
    for (j, &(logit, class_id)) in best.iter().enumerate() {
        let score = 1.0 / (1.0 + (-logit).exp());
        if score < conf {
            continue;
        }
        let (mut k, mut level) = (j, 0);
        while k >= levels[level].0 * levels[level].1 {
            k -= levels[level].0 * levels[level].1;
            level += 1;
        }
        let (w, _, stride) = levels[level];
        let (cx, cy) = ((k % w) as f32 + 0.5, (k / w) as f32 + 0.5);
        // Left, top, right, bottom, in strides.
        let side = |s: usize| -> f32 {
            let bins = (0..REG_MAX).map(|b| data[(s * REG_MAX + b) * n + j]);
            let top = bins.clone().fold(f32::MIN, f32::max);
            let (mut sum, mut weighted) = (0.0, 0.0);
            for (b, v) in bins.enumerate() {
                let e = (v - top).exp();
                sum += e;
                weighted += e * b as f32;
            }
            weighted / sum
        };
        let s = stride as f32;
        out.push(Candidate {
            bbox: BBox::new(
                (cx - side(0)) * s,
                (cy - side(1)) * s,
                (cx + side(2)) * s,
                (cy + side(3)) * s,
            ),
            score,
            class_id,
        });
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
    fn a_cut_head_gives_the_box_of_its_bins_around_its_cell() {
        // A 64x64 input: levels of 8x8, 4x4 and 2x2 cells; two classes.
        let (n, rows) = (64 + 16 + 4, head_rows(2));
        let mut data = vec![0.0f32; rows * n];
        for row in data.chunks_exact_mut(n).skip(4 * REG_MAX) {
            row.fill(-10.0);
        }
        // Stride 16, cell (x 2, y 1): anchor 64 + 4 + 2, centre (40, 24) px.
        let j = 64 + 4 + 2;
        data[(4 * REG_MAX + 1) * n + j] = 2.0;
        data[(4 * REG_MAX) * n + j] = 1.0;
        // Sides of 1, 2, 3 and 0.5 strides: one sure bin each, two even ones for 0.5.
        for (side, bins) in [(0, &[1][..]), (1, &[2]), (2, &[3]), (3, &[0, 1])] {
            for b in 0..REG_MAX {
                data[(side * REG_MAX + b) * n + j] = if bins.contains(&b) { 30.0 } else { -30.0 };
            }
        }
        let out = decode_heads(&data, &[1, rows, n], 2, (64, 64), 0.25, ALL).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].class_id, 1);
        assert!((out[0].score - 1.0 / (1.0 + (-2.0f32).exp())).abs() < 1e-6);
        let b = out[0].bbox;
        let expected = [40.0 - 16.0, 24.0 - 32.0, 40.0 + 48.0, 24.0 + 8.0];
        for (got, want) in [b.x1, b.y1, b.x2, b.y2].into_iter().zip(expected) {
            assert!((got - want).abs() < 1e-3, "{b:?}");
        }
        // The filter's best class, and nothing below the threshold.
        let only_zero = |c: usize| c == 0;
        let out = decode_heads(&data, &[1, rows, n], 2, (64, 64), 0.25, &only_zero).unwrap();
        assert_eq!((out.len(), out[0].class_id), (1, 0));
        assert!(decode_heads(&data, &[1, rows, n], 2, (64, 64), 0.9, ALL)
            .unwrap()
            .is_empty());
        // The decoding of whole outputs refuses it rather than read bins as boxes.
        let err = decode(
            OutputLayout::ChannelsFirst { num_classes: 2 },
            &data,
            &[1, rows, n],
            0.25,
            ALL,
        )
        .unwrap_err();
        assert!(err.contains("cut detection head"), "{err}");
        // A head of another input size is an error naming both.
        let err = decode_heads(&data, &[1, rows, n], 2, (64, 96), 0.25, ALL).unwrap_err();
        assert!(err.contains("64x96") && err.contains("[1, 66, 126]"), "{err}");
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
