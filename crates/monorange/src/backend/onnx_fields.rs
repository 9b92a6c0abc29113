//! ONNX field numbers (onnx.proto3) that the rewrites read and write.

pub const MODEL_GRAPH: u64 = 7;
pub const MODEL_METADATA: u64 = 14;
pub const GRAPH_NODE: u64 = 1;
pub const GRAPH_INITIALIZER: u64 = 5;
pub const GRAPH_INPUT: u64 = 11;
pub const GRAPH_OUTPUT: u64 = 12;
pub const GRAPH_VALUE_INFO: u64 = 13;
pub const NODE_INPUT: u64 = 1;
pub const NODE_OUTPUT: u64 = 2;
pub const NODE_NAME: u64 = 3;
pub const NODE_OP_TYPE: u64 = 4;
pub const TENSOR_DIMS: u64 = 1;
pub const TENSOR_DATA_TYPE: u64 = 2;
pub const TENSOR_FLOAT_DATA: u64 = 4;
pub const TENSOR_INT64_DATA: u64 = 7;
pub const TENSOR_NAME: u64 = 8;
pub const TENSOR_RAW_DATA: u64 = 9;
pub const TENSOR_DATA_LOCATION: u64 = 14;
pub const VALUE_INFO_NAME: u64 = 1;
pub const VALUE_INFO_TYPE: u64 = 2;
pub const TYPE_TENSOR: u64 = 1;
pub const TENSOR_TYPE_ELEM_TYPE: u64 = 1;
pub const TYPE_TENSOR_SHAPE: u64 = 2;
pub const SHAPE_DIM: u64 = 1;
pub const DIM_VALUE: u64 = 1;
pub const DIM_PARAM: u64 = 2;
pub const ENTRY_KEY: u64 = 1;
pub const ENTRY_VALUE: u64 = 2;
/// Element types.
pub const FLOAT: i64 = 1;
pub const INT64: i64 = 7;
