//! Our own export pipeline: ONNX policies written from Rust with tract-onnx's protobuf types
//! (`tract_onnx::pb`) and prost, no Python needed.
//!
//! The graph has the same form as the TorchScript export of an SB3 actor (FACTS.md): dense
//! layers as `Gemm` (`transB = 1`) with `Tanh` between them, then for local policies
//! `Clip(-1, 1)` and `Mul(0.25)`. The encoding is deterministic: the same weights give the
//! same bytes.

use std::path::{Path, PathBuf};

use prost::Message;
use tract_onnx::pb;
use tract_onnx::pb::tensor_shape_proto::{Dimension, dimension};

use crate::runtime::sha256_hex;
use crate::sidecar::{Sidecar, StateSpec};

/// ONNX IR version written (opset 17 needs at least 8).
const IR_VERSION: i64 = 8;
/// ONNX opset written, as the TorchScript exporter is asked for.
pub const OPSET: i64 = 17;

/// One dense layer `y = W x + b`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseLayer {
    /// Inputs of the layer.
    pub inputs: usize,
    /// Outputs of the layer.
    pub outputs: usize,
    /// `outputs x inputs` weights, row-major (row `j` feeds output `j`), as torch stores them.
    pub weights: Vec<f32>,
    /// `outputs` biases.
    pub bias: Vec<f32>,
}

/// What follows the last layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Head {
    /// Nothing: the last layer's output is the graph output (global logits).
    Identity,
    /// `clip(y, -1, 1) * scale` (local actions: scale 0.25).
    ClipScale {
        /// Factor after the clip.
        scale: f32,
    },
}

/// Why a graph could not be written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BuildError {
    /// No layers were given.
    #[error("an MLP needs at least one layer")]
    NoLayers,
    /// A layer's arrays or sizes disagree with it or with the layer before.
    #[error("layer {layer}: {reason}")]
    BadLayer {
        /// Index of the layer.
        layer: usize,
        /// What disagrees.
        reason: String,
    },
}

fn dims(batch_param: &str, features: usize) -> pb::TypeProto {
    let dim = |value| Dimension {
        value: Some(value),
        ..Default::default()
    };
    pb::TypeProto {
        value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
            elem_type: 1,
            shape: Some(pb::TensorShapeProto {
                dim: vec![
                    dim(dimension::Value::DimParam(batch_param.to_string())),
                    dim(dimension::Value::DimValue(features as i64)),
                ],
            }),
        })),
        ..Default::default()
    }
}

fn value_info(name: &str, features: usize) -> pb::ValueInfoProto {
    pb::ValueInfoProto {
        name: name.to_string(),
        r#type: Some(dims("batch", features)),
        ..Default::default()
    }
}

fn tensor(name: &str, shape: &[usize], data: &[f32]) -> pb::TensorProto {
    pb::TensorProto {
        name: name.to_string(),
        dims: shape.iter().map(|d| *d as i64).collect(),
        data_type: 1,
        float_data: data.to_vec(),
        ..Default::default()
    }
}

fn node(
    op: &str,
    inputs: &[&str],
    output: &str,
    attribute: Vec<pb::AttributeProto>,
) -> pb::NodeProto {
    pb::NodeProto {
        op_type: op.to_string(),
        name: format!("{op}_{output}"),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.to_string()],
        attribute,
        ..Default::default()
    }
}

fn check_layers(layers: &[DenseLayer]) -> Result<(), BuildError> {
    if layers.is_empty() {
        return Err(BuildError::NoLayers);
    }
    for (i, l) in layers.iter().enumerate() {
        check_layer(i, l)?;
        if i > 0 && layers[i - 1].outputs != l.inputs {
            return Err(BuildError::BadLayer {
                layer: i,
                reason: format!(
                    "takes {} inputs, the layer before gives {}",
                    l.inputs,
                    layers[i - 1].outputs
                ),
            });
        }
    }
    Ok(())
}

