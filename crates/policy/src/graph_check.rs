//! Checks of the ONNX graph's declared interface against the sidecar, done on the protobuf
//! before tract sees the model.

use tract_onnx::pb;
use tract_onnx::pb::tensor_shape_proto::dimension::Value as Dim;

/// ONNX `TensorProto.DataType.FLOAT`.
const ONNX_FLOAT: i32 = 1;

/// A mismatch between the graph and what the sidecar requires.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Mismatch {
    pub what: String,
    pub expected: String,
    pub got: String,
}

/// The graph is not a model at all (no graph, external data ...).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct NotAModel(pub String);

/// What the checks found out about the batch dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BatchDim {
    /// Symbolic (or undeclared): any batch size.
    Dynamic,
    /// Fixed to 1.
    One,
}

/// Outcome of [`check_interface`].
pub(crate) enum CheckError {
    NotAModel(NotAModel),
    Mismatch(Mismatch),
}

fn mismatch(
    what: impl Into<String>,
    expected: impl Into<String>,
    got: impl Into<String>,
) -> CheckError {
    CheckError::Mismatch(Mismatch {
        what: what.into(),
        expected: expected.into(),
        got: got.into(),
    })
}

fn describe_dims(dims: &[pb::tensor_shape_proto::Dimension]) -> String {
    let parts: Vec<String> = dims
        .iter()
        .map(|d| match &d.value {
            Some(Dim::DimValue(v)) => v.to_string(),
            Some(Dim::DimParam(p)) => p.clone(),
            None => "?".to_string(),
        })
        .collect();
    format!("[{}]", parts.join(", "))
}

/// Checks one declared value: its name, element type f32 and shape `[batch, size]`.
fn check_value(
    role: &str,
    v: &pb::ValueInfoProto,
    name: &str,
    size: usize,
) -> Result<BatchDim, CheckError> {
    if v.name != name {
        return Err(mismatch(
            format!("{role} name"),
            format!("{name:?}"),
            format!("{:?}", v.name),
        ));
    }
    let Some(pb::type_proto::Value::TensorType(t)) =
        v.r#type.as_ref().and_then(|t| t.value.as_ref())
    else {
        return Err(mismatch(
            format!("{role} {name:?} type"),
            "a float32 tensor",
            "no tensor type",
        ));
    };
    if t.elem_type != ONNX_FLOAT {
        return Err(mismatch(
            format!("{role} {name:?} element type"),
            "float32 (ONNX type 1)",
            format!("ONNX type {}", t.elem_type),
        ));
    }
    let expected = format!("[batch, {size}]");
    let Some(shape) = t.shape.as_ref() else {
        // An undeclared shape: tract's own shape inference is checked after optimisation.
        return Ok(BatchDim::Dynamic);
    };
    let dims = &shape.dim;
    if dims.len() != 2 {
        return Err(mismatch(
            format!("{role} {name:?} shape"),
            expected,
            describe_dims(dims),
        ));
    }
    let batch = match &dims[0].value {
        Some(Dim::DimValue(1)) => BatchDim::One,
        Some(Dim::DimParam(_)) | None => BatchDim::Dynamic,
        Some(Dim::DimValue(_)) => {
            return Err(mismatch(
                format!("{role} {name:?} batch dimension"),
                "symbolic or 1",
                describe_dims(dims),
            ));
        }
    };
    match &dims[1].value {
        Some(Dim::DimValue(v)) if usize::try_from(*v).ok() == Some(size) => Ok(batch),
        _ => Err(mismatch(
            format!("{role} {name:?} shape"),
            expected,
            describe_dims(dims),
        )),
    }
}

/// What the sidecar declares about the graph's interface.
pub(crate) struct Expected<'a> {
    /// The observation input's name and feature count.
    pub input: (&'a str, usize),
    /// The main output's name and size.
    pub output: (&'a str, usize),
    /// Recurrent policies: the state input's name, the state output's name, the state size.
    pub state: Option<(&'a str, &'a str, usize)>,
}

/// Where the declared tensors sit in the graph's input and output lists (tract numbers its
/// inputs and outputs in the same order), and the batch dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Interface {
    pub batch: BatchDim,
    /// Index of the observation input.
    pub obs_input: usize,
    /// Index of the main output.
    pub main_output: usize,
    /// Indices of the state input and output (recurrent policies).
    pub state: Option<(usize, usize)>,
}

