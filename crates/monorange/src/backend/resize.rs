//! Runs a static YOLO export at another input size by rewriting the few constants
//! that bake its grid in. An Ultralytics export with `dynamic=False` fixes the input
//! size in:
//! - the graph's input and output shapes,
//! - the `Reshape` targets of area attention (`[area, tokens / area, heads, C]` and
//!   `[1, rows, columns, C]` per stride),
//! - the head's DFL reshapes (`[1, 4, 16, anchors]`, `[1, 4, anchors]`),
//! - the box decoder's anchor points `(1, 2, anchors)` (cell centres at +0.5) and
//!   strides `(1, anchors)`, for strides 8, 16 and 32.
//!
//! Each is recognised by its value at the model's own size and recomputed for the
//! new one; shape annotations of inner tensors are dropped for the runtime to infer
//! again. A model with anything else of the old size in it is refused, so a rewrite
//! never runs silently wrong: the caller falls back to the model's own size.

use super::head::STRIDES;
use super::onnx_fields::*;
use super::proto::{self, Field, Value};

/// How a model's input size is declared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeclaredInput {
    /// Height and width are dynamic axes: the runtime takes any size.
    Dynamic,
    /// A fixed height and width.
    Static { height: usize, width: usize },
}

/// The input size the graph declares for its first input.
pub fn declared_input(model: &[u8]) -> Result<DeclaredInput, String> {
    let fields = proto::parse(model).ok_or("not a readable ONNX protobuf")?;
    let graph = sub_message(&fields, MODEL_GRAPH).ok_or("the model has no graph")?;
    let input = graph
        .iter()
        .find(|f| f.number == GRAPH_INPUT)
        .and_then(|f| f.payload())
        .ok_or("the graph has no input")?;
    let dims = value_info_dims(input).ok_or("the input is not a tensor of known rank")?;
    match dims.as_slice() {
        [_, _, Some(h), Some(w)] => Ok(DeclaredInput::Static {
            height: *h as usize,
            width: *w as usize,
        }),
        [_, _, _, _] => Ok(DeclaredInput::Dynamic),
        other => Err(format!(
            "expected an image input [N, 3, H, W], got rank {}",
            other.len()
        )),
    }
}

/// The anchor grid of one input size.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Grid {
    height: usize,
    width: usize,
}

impl Grid {
    fn cells(&self, stride: usize) -> (usize, usize) {
        (self.height / stride, self.width / stride)
    }

    fn tokens(&self, stride: usize) -> usize {
        let (h, w) = self.cells(stride);
        h * w
    }

    fn anchors(&self) -> usize {
        STRIDES.iter().map(|&s| self.tokens(s)).sum()
    }

    /// `(1, 2, anchors)`: every x, then every y, of the cell centres, stride by stride.
    fn anchor_points(&self) -> Vec<f32> {
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for s in STRIDES {
            let (h, w) = self.cells(s);
            for y in 0..h {
                for x in 0..w {
                    xs.push(x as f32 + 0.5);
                    ys.push(y as f32 + 0.5);
                }
            }
        }
        xs.extend(ys);
        xs
    }

    /// `(1, anchors)`: each anchor's stride.
    fn anchor_strides(&self) -> Vec<f32> {
        STRIDES
            .iter()
            .flat_map(|&s| std::iter::repeat_n(s as f32, self.tokens(s)))
            .collect()
    }
}

/// Why a size cannot be used with a model that otherwise rewrites.
pub fn check_size(height: usize, width: usize) -> Result<(), String> {
    let stride = STRIDES[STRIDES.len() - 1];
    if height == 0 || width == 0 || !height.is_multiple_of(stride) || !width.is_multiple_of(stride) {
        return Err(format!(
            "{height}x{width} is not a multiple of the stride {stride} on both sides"
        ));
    }
    Ok(())
}