/// Checks one layer's arrays against its sizes (`i` names it in the error).
fn check_layer(i: usize, l: &DenseLayer) -> Result<(), BuildError> {
    let bad = |reason: String| Err(BuildError::BadLayer { layer: i, reason });
    if l.inputs == 0 || l.outputs == 0 {
        return bad("sizes must be positive".into());
    }
    if l.weights.len() != l.inputs * l.outputs {
        return bad(format!(
            "{} weights for {}x{}",
            l.weights.len(),
            l.outputs,
            l.inputs
        ));
    }
    if l.bias.len() != l.outputs {
        return bad(format!("{} biases for {} outputs", l.bias.len(), l.outputs));
    }
    if l.weights.iter().chain(&l.bias).any(|v| !v.is_finite()) {
        return bad("a weight or bias is not finite".into());
    }
    Ok(())
}

/// Encodes an MLP (tanh between layers, then `head`) as an ONNX model: input `input_name`
/// `[batch, n]`, output `output_name` `[batch, m]`, opset 17, weights inside the file.
pub fn mlp_onnx(
    input_name: &str,
    output_name: &str,
    layers: &[DenseLayer],
    head: Head,
) -> Result<Vec<u8>, BuildError> {
    check_layers(layers)?;
    let trans_b = trans_b();
    let mut nodes = Vec::new();
    let mut inits = Vec::new();
    let mut current = input_name.to_string();
    let last = layers.len() - 1;
    for (i, l) in layers.iter().enumerate() {
        let (w, b) = (format!("l{i}.weight"), format!("l{i}.bias"));
        inits.push(tensor(&w, &[l.outputs, l.inputs], &l.weights));
        inits.push(tensor(&b, &[l.outputs], &l.bias));
        let is_out = i == last && head == Head::Identity;
        let gemm_out = if is_out {
            output_name.to_string()
        } else {
            format!("gemm{i}")
        };
        nodes.push(node(
            "Gemm",
            &[&current, &w, &b],
            &gemm_out,
            vec![trans_b.clone()],
        ));
        current = gemm_out;
        if i < last {
            let t = format!("tanh{i}");
            nodes.push(node("Tanh", &[&current], &t, vec![]));
            current = t;
        }
    }
    if let Head::ClipScale { scale } = head {
        push_clip_scale(&mut nodes, &mut inits, &current, output_name, scale);
    }
    let n_out = layers[last].outputs;
    Ok(encode(
        nodes,
        inits,
        vec![value_info(input_name, layers[0].inputs)],
        vec![value_info(output_name, n_out)],
    ))
}

/// The `transB = 1` attribute of every `Gemm` (weights stored `outputs x inputs`, as torch).
fn trans_b() -> pb::AttributeProto {
    pb::AttributeProto {
        name: "transB".into(),
        r#type: pb::attribute_proto::AttributeType::Int as i32,
        i: 1,
        ..Default::default()
    }
}

/// Appends `output = clip(current, -1, 1) * scale`.
fn push_clip_scale(
    nodes: &mut Vec<pb::NodeProto>,
    inits: &mut Vec<pb::TensorProto>,
    current: &str,
    output_name: &str,
    scale: f32,
) {
    inits.push(tensor("clip.min", &[], &[-1.0]));
    inits.push(tensor("clip.max", &[], &[1.0]));
    inits.push(tensor("scale", &[], &[scale]));
    nodes.push(node(
        "Clip",
        &[current, "clip.min", "clip.max"],
        "clipped",
        vec![],
    ));
    nodes.push(node("Mul", &["clipped", "scale"], output_name, vec![]));
}

/// The model around a graph: IR 8, opset 17, our producer name.
fn encode(
    node: Vec<pb::NodeProto>,
    initializer: Vec<pb::TensorProto>,
    input: Vec<pb::ValueInfoProto>,
    output: Vec<pb::ValueInfoProto>,
) -> Vec<u8> {
    let model = pb::ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![pb::OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        producer_name: "scoutflow-policy".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        graph: Some(pb::GraphProto {
            name: "policy".into(),
            node,
            initializer,
            input,
            output,
            ..Default::default()
        }),
        ..Default::default()
    };
    model.encode_to_vec()
}

