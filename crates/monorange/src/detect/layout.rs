//! The output layouts of common YOLO ONNX exports, held as data.

/// How a detector's output tensor is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputLayout {
    /// YOLOv8 / v11 / v12: `[1, 4 + C, N]`, rows `cx, cy, w, h, score_0 .. score_C-1`.
    ChannelsFirst {
        /// Classes the model scores.
        num_classes: usize,
    },
    /// The same values transposed: `[1, N, 4 + C]`.
    ChannelsLast {
        /// Classes the model scores.
        num_classes: usize,
    },
    /// YOLOv5 / v7: `[1, N, 5 + C]`, `cx, cy, w, h, objectness, class scores`.
    WithObjectness {
        /// Classes the model scores.
        num_classes: usize,
    },
    /// End-to-end exports with NMS inside (YOLOv10, `nms=True`): `[1, K, 6]`,
    /// `x1, y1, x2, y2, score, class_id`.
    EndToEnd,
}

impl OutputLayout {
    /// Recognises the layout from the output shape and, when the model names its
    /// classes, their count (which settles the ambiguous cases).
    pub fn from_shape(shape: &[usize], num_classes: Option<usize>) -> Result<OutputLayout, String> {
        let refuse = |why: &str| {
            format!(
                "unsupported detector output shape {shape:?} ({why}); expected [1, 4+C, N] (YOLOv8/v11/v12), \
                 [1, N, 5+C] (YOLOv5) or [1, K, 6] (end-to-end)"
            )
        };
        let (a, b) = match shape {
            [1, a, b] => (*a, *b),
            [a, b] => (*a, *b),
            _ => return Err(refuse("not a batch-1 matrix")),
        };
        match num_classes {
            Some(nc) => {
                if a == 4 + nc && b != 4 + nc {
                    Ok(OutputLayout::ChannelsFirst { num_classes: nc })
                } else if b == 5 + nc {
                    Ok(OutputLayout::WithObjectness { num_classes: nc })
                } else if b == 4 + nc {
                    Ok(OutputLayout::ChannelsLast { num_classes: nc })
                } else if b == 6 {
                    Ok(OutputLayout::EndToEnd)
                } else {
                    Err(refuse(&format!("does not fit the model's {nc} class names")))
                }
            }
            None => {
                if b == 6 && a > 6 {
                    Ok(OutputLayout::EndToEnd)
                } else if a < b && a > 4 {
                    Ok(OutputLayout::ChannelsFirst { num_classes: a - 4 })
                } else if b > 5 {
                    Ok(OutputLayout::WithObjectness { num_classes: b - 5 })
                } else {
                    Err(refuse("too few values per box"))
                }
            }
        }
    }

    /// Number of classes the layout scores; `None` for end-to-end outputs.
    pub fn num_classes(&self) -> Option<usize> {
        match self {
            OutputLayout::ChannelsFirst { num_classes }
            | OutputLayout::ChannelsLast { num_classes }
            | OutputLayout::WithObjectness { num_classes } => Some(*num_classes),
            OutputLayout::EndToEnd => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recognises_common_exports() {
        use OutputLayout::*;
        assert_eq!(
            OutputLayout::from_shape(&[1, 84, 8400], Some(80)),
            Ok(ChannelsFirst { num_classes: 80 })
        );
        assert_eq!(
            OutputLayout::from_shape(&[1, 84, 8400], None),
            Ok(ChannelsFirst { num_classes: 80 })
        );
        assert_eq!(
            OutputLayout::from_shape(&[1, 8400, 84], Some(80)),
            Ok(ChannelsLast { num_classes: 80 })
        );
        assert_eq!(
            OutputLayout::from_shape(&[1, 25200, 85], Some(80)),
            Ok(WithObjectness { num_classes: 80 })
        );
        assert_eq!(
            OutputLayout::from_shape(&[1, 25200, 85], None),
            Ok(WithObjectness { num_classes: 80 })
        );
        assert_eq!(OutputLayout::from_shape(&[1, 300, 6], Some(80)), Ok(EndToEnd));
        assert_eq!(OutputLayout::from_shape(&[1, 300, 6], None), Ok(EndToEnd));
    }

    #[test]
    fn refuses_unexpected_shapes_naming_them() {
        let err = OutputLayout::from_shape(&[1, 3, 4, 5], None).unwrap_err();
        assert!(err.contains("[1, 3, 4, 5]"), "{err}");
        let err = OutputLayout::from_shape(&[1, 50, 8400], Some(80)).unwrap_err();
        assert!(err.contains("[1, 50, 8400]") && err.contains("80 class"), "{err}");
    }
}