/// The model, rewritten for an input of `height` x `width` pixels.
pub fn resize(model: &[u8], height: usize, width: usize) -> Result<Vec<u8>, String> {
    check_size(height, width)?;
    let DeclaredInput::Static {
        height: old_h,
        width: old_w,
    } = declared_input(model)?
    else {
        return Err("its input size is dynamic already".into());
    };
    let old = Grid {
        height: old_h,
        width: old_w,
    };
    check_size(old_h, old_w).map_err(|e| format!("its own size {e}"))?;
    let new = Grid { height, width };
    let fields = proto::parse(model).ok_or("not a readable ONNX protobuf")?;
    let mut out = Vec::with_capacity(fields.len());
    for f in fields {
        match f.number {
            MODEL_GRAPH => {
                let graph = proto::parse(f.payload().ok_or("a malformed graph")?).ok_or("a malformed graph")?;
                out.push(Field::bytes(
                    MODEL_GRAPH,
                    proto::encode(&resize_graph(graph, &old, &new)?),
                ));
            }
            MODEL_METADATA => out.push(resize_metadata(f, &new)),
            _ => out.push(f),
        }
    }
    Ok(proto::encode(&out))
}

fn resize_graph<'a>(graph: Vec<Field<'a>>, old: &Grid, new: &Grid) -> Result<Vec<Field<'a>>, String> {
    let shape_inputs = reshape_shape_inputs(&graph);
    let mut decoder_constants = 0;
    let mut out = Vec::with_capacity(graph.len());
    for f in graph {
        let payload = f.payload();
        match f.number {
            // Inner shapes are for the old size; the runtime infers them again.
            GRAPH_VALUE_INFO => {}
            GRAPH_INPUT if is_first(&out, GRAPH_INPUT) => {
                let info = payload.ok_or("a malformed input")?;
                let resized = resize_value_info(info, |d, axis| match axis {
                    2 => Some(new.height as i64),
                    3 => Some(new.width as i64),
                    _ => Some(d),
                })?;
                out.push(Field::bytes(GRAPH_INPUT, resized));
            }
            GRAPH_OUTPUT => {
                let info = payload.ok_or("a malformed output")?;
                let anchors = old.anchors() as i64;
                let resized =
                    resize_value_info(info, |d, _| Some(if d == anchors { new.anchors() as i64 } else { d }))?;
                out.push(Field::bytes(GRAPH_OUTPUT, resized));
            }
            GRAPH_INITIALIZER => {
                let tensor = payload.ok_or("a malformed initializer")?;
                match resize_initializer(tensor, &shape_inputs, old, new)? {
                    Rewritten::Unchanged => out.push(f),
                    Rewritten::Shape(bytes) => out.push(Field::bytes(GRAPH_INITIALIZER, bytes)),
                    Rewritten::Decoder(bytes) => {
                        decoder_constants += 1;
                        out.push(Field::bytes(GRAPH_INITIALIZER, bytes));
                    }
                }
            }
            _ => out.push(f),
        }
    }
    if decoder_constants == 0 {
        return Err(format!(
            "no anchor constants of its {}x{} grid found: not a static Ultralytics detection export",
            old.height, old.width
        ));
    }
    Ok(out)
}

fn is_first(out: &[Field], number: u64) -> bool {
    !out.iter().any(|f| f.number == number)
}

/// Names of the tensors that `Reshape` nodes take as their target shape.
fn reshape_shape_inputs(graph: &[Field]) -> std::collections::HashSet<String> {
    let mut names = std::collections::HashSet::new();
    for node in graph.iter().filter(|f| f.number == GRAPH_NODE) {
        let Some(fields) = node.payload().and_then(proto::parse) else {
            continue;
        };
        if proto::string(&fields, NODE_OP_TYPE).as_deref() != Some("Reshape") {
            continue;
        }
        if let Some(shape) = fields.iter().filter(|f| f.number == NODE_INPUT).nth(1) {
            if let Some(name) = shape.payload().and_then(|p| std::str::from_utf8(p).ok()) {
                names.insert(name.to_string());
            }
        }
    }
    names
}

