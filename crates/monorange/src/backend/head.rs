//! An Ultralytics detection export with its head cut before the decoding.
//!
//! Such an export ends by decoding its head for every anchor: a softmax over 16
//! distance bins per box side, the anchor grid, a sigmoid over every class, and the
//! reshapes, layout changes and concatenations between: a few per cent of the
//! network's time on a CPU, spent on every anchor when a frame has a few dozen
//! candidates. The cut model ends at each level's raw
//! head, `[1, 4 x 16 + C, h, w]` (box distributions, then class logits);
//! `detect::decode::decode_heads` decodes the candidates only.

use super::onnx_fields::*;
use super::proto::{self, Field, Value};
use std::collections::{HashMap, HashSet};

/// Distance bins per box side in the raw head (Ultralytics' `reg_max`).
pub const REG_MAX: usize = 16;

/// Strides of the head's levels (P3, P4, P5 of YOLOv8 and later), finest first.
pub const STRIDES: [usize; 3] = [8, 16, 32];

/// The version of what [`cut`] writes, part of the cached cut's file name: raise it
/// when the cut graph changes, so that a cache written by an older build is not read
/// as the new one.
pub const VERSION: u32 = 1;

/// The file name ending of a cut model beside its rewrite, e.g. `head-v1.onnx`.
pub fn file_extension() -> String {
    format!("head-v{VERSION}.onnx")
}

struct Node {
    name: String,
    op_type: String,
    inputs: Vec<String>,
    outputs: Vec<String>,
}

fn strings(fields: &[Field], number: u64) -> Vec<String> {
    fields
        .iter()
        .filter(|f| f.number == number)
        .filter_map(|f| {
            f.payload()
                .and_then(|p| std::str::from_utf8(p).ok())
                .map(str::to_string)
        })
        .collect()
}

fn node(field: &Field) -> Option<Node> {
    let fields = proto::parse(field.payload()?)?;
    Some(Node {
        name: proto::string(&fields, NODE_NAME).unwrap_or_default(),
        op_type: proto::string(&fields, NODE_OP_TYPE).unwrap_or_default(),
        inputs: strings(&fields, NODE_INPUT),
        outputs: strings(&fields, NODE_OUTPUT),
    })
}

/// The level of a head convolution named `.../{branch}{level}/...`, e.g. `/cv2.1/`.
fn level_of(name: &str, branch: &str) -> Option<usize> {
    let rest = &name[name.find(branch)? + branch.len()..];
    rest.split(['/', '.']).next()?.parse().ok()
}

/// The model with its graph ending at the raw head of each level, in level order:
/// the `Concat` of a level's box convolution (`cv2.<level>`) and class convolution
/// (`cv3.<level>`). Nodes and weights only the decoding used are left out.
pub fn cut(model: &[u8]) -> Result<Vec<u8>, String> {
    let fields = proto::parse(model).ok_or("not a readable ONNX protobuf")?;
    let mut out = Vec::with_capacity(fields.len());
    let mut cut_any = false;
    for f in fields {
        if f.number == MODEL_GRAPH && !cut_any {
            let graph = proto::parse(f.payload().ok_or("a malformed graph")?).ok_or("a malformed graph")?;
            out.push(Field::bytes(MODEL_GRAPH, proto::encode(&cut_graph(graph)?)));
            cut_any = true;
        } else {
            out.push(f);
        }
    }
    if !cut_any {
        return Err("the model has no graph".into());
    }
    Ok(proto::encode(&out))
}

fn cut_graph(graph: Vec<Field>) -> Result<Vec<Field>, String> {
    let nodes: Vec<Option<Node>> = graph
        .iter()
        .map(|f| (f.number == GRAPH_NODE).then(|| node(f)).flatten())
        .collect();
    let producer: HashMap<&str, &Node> = nodes
        .iter()
        .flatten()
        .flat_map(|n| n.outputs.iter().map(move |o| (o.as_str(), n)))
        .collect();
    let conv_of = |tensor: &str, branch: &str| {
        producer
            .get(tensor)
            .filter(|n| n.op_type == "Conv")
            .and_then(|n| level_of(&n.name, branch))
    };
    let mut heads: Vec<(usize, String)> = nodes
        .iter()
        .flatten()
        .filter(|n| n.op_type == "Concat" && n.inputs.len() == 2 && n.outputs.len() == 1)
        .filter_map(|n| {
            let (boxes, classes) = (conv_of(&n.inputs[0], "/cv2.")?, conv_of(&n.inputs[1], "/cv3.")?);
            (boxes == classes).then(|| (boxes, n.outputs[0].clone()))
        })
        .collect();
    heads.sort();
    if heads.is_empty() || heads.iter().enumerate().any(|(i, (level, _))| *level != i) {
        return Err("no Ultralytics detection head (cv2/cv3 convolutions joined per level) found".into());
    }
    // Everything the heads are computed from.
    let mut needed: HashSet<&str> = HashSet::new();
    let mut todo: Vec<&str> = heads.iter().map(|(_, t)| t.as_str()).collect();
    while let Some(t) = todo.pop() {
        if !needed.insert(t) {
            continue;
        }
        if let Some(n) = producer.get(t) {
            todo.extend(n.inputs.iter().map(String::as_str).filter(|i| !i.is_empty()));
        }
    }
    let mut out = Vec::with_capacity(graph.len());
    for (f, n) in graph.iter().zip(&nodes) {
        match f.number {
            GRAPH_NODE => {
                if n.as_ref()
                    .is_some_and(|n| n.outputs.iter().any(|o| needed.contains(o.as_str())))
                {
                    out.push(f.clone());
                }
            }
            GRAPH_INITIALIZER => {
                let name = f
                    .payload()
                    .and_then(proto::parse)
                    .and_then(|t| proto::string(&t, TENSOR_NAME));
                if name.is_some_and(|name| needed.contains(name.as_str())) {
                    out.push(f.clone());
                }
            }
            // The decoded output goes; the heads take its place below.
            GRAPH_OUTPUT | GRAPH_VALUE_INFO => {}
            _ => out.push(f.clone()),
        }
    }
    for (_, name) in &heads {
        out.push(Field::bytes(GRAPH_OUTPUT, float_output(name)));
    }
    Ok(out)
}