/// A recurrent local policy's cell, torch `RNNCell` style (tanh) with a dense head:
/// `state_out = tanh(W_ih obs + b_ih + W_hh state + b_hh)`, `y = W_o state_out + b_o`.
#[derive(Debug, Clone, PartialEq)]
pub struct RecurrentCell {
    /// `W_ih`, `b_ih`: observation (n) to state (m).
    pub input: DenseLayer,
    /// `W_hh`, `b_hh`: state (m) to state (m).
    pub recurrent: DenseLayer,
    /// `W_o`, `b_o`: new state (m) to the output (3 for an action).
    pub head: DenseLayer,
}

/// Encodes a recurrent policy: inputs `input_name` `[batch, n]` and `state.input`
/// `[batch, m]`, outputs `output_name` `[batch, k]` (the head's `y`, then `head`) and
/// `state.output` `[batch, m]` (see [`RecurrentCell`]); `m` is `state.size`. Opset 17, weights
/// inside the file, deterministic bytes. Errors name layer 0 (input), 1 (recurrent) or 2 (head).
pub fn recurrent_onnx(
    input_name: &str,
    output_name: &str,
    state: &StateSpec,
    cell: &RecurrentCell,
    head: Head,
) -> Result<Vec<u8>, BuildError> {
    let m = state.size;
    let layers = [&cell.input, &cell.recurrent, &cell.head];
    for (i, l) in layers.iter().enumerate() {
        check_layer(i, l)?;
        let (ins, outs) = match i {
            0 => (None, Some(m)),
            1 => (Some(m), Some(m)),
            _ => (Some(m), None),
        };
        if ins.is_some_and(|n| n != l.inputs) || outs.is_some_and(|n| n != l.outputs) {
            return Err(BuildError::BadLayer {
                layer: i,
                reason: format!("is {}x{}, the state has {m} values", l.outputs, l.inputs),
            });
        }
    }
    let trans_b = trans_b();
    let mut inits = Vec::new();
    for (prefix, l) in [
        ("ih", &cell.input),
        ("hh", &cell.recurrent),
        ("out", &cell.head),
    ] {
        inits.push(tensor(
            &format!("rnn.{prefix}.weight"),
            &[l.outputs, l.inputs],
            &l.weights,
        ));
        inits.push(tensor(&format!("rnn.{prefix}.bias"), &[l.outputs], &l.bias));
    }
    let head_out = match head {
        Head::Identity => output_name,
        Head::ClipScale { .. } => "rnn.head",
    };
    let mut nodes = vec![
        node(
            "Gemm",
            &[input_name, "rnn.ih.weight", "rnn.ih.bias"],
            "rnn.ih",
            vec![trans_b.clone()],
        ),
        node(
            "Gemm",
            &[&state.input, "rnn.hh.weight", "rnn.hh.bias"],
            "rnn.hh",
            vec![trans_b.clone()],
        ),
        node("Add", &["rnn.ih", "rnn.hh"], "rnn.pre", vec![]),
        node("Tanh", &["rnn.pre"], &state.output, vec![]),
        node(
            "Gemm",
            &[&state.output, "rnn.out.weight", "rnn.out.bias"],
            head_out,
            vec![trans_b],
        ),
    ];
    if let Head::ClipScale { scale } = head {
        push_clip_scale(&mut nodes, &mut inits, head_out, output_name, scale);
    }
    Ok(encode(
        nodes,
        inits,
        vec![
            value_info(input_name, cell.input.inputs),
            value_info(&state.input, m),
        ],
        vec![
            value_info(output_name, cell.head.outputs),
            value_info(&state.output, m),
        ],
    ))
}

/// Writes `DIR/NAME.onnx` and `DIR/NAME.json`, where NAME is `sidecar.name`; fills the sidecar's
/// `onnx` and `sha256` fields from the bytes. Returns the ONNX path.
pub fn write_policy_pair(dir: &Path, sidecar: &Sidecar, onnx: &[u8]) -> std::io::Result<PathBuf> {
    let mut sidecar = sidecar.clone();
    sidecar.onnx = format!("{}.onnx", sidecar.name);
    sidecar.sha256 = sha256_hex(onnx);
    let onnx_path = dir.join(&sidecar.onnx);
    std::fs::write(&onnx_path, onnx)?;
    let mut json = sidecar.to_json_pretty();
    json.push('\n');
    std::fs::write(crate::runtime::sidecar_path(&onnx_path), json)?;
    Ok(onnx_path)
}