enum Rewritten {
    Unchanged,
    Shape(Vec<u8>),
    Decoder(Vec<u8>),
}

fn resize_initializer(
    tensor: &[u8],
    shape_inputs: &std::collections::HashSet<String>,
    old: &Grid,
    new: &Grid,
) -> Result<Rewritten, String> {
    let fields = proto::parse(tensor).ok_or("a malformed initializer")?;
    let name = proto::string(&fields, TENSOR_NAME).unwrap_or_default();
    let dims = proto::repeated_varints(&fields, TENSOR_DIMS).ok_or_else(|| format!("{name}: malformed dims"))?;
    let data_type = proto::repeated_varints(&fields, TENSOR_DATA_TYPE)
        .and_then(|v| v.first().copied())
        .unwrap_or(0);
    let old_anchors = old.anchors() as i64;
    let is_shape = shape_inputs.contains(&name) && data_type == INT64 && dims.len() == 1;
    if !is_shape && !dims.contains(&old_anchors) {
        return Ok(Rewritten::Unchanged);
    }
    if proto::repeated_varints(&fields, TENSOR_DATA_LOCATION).is_some_and(|v| v.contains(&1)) {
        return Err(format!("{name} is stored outside the model file"));
    }
    if is_shape {
        let shape = int64_values(&fields).ok_or_else(|| format!("{name}: unreadable shape values"))?;
        return Ok(match resized_shape(&shape, old, new)? {
            Some(s) => Rewritten::Shape(replace_data(fields, &[s.len() as i64], &i64_bytes(&s))),
            None => Rewritten::Unchanged,
        });
    }
    let values = (data_type == FLOAT)
        .then(|| float_values(&fields))
        .flatten()
        .ok_or_else(|| {
            format!("{name} of shape {dims:?} depends on the input size in a way this rewrite does not know")
        })?;
    let close = |a: &[f32], b: &[f32]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-3);
    let anchors = new.anchors() as i64;
    if dims == [1, 2, old_anchors] && close(&values, &old.anchor_points()) {
        let bytes = f32_bytes(&new.anchor_points());
        return Ok(Rewritten::Decoder(replace_data(fields, &[1, 2, anchors], &bytes)));
    }
    if dims == [1, old_anchors] && close(&values, &old.anchor_strides()) {
        let bytes = f32_bytes(&new.anchor_strides());
        return Ok(Rewritten::Decoder(replace_data(fields, &[1, anchors], &bytes)));
    }
    Err(format!(
        "{name} of shape {dims:?} holds values of the {}x{} grid that this rewrite does not know",
        old.height, old.width
    ))
}

/// A reshape target for the new size, or `None` when it does not depend on it.
fn resized_shape(shape: &[i64], old: &Grid, new: &Grid) -> Result<Option<Vec<i64>>, String> {
    let old_anchors = old.anchors() as i64;
    if shape.contains(&old_anchors) {
        let anchors = new.anchors() as i64;
        return Ok(Some(
            shape
                .iter()
                .map(|&d| if d == old_anchors { anchors } else { d })
                .collect(),
        ));
    }
    let [a, b, c, d] = *shape else { return Ok(None) };
    for s in STRIDES {
        // Area attention: [area, tokens / area, heads, channels].
        if a > 0 && b > 0 && (a * b) as usize == old.tokens(s) {
            let tokens = new.tokens(s);
            if !tokens.is_multiple_of(a as usize) {
                return Err(format!(
                    "its area attention at stride {s} splits {tokens} tokens into {a} areas, which does not divide"
                ));
            }
            return Ok(Some(vec![a, (tokens / a as usize) as i64, c, d]));
        }
        // Tokens back to a feature map: [1, rows, columns, channels].
        let (rows, cols) = old.cells(s);
        if a == 1 && (b, c) == (rows as i64, cols as i64) {
            let (rows, cols) = new.cells(s);
            return Ok(Some(vec![1, rows as i64, cols as i64, d]));
        }
    }
    Ok(None)
}