/// Checks that the graph has one float input `[batch, in_size]` named `in_name` and one float
/// output `[batch, out_size]` named `out_name` (and, for a recurrent policy, a state input and
/// output `[batch, size]` besides them), and that its weights live in the file.
pub(crate) fn check_interface(
    model: &pb::ModelProto,
    expected: &Expected<'_>,
) -> Result<Interface, CheckError> {
    let (in_name, in_size) = expected.input;
    let (out_name, out_size) = expected.output;
    let Some(graph) = model.graph.as_ref() else {
        return Err(CheckError::NotAModel(NotAModel(
            "the file holds no graph".into(),
        )));
    };
    if graph.node.is_empty() {
        return Err(CheckError::NotAModel(NotAModel(
            "the graph has no nodes".into(),
        )));
    }
    if graph
        .initializer
        .iter()
        .any(|t| !t.external_data.is_empty() || t.data_location == Some(1))
    {
        return Err(CheckError::NotAModel(NotAModel(
            "weights are stored in an external data file; a policy must be one self-contained file"
                .into(),
        )));
    }
    // Old exporters list initializers among the inputs: those are not real inputs.
    let inputs: Vec<&pb::ValueInfoProto> = graph
        .input
        .iter()
        .filter(|i| !graph.initializer.iter().any(|t| t.name == i.name))
        .collect();
    let outputs: Vec<&pb::ValueInfoProto> = graph.output.iter().collect();
    let names = |vs: &[&pb::ValueInfoProto]| {
        format!(
            "{:?}",
            vs.iter().map(|v| v.name.as_str()).collect::<Vec<_>>()
        )
    };
    let Some((state_in, state_out, state_size)) = expected.state else {
        let hint = " (a graph with a second input and output is recurrent: its sidecar declares \"state\")";
        if inputs.len() != 1 {
            let why = if inputs.len() > 1 { hint } else { "" };
            return Err(mismatch(
                "input list",
                format!("[{in_name:?}]{why}"),
                names(&inputs),
            ));
        }
        if outputs.len() != 1 {
            let why = if outputs.len() > 1 { hint } else { "" };
            return Err(mismatch(
                "output list",
                format!("[{out_name:?}]{why}"),
                names(&outputs),
            ));
        }
        let b_in = check_value("input", inputs[0], in_name, in_size)?;
        let b_out = check_value("output", outputs[0], out_name, out_size)?;
        return Ok(Interface {
            batch: combine(&[b_in, b_out]),
            obs_input: 0,
            main_output: 0,
            state: None,
        });
    };
    let find = |role: &str,
                vs: &[&pb::ValueInfoProto],
                wanted: [&str; 2]|
     -> Result<[usize; 2], CheckError> {
        let position = |name: &str| vs.iter().position(|v| v.name == name);
        match (vs.len(), position(wanted[0]), position(wanted[1])) {
            (2, Some(a), Some(b)) => Ok([a, b]),
            _ => Err(mismatch(
                format!("{role} list"),
                format!(
                    "{:?} (a recurrent policy, as its sidecar's \"state\" says)",
                    wanted
                ),
                names(vs),
            )),
        }
    };
    let [obs_i, state_i] = find("input", &inputs, [in_name, state_in])?;
    let [main_o, state_o] = find("output", &outputs, [out_name, state_out])?;
    let batch = combine(&[
        check_value("input", inputs[obs_i], in_name, in_size)?,
        check_value("input", inputs[state_i], state_in, state_size)?,
        check_value("output", outputs[main_o], out_name, out_size)?,
        check_value("output", outputs[state_o], state_out, state_size)?,
    ]);
    Ok(Interface {
        batch,
        obs_input: obs_i,
        main_output: main_o,
        state: Some((state_i, state_o)),
    })
}

/// A batch fixed to 1 anywhere fixes it for the whole graph.
fn combine(dims: &[BatchDim]) -> BatchDim {
    if dims.contains(&BatchDim::One) {
        BatchDim::One
    } else {
        BatchDim::Dynamic
    }
}