/// A graph output of f32 values, its shape left to the runtime.
fn float_output(name: &str) -> Vec<u8> {
    let tensor = proto::encode(&[Field {
        number: TENSOR_TYPE_ELEM_TYPE,
        value: Value::Varint(FLOAT as u64),
    }]);
    let ty = proto::encode(&[Field::bytes(TYPE_TENSOR, tensor)]);
    proto::encode(&[
        Field::bytes(VALUE_INFO_NAME, name.as_bytes().to_vec()),
        Field::bytes(VALUE_INFO_TYPE, ty),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(name: &str, op: &str, inputs: &[&str], outputs: &[&str]) -> Field<'static> {
        let mut fields = vec![
            Field::bytes(NODE_NAME, name.as_bytes().to_vec()),
            Field::bytes(NODE_OP_TYPE, op.as_bytes().to_vec()),
        ];
        fields.extend(inputs.iter().map(|i| Field::bytes(NODE_INPUT, i.as_bytes().to_vec())));
        fields.extend(outputs.iter().map(|o| Field::bytes(NODE_OUTPUT, o.as_bytes().to_vec())));
        Field::bytes(GRAPH_NODE, proto::encode(&fields))
    }

    fn initializer(name: &str) -> Field<'static> {
        Field::bytes(
            GRAPH_INITIALIZER,
            proto::encode(&[Field::bytes(TENSOR_NAME, name.as_bytes().to_vec())]),
        )
    }

    fn graph_of(model: &[u8]) -> Vec<Field<'static>> {
        let fields = proto::parse(model).unwrap();
        let graph = fields.iter().find(|f| f.number == MODEL_GRAPH).unwrap();
        let owned = graph.payload().unwrap().to_vec();
        proto::parse(&owned)
            .unwrap()
            .into_iter()
            .map(|f| Field {
                number: f.number,
                value: match f.value {
                    Value::Bytes(b) => Value::Bytes(b.into_owned().into()),
                    Value::Varint(v) => Value::Varint(v),
                    Value::Fixed32(v) => Value::Fixed32(v),
                    Value::Fixed64(v) => Value::Fixed64(v),
                },
            })
            .collect()
    }

    #[test]
    fn the_graph_ends_at_each_levels_head_and_keeps_only_what_they_need() {
        // Two levels (listed out of order), then a decoding that uses its own weight.
        let graph = vec![
            node("/model.9/cv2.1/cv2.1.2/Conv", "Conv", &["x1", "w2b"], &["b1"]),
            node("/model.9/cv3.1/cv3.1.2/Conv", "Conv", &["x1", "w3b"], &["c1"]),
            node("/model.9/Concat_1", "Concat", &["b1", "c1"], &["h1"]),
            node("/model.9/cv2.0/cv2.0.2/Conv", "Conv", &["x0", "w2a"], &["b0"]),
            node("/model.9/cv3.0/cv3.0.2/Conv", "Conv", &["x0", "w3a"], &["c0"]),
            node("/model.9/Concat", "Concat", &["b0", "c0"], &["h0"]),
            node("/model.9/dfl/conv/Conv", "Conv", &["h0", "h1", "dfl_w"], &["out"]),
            initializer("w2a"),
            initializer("w3b"),
            initializer("dfl_w"),
            Field::bytes(GRAPH_OUTPUT, float_output("out")),
        ];
        let model = proto::encode(&[Field::bytes(MODEL_GRAPH, proto::encode(&graph))]);
        let cut_graph = graph_of(&cut(&model).unwrap());
        let outputs: Vec<String> = cut_graph
            .iter()
            .filter(|f| f.number == GRAPH_OUTPUT)
            .map(|f| proto::string(&proto::parse(f.payload().unwrap()).unwrap(), VALUE_INFO_NAME).unwrap())
            .collect();
        assert_eq!(outputs, ["h0", "h1"]);
        let names: Vec<String> = cut_graph
            .iter()
            .filter(|f| f.number == GRAPH_NODE)
            .map(|f| super::node(f).unwrap().name)
            .collect();
        assert_eq!(names.len(), 6, "{names:?}");
        assert!(!names.iter().any(|n| n.contains("dfl")), "{names:?}");
        let weights = cut_graph.iter().filter(|f| f.number == GRAPH_INITIALIZER).count();
        assert_eq!(weights, 2, "the DFL weight goes, the two used stay");
    }

    #[test]
    fn a_graph_without_the_head_is_refused() {
        let graph = vec![node("/model.0/conv/Conv", "Conv", &["x", "w"], &["y"])];
        let model = proto::encode(&[Field::bytes(MODEL_GRAPH, proto::encode(&graph))]);
        assert!(cut(&model).unwrap_err().contains("no Ultralytics detection head"));
        assert!(cut(b"\xff\xff").is_err());
    }
}