fn int64_values(fields: &[Field]) -> Option<Vec<i64>> {
    match fields.iter().find(|f| f.number == TENSOR_RAW_DATA) {
        Some(raw) => {
            let raw = raw.payload()?;
            (raw.len() % 8 == 0).then(|| {
                raw.chunks_exact(8)
                    .map(|c| i64::from_le_bytes(c.try_into().unwrap_or_default()))
                    .collect()
            })
        }
        None => proto::repeated_varints(fields, TENSOR_INT64_DATA),
    }
}

fn float_values(fields: &[Field]) -> Option<Vec<f32>> {
    let le = |c: &[u8]| f32::from_le_bytes(c.try_into().unwrap_or_default());
    if let Some(raw) = fields.iter().find(|f| f.number == TENSOR_RAW_DATA) {
        let raw = raw.payload()?;
        return (raw.len() % 4 == 0).then(|| raw.chunks_exact(4).map(le).collect());
    }
    let mut out = Vec::new();
    for f in fields.iter().filter(|f| f.number == TENSOR_FLOAT_DATA) {
        match &f.value {
            Value::Fixed32(b) => out.push(f32::from_le_bytes(*b)),
            Value::Bytes(packed) if packed.len() % 4 == 0 => out.extend(packed.chunks_exact(4).map(le)),
            _ => return None,
        }
    }
    Some(out)
}

fn i64_bytes(values: &[i64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The tensor with new dims and raw data; its name, type and the rest are kept.
fn replace_data(fields: Vec<Field>, dims: &[i64], raw: &[u8]) -> Vec<u8> {
    let mut out: Vec<Field> = vec![proto::packed_varints(TENSOR_DIMS, dims)];
    out.extend(
        fields
            .into_iter()
            .filter(|f| ![TENSOR_DIMS, TENSOR_FLOAT_DATA, TENSOR_INT64_DATA, TENSOR_RAW_DATA].contains(&f.number)),
    );
    out.push(Field::bytes(TENSOR_RAW_DATA, raw.to_vec()));
    proto::encode(&out)
}

fn sub_message<'a>(fields: &'a [Field], number: u64) -> Option<Vec<Field<'a>>> {
    proto::parse(fields.iter().find(|f| f.number == number)?.payload()?)
}

/// A value info's tensor dims; `None` marks a dynamic one.
fn value_info_dims(info: &[u8]) -> Option<Vec<Option<i64>>> {
    let info = proto::parse(info)?;
    let ty = sub_message(&info, VALUE_INFO_TYPE)?;
    let tensor = sub_message(&ty, TYPE_TENSOR)?;
    let shape = sub_message(&tensor, TYPE_TENSOR_SHAPE)?;
    shape
        .iter()
        .filter(|f| f.number == SHAPE_DIM)
        .map(|d| {
            let dim = proto::parse(d.payload()?)?;
            let value = proto::repeated_varints(&dim, DIM_VALUE)?;
            Some(value.first().copied().filter(|&v| v > 0))
        })
        .collect()
}

/// A value info with each static dim mapped by `map(dim, axis)`.
fn resize_value_info(info: &[u8], map: impl Fn(i64, usize) -> Option<i64>) -> Result<Vec<u8>, String> {
    let malformed = || "a malformed graph input or output".to_string();
    let info_fields = proto::parse(info).ok_or_else(malformed)?;
    let ty = sub_message(&info_fields, VALUE_INFO_TYPE).ok_or_else(malformed)?;
    let tensor = sub_message(&ty, TYPE_TENSOR).ok_or_else(malformed)?;
    let shape = sub_message(&tensor, TYPE_TENSOR_SHAPE).ok_or_else(malformed)?;
    let mut dims = Vec::new();
    for (axis, f) in shape.into_iter().enumerate() {
        if f.number != SHAPE_DIM {
            dims.push(f);
            continue;
        }
        let dim = proto::parse(f.payload().ok_or_else(malformed)?).ok_or_else(malformed)?;
        let is_param = dim.iter().any(|d| d.number == DIM_PARAM);
        let value = proto::repeated_varints(&dim, DIM_VALUE).and_then(|v| v.first().copied());
        match (is_param, value.and_then(|v| map(v, axis))) {
            (false, Some(v)) => dims.push(Field::bytes(
                SHAPE_DIM,
                proto::encode(&[Field {
                    number: DIM_VALUE,
                    value: Value::Varint(v as u64),
                }]),
            )),
            _ => dims.push(f),
        }
    }
    let tensor = with_field(&tensor, TYPE_TENSOR_SHAPE, proto::encode(&dims));
    let ty = with_field(&ty, TYPE_TENSOR, tensor);
    Ok(with_field(&info_fields, VALUE_INFO_TYPE, ty))
}

/// A message's bytes with the field `number` replaced by `payload`.
fn with_field(fields: &[Field], number: u64, payload: Vec<u8>) -> Vec<u8> {
    let mut payload = Some(payload);
    let out: Vec<Field> = fields
        .iter()
        .map(|f| match (f.number == number, payload.take()) {
            (true, Some(p)) => Field::bytes(number, p),
            (false, p) => {
                payload = p;
                f.clone()
            }
            (true, None) => f.clone(),
        })
        .collect();
    proto::encode(&out)
}

/// Ultralytics' `imgsz` entry, updated to the new size.
fn resize_metadata<'a>(entry: Field<'a>, new: &Grid) -> Field<'a> {
    let Some(fields) = entry.payload().and_then(proto::parse) else {
        return entry;
    };
    if proto::string(&fields, ENTRY_KEY).as_deref() != Some("imgsz") {
        return entry;
    }
    let value = format!("[{}, {}]", new.height, new.width);
    let kept = Field::bytes(ENTRY_KEY, b"imgsz".to_vec());
    Field::bytes(
        MODEL_METADATA,
        proto::encode(&[kept, Field::bytes(ENTRY_VALUE, value.into_bytes())]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_of_640_has_8400_anchors_centred_on_cells() {
        let g = Grid {
            height: 640,
            width: 640,
        };
        assert_eq!(g.anchors(), 8400);
        let points = g.anchor_points();
        assert_eq!(&points[6398..6402], &[78.5, 79.5, 0.5, 1.5]);
        assert_eq!(&points[8400 + 6398..8400 + 6402], &[79.5, 79.5, 0.5, 0.5]);
        let wide = Grid {
            height: 384,
            width: 640,
        };
        assert_eq!(wide.anchors(), 48 * 80 + 24 * 40 + 12 * 20);
        assert_eq!(wide.anchor_strides()[48 * 80], 16.0);
    }

    #[test]
    fn reshape_targets_follow_the_grid() {
        let old = Grid {
            height: 640,
            width: 640,
        };
        let new = Grid {
            height: 384,
            width: 640,
        };
        assert_eq!(
            resized_shape(&[4, 400, 2, 96], &old, &new).unwrap(),
            Some(vec![4, 240, 2, 96])
        );
        assert_eq!(
            resized_shape(&[1, 400, 4, 96], &old, &new).unwrap(),
            Some(vec![1, 240, 4, 96])
        );
        assert_eq!(
            resized_shape(&[1, 40, 40, 64], &old, &new).unwrap(),
            Some(vec![1, 24, 40, 64])
        );
        assert_eq!(
            resized_shape(&[1, 20, 20, 128], &old, &new).unwrap(),
            Some(vec![1, 12, 20, 128])
        );
        assert_eq!(
            resized_shape(&[1, 4, 16, 8400], &old, &new).unwrap(),
            Some(vec![1, 4, 16, 5040])
        );
        assert_eq!(resized_shape(&[1, 192, -1], &old, &new).unwrap(), None);
    }

    #[test]
    fn sizes_must_be_stride_multiples() {
        assert!(check_size(384, 640).is_ok());
        assert!(check_size(375, 1242).unwrap_err().contains("stride 32"));
        assert!(check_size(0, 640).is_err());
    }
}
