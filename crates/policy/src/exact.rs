//! The deterministic inference path: an ONNX graph translated at load time into a short list of
//! operations that our own code evaluates in f32, so that a policy gives the same bits on every
//! x86-64 CPU (SPEC.md: "inference must not depend on the CPU's vector extensions").
//!
//! Why tract is not enough: tract-linalg picks its matrix kernels from the CPU's features at run
//! time (AVX-512 on one machine, AVX2 on another), the kernels sum in different orders and with
//! or without fused multiply-adds, and the closed loop amplifies the last bits (FACTS.md).
//!
//! Rules that make the result the same everywhere (docs/policy-format.md, "Deterministic
//! inference"):
//!
//! - plain f32 `*`, `+`, `-`, `/` (Rust never contracts them into a fused multiply-add);
//! - every output element of a dense layer is accumulated over its inputs in one fixed order,
//!   input 0 first, from 0.0; the kernel vectorises across output elements only (a block of
//!   outputs side by side), which changes no element's order, at the baseline instruction set
//!   (no `target_feature`, no run-time feature detection);
//! - transcendental functions from the pure-Rust `libm` crate (`tanhf`, `expf`, `sinf`, ...),
//!   never `f32::tanh` and friends from std, which call the platform's libm;
//! - a batch runs row by row through the same code as a single observation, so `act` and
//!   `act_batch` give the same bits.
//!
//! Supported operators (all shipped graphs use a subset): `Gemm` and `MatMul` with constant
//! weights, `Add`, `Sub`, `Mul`, `Div` (a batch value with a constant broadcast over the rows,
//! or two batch values), `Tanh`, `Sigmoid`, `Relu`, `LeakyRelu`, `Sin`, `Cos`, `Exp`, `Log`,
//! `Neg`, `Abs`, `Sqrt`, `Reciprocal`, `Clip`, `Concat` and `Slice` / `Gather` along the feature
//! axis, `Flatten` (axis 1), `Identity`, `Constant`. That covers SB3 actors, the normalising
//! and periodic-feature imitation nets and the recurrent GRU cell that `scoutflow.memory`
//! exports in plain operators. Anything else is [`Unsupported`], and the policy runs on tract.

use std::collections::HashMap;
use std::fmt;
use std::rc::Rc;

use tract_onnx::pb;

/// Which engine evaluates a policy's graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Inference {
    /// Our own evaluator (the default for every graph it supports): plain f32 arithmetic in a
    /// fixed order and `libm` transcendentals, the same bits on every x86-64 CPU.
    Exact,
    /// tract-onnx: kernels chosen from the CPU's features at run time, so the last bits of an
    /// output may differ from one CPU to another.
    Tract,
}

impl Inference {
    /// `"exact"` or `"tract"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Inference::Exact => "exact",
            Inference::Tract => "tract",
        }
    }
}

impl fmt::Display for Inference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why a graph cannot run on the exact path: the first node (or graph property) it does not
/// support.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Unsupported {
    /// The operator type (`Softmax`), or `(graph)` for a property of the graph as a whole.
    pub op: String,
    /// The node's name, or `#index` when it has none.
    pub node: String,
    /// What is not supported.
    pub reason: String,
}

impl fmt::Display for Unsupported {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "op {} (node {}): {}", self.op, self.node, self.reason)
    }
}

/// The names and widths of the graph's interface, from the sidecar (already checked against the
/// graph's declarations).
pub(crate) struct Names<'a> {
    /// Observation input and its width.
    pub obs: (&'a str, usize),
    /// Main output and its width.
    pub out: (&'a str, usize),
    /// Recurrent policies: state input, state output, width.
    pub state: Option<(&'a str, &'a str, usize)>,
}

/// Most f32 values the scratch of one row may hold (64 MiB): a graph that needs more is not
/// run on this path (a hostile file must not make us allocate without bound).
const MAX_SCRATCH: usize = 1 << 24;

/// A run of one row's scratch: `len` values from `at`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Span {
    at: usize,
    len: usize,
}

/// A dense-layer panel: `WIDTH` output columns from `col`, weights `inputs x WIDTH` from `w_at`
/// (input-major: the `WIDTH` weights of input 0, then of input 1, ...).
#[derive(Debug, Clone, Copy)]
struct Panel {
    width: PanelWidth,
    col: usize,
    w_at: usize,
}

/// Output elements a panel accumulates side by side (one SSE2 register holds 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PanelWidth {
    W32,
    W8,
    W4,
}

impl PanelWidth {
    fn get(self) -> usize {
        match self {
            PanelWidth::W32 => 32,
            PanelWidth::W8 => 8,
            PanelWidth::W4 => 4,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Unary {
    Tanh,
    Sigmoid,
    Relu,
    LeakyRelu(u32),
    Sin,
    Cos,
    Exp,
    Log,
    Neg,
    Abs,
    Sqrt,
    Reciprocal,
}

impl Unary {
    fn apply(self, x: f32) -> f32 {
        match self {
            Unary::Tanh => libm::tanhf(x),
            // ONNX: 1 / (1 + exp(-x)).
            Unary::Sigmoid => 1.0 / (1.0 + libm::expf(-x)),
            // max(x, 0), a NaN passed through.
            Unary::Relu => {
                if x > 0.0 || x.is_nan() {
                    x
                } else {
                    0.0
                }
            }
            Unary::LeakyRelu(alpha) => {
                if x < 0.0 {
                    x * f32::from_bits(alpha)
                } else {
                    x
                }
            }
            Unary::Sin => libm::sinf(x),
            Unary::Cos => libm::cosf(x),
            Unary::Exp => libm::expf(x),
            Unary::Log => libm::logf(x),
            Unary::Neg => -x,
            Unary::Abs => f32::from_bits(x.to_bits() & 0x7fff_ffff),
            Unary::Sqrt => libm::sqrtf(x),
            Unary::Reciprocal => 1.0 / x,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Binary {
    Add,
    Sub,
    Mul,
    Div,
}

impl Binary {
    #[inline(always)]
    fn apply(self, a: f32, b: f32) -> f32 {
        match self {
            Binary::Add => a + b,
            Binary::Sub => a - b,
            Binary::Mul => a * b,
            Binary::Div => a / b,
        }
    }
}

/// One side of an element-wise binary operation: a row's values (1 of them broadcast, or one
/// per output element) or constants (likewise).
#[derive(Debug, Clone)]
enum Operand {
    Row(Span),
    Const(Box<[f32]>),
}

/// One step of a plan. Every op writes a span of its own that lies after all the spans it reads
/// (spans are handed out in order), which is how evaluation borrows them.
#[derive(Clone)]
enum Op {
    /// `y = alpha * (x W) + bias`, each `y[j]` summed over the inputs in order from 0.0.
    Dense {
        x: Span,
        y: Span,
        panels: Vec<Panel>,
        weights: Box<[f32]>,
        alpha: Option<f32>,
        bias: Option<Box<[f32]>>,
    },
    Unary {
        f: Unary,
        x: Span,
        y: Span,
    },
    Binary {
        f: Binary,
        a: Operand,
        b: Operand,
        y: Span,
    },
    /// `min(max(x, lo), hi)`, NaN passed through.
    Clip {
        x: Span,
        y: Span,
        lo: f32,
        hi: f32,
    },
    /// The parts side by side.
    Concat {
        parts: Vec<Span>,
        y: Span,
    },
    /// `y[k] = x[columns[k]]` (Slice and Gather along the feature axis).
    Columns {
        x: Span,
        y: Span,
        columns: Box<[usize]>,
    },
}

impl Op {
    fn name(&self) -> &'static str {
        match self {
            Op::Dense { .. } => "dense",
            Op::Unary { .. } => "unary",
            Op::Binary { .. } => "binary",
            Op::Clip { .. } => "clip",
            Op::Concat { .. } => "concat",
            Op::Columns { .. } => "columns",
        }
    }
}

/// A graph translated for the exact path: ops over one row's scratch.
#[derive(Clone)]
pub(crate) struct ExactPlan {
    ops: Vec<Op>,
    /// Values of one row's scratch.
    scratch: usize,
    obs: Span,
    state: Option<Span>,
    out: Span,
    state_out: Option<Span>,
}

impl fmt::Debug for ExactPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ops: Vec<&str> = self.ops.iter().map(Op::name).collect();
        f.debug_struct("ExactPlan")
            .field("ops", &ops)
            .field("scratch", &self.scratch)
            .finish()
    }
}

/// A plan that breaks its own invariants (a bug of the translator, never of the file): the
/// evaluation stops with this instead of panicking.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Inconsistent(pub &'static str);

impl ExactPlan {
    /// Runs `batch` rows: observations `obs` (`batch x n`) and states `state` (`batch x m`,
    /// empty for a stateless graph); returns the outputs and next states, row after row. The
    /// caller has checked the lengths.
    pub(crate) fn run(
        &self,
        obs: &[f32],
        state: &[f32],
        batch: usize,
    ) -> Result<(Vec<f32>, Vec<f32>), Inconsistent> {
        let mut scratch = vec![0.0f32; self.scratch];
        let mut out = Vec::with_capacity(batch * self.out.len);
        let state_len = self.state_out.map_or(0, |s| s.len);
        let mut state_out = Vec::with_capacity(batch * state_len);
        for row in 0..batch {
            let o = self.obs.len;
            let obs_row = obs
                .get(row * o..(row + 1) * o)
                .ok_or(Inconsistent("observation row"))?;
            span_mut(&mut scratch, self.obs)?.copy_from_slice(obs_row);
            if let Some(s) = self.state {
                let state_row = state
                    .get(row * s.len..(row + 1) * s.len)
                    .ok_or(Inconsistent("state row"))?;
                span_mut(&mut scratch, s)?.copy_from_slice(state_row);
            }
            for op in &self.ops {
                op.run(&mut scratch)?;
            }
            out.extend_from_slice(span(&scratch, self.out)?);
            if let Some(s) = self.state_out {
                state_out.extend_from_slice(span(&scratch, s)?);
            }
        }
        Ok((out, state_out))
    }
}

fn span(scratch: &[f32], s: Span) -> Result<&[f32], Inconsistent> {
    scratch
        .get(s.at..s.at + s.len)
        .ok_or(Inconsistent("span out of the scratch"))
}

fn span_mut(scratch: &mut [f32], s: Span) -> Result<&mut [f32], Inconsistent> {
    scratch
        .get_mut(s.at..s.at + s.len)
        .ok_or(Inconsistent("span out of the scratch"))
}

/// The scratch before `y` (what an op reads) and `y` itself (what it writes).
fn split(scratch: &mut [f32], y: Span) -> Result<(&[f32], &mut [f32]), Inconsistent> {
    if y.at > scratch.len() {
        return Err(Inconsistent("output span out of the scratch"));
    }
    let (before, after) = scratch.split_at_mut(y.at);
    let out = after
        .get_mut(..y.len)
        .ok_or(Inconsistent("output span out of the scratch"))?;
    Ok((before, out))
}

impl Op {
    fn run(&self, scratch: &mut [f32]) -> Result<(), Inconsistent> {
        match self {
            Op::Dense {
                x,
                y,
                panels,
                weights,
                alpha,
                bias,
            } => {
                let (before, out) = split(scratch, *y)?;
                let x = span(before, *x)?;
                dense(x, out, panels, weights, *alpha, bias.as_deref())
            }
            Op::Unary { f, x, y } => {
                let (before, out) = split(scratch, *y)?;
                let x = span(before, *x)?;
                // One loop per function, so that the function inlines into it.
                match f {
                    Unary::Tanh => each(out, x, libm::tanhf),
                    Unary::Sin => each(out, x, libm::sinf),
                    Unary::Cos => each(out, x, libm::cosf),
                    other => each(out, x, |v| other.apply(v)),
                }
                Ok(())
            }
            Op::Binary { f, a, b, y } => {
                let (before, out) = split(scratch, *y)?;
                let a = operand(before, a)?;
                let b = operand(before, b)?;
                binary(*f, a, b, out)
            }
            Op::Clip { x, y, lo, hi } => {
                let (before, out) = split(scratch, *y)?;
                let x = span(before, *x)?;
                for (o, v) in out.iter_mut().zip(x) {
                    // ONNX: min(max(x, lo), hi) (so hi wins when lo > hi); a NaN stays NaN
                    // (and is reported as a non-finite output).
                    let m = if *v < *lo { *lo } else { *v };
                    *o = if m > *hi { *hi } else { m };
                }
                Ok(())
            }
            Op::Concat { parts, y } => {
                let (before, out) = split(scratch, *y)?;
                let mut at = 0;
                for p in parts {
                    let src = span(before, *p)?;
                    out.get_mut(at..at + src.len())
                        .ok_or(Inconsistent("concat parts longer than the output"))?
                        .copy_from_slice(src);
                    at += src.len();
                }
                Ok(())
            }
            Op::Columns { x, y, columns } => {
                let (before, out) = split(scratch, *y)?;
                let x = span(before, *x)?;
                for (o, c) in out.iter_mut().zip(columns.iter()) {
                    *o = *x.get(*c).ok_or(Inconsistent("column out of range"))?;
                }
                Ok(())
            }
        }
    }
}

/// `out[j] = g(x[j])`.
#[inline(always)]
fn each(out: &mut [f32], x: &[f32], g: impl Fn(f32) -> f32) {
    for (o, v) in out.iter_mut().zip(x) {
        *o = g(*v);
    }
}

fn operand<'a>(before: &'a [f32], o: &'a Operand) -> Result<&'a [f32], Inconsistent> {
    match o {
        Operand::Row(s) => span(before, *s),
        Operand::Const(c) => Ok(c),
    }
}

/// `out[j] = f(a[j or 0], b[j or 0])`: an operand of one value is broadcast.
fn binary(f: Binary, a: &[f32], b: &[f32], out: &mut [f32]) -> Result<(), Inconsistent> {
    let n = out.len();
    match (a.len(), b.len()) {
        (la, lb) if la == n && lb == n => {
            for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
                *o = f.apply(*x, *y);
            }
        }
        (la, 1) if la == n => {
            let y = b[0];
            for (o, x) in out.iter_mut().zip(a) {
                *o = f.apply(*x, y);
            }
        }
        (1, lb) if lb == n => {
            let x = a[0];
            for (o, y) in out.iter_mut().zip(b) {
                *o = f.apply(x, *y);
            }
        }
        _ => return Err(Inconsistent("binary operand widths")),
    }
    Ok(())
}

/// One dense layer's row: each panel's outputs accumulated side by side, each over the inputs
/// in order, then scaled by `alpha` and offset by `bias` where given.
fn dense(
    x: &[f32],
    out: &mut [f32],
    panels: &[Panel],
    weights: &[f32],
    alpha: Option<f32>,
    bias: Option<&[f32]>,
) -> Result<(), Inconsistent> {
    let inputs = x.len();
    for p in panels {
        let width = p.width.get();
        let w = weights
            .get(p.w_at..p.w_at + inputs * width)
            .ok_or(Inconsistent("panel weights out of range"))?;
        let valid = out.len().saturating_sub(p.col).min(width);
        let dst = out
            .get_mut(p.col..p.col + valid)
            .ok_or(Inconsistent("panel columns out of range"))?;
        match p.width {
            PanelWidth::W32 => store(dst, &panel::<32>(x, w), p.col, alpha, bias),
            PanelWidth::W8 => store(dst, &panel::<8>(x, w), p.col, alpha, bias),
            PanelWidth::W4 => store(dst, &panel::<4>(x, w), p.col, alpha, bias),
        }
    }
    Ok(())
}

/// `B` outputs of a dense layer: `acc[k] = (((0 + x[0] w[0][k]) + x[1] w[1][k]) + ...)`.
/// The loop over `k` is what LLVM vectorises (across outputs, each in its own lane), so every
/// element is summed in the same order whatever the vector width.
#[inline(always)]
fn panel<const B: usize>(x: &[f32], w: &[f32]) -> [f32; B] {
    let mut acc = [0.0f32; B];
    let (rows, _) = w.as_chunks::<B>();
    for (xi, row) in x.iter().zip(rows) {
        let xi = *xi;
        for k in 0..B {
            acc[k] += xi * row[k];
        }
    }
    acc
}

#[inline(always)]
fn store(dst: &mut [f32], acc: &[f32], col: usize, alpha: Option<f32>, bias: Option<&[f32]>) {
    for (k, (o, a)) in dst.iter_mut().zip(acc).enumerate() {
        let mut v = *a;
        if let Some(alpha) = alpha {
            v *= alpha;
        }
        if let Some(b) = bias.and_then(|b| b.get(col + k)) {
            v += *b;
        }
        *o = v;
    }
}

// ---------------------------------------------------------------------------------------------
// Translation

/// A constant tensor of the graph (an initializer or a `Constant` node's value).
#[derive(Debug, Clone)]
struct Const {
    dims: Vec<usize>,
    data: ConstData,
}

#[derive(Debug, Clone)]
enum ConstData {
    F32(Vec<f32>),
    I64(Vec<i64>),
}

impl Const {
    fn f32s(&self) -> Option<&[f32]> {
        match &self.data {
            ConstData::F32(v) => Some(v),
            ConstData::I64(_) => None,
        }
    }

    fn i64s(&self) -> Option<&[i64]> {
        match &self.data {
            ConstData::I64(v) => Some(v),
            ConstData::F32(_) => None,
        }
    }

    fn numel(&self) -> usize {
        match &self.data {
            ConstData::F32(v) => v.len(),
            ConstData::I64(v) => v.len(),
        }
    }

    /// The single value of a scalar-like constant (one element, any rank).
    fn scalar_f32(&self) -> Option<f32> {
        match self.f32s() {
            Some([v]) => Some(*v),
            _ => None,
        }
    }

    /// As a per-column operand of a `[batch, width]` value: one value, or `width` values in
    /// a shape `[w]` or `[1, w]`; the broadcast width (1 or the constant's width).
    fn as_row(&self) -> Option<&[f32]> {
        let data = self.f32s()?;
        let row_like = matches!(self.dims.as_slice(), [] | [_] | [1, _]);
        row_like.then_some(data)
    }
}

/// A value while translating: one row's span (a `[batch, len]` tensor) or a constant.
#[derive(Debug, Clone)]
enum Value {
    Row(Span),
    Const(Rc<Const>),
}

/// ONNX `TensorProto.DataType`.
const FLOAT: i32 = 1;
const INT32: i32 = 6;
const INT64: i32 = 7;

/// Decodes a constant tensor, or says why this path cannot read it (another element type, data
/// outside the file, a length that disagrees with the dimensions).
fn decode_tensor(t: &pb::TensorProto) -> Result<Const, String> {
    let mut dims = Vec::with_capacity(t.dims.len());
    let mut numel: usize = 1;
    for d in &t.dims {
        let d = usize::try_from(*d).map_err(|_| format!("negative dimension {d}"))?;
        numel = numel
            .checked_mul(d)
            .ok_or_else(|| "dimensions overflow".to_string())?;
        dims.push(d);
    }
    if !t.external_data.is_empty() || t.data_location == Some(1) {
        return Err("external data".into());
    }
    let raw = t.raw_data.as_slice();
    let data = match t.data_type {
        FLOAT => ConstData::F32(if !raw.is_empty() {
            if raw.len() != numel.saturating_mul(4) {
                return Err(format!("{} raw bytes for {numel} floats", raw.len()));
            }
            raw.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        } else {
            t.float_data.clone()
        }),
        INT64 => ConstData::I64(if !raw.is_empty() {
            if raw.len() != numel.saturating_mul(8) {
                return Err(format!("{} raw bytes for {numel} int64s", raw.len()));
            }
            raw.chunks_exact(8)
                .map(|b| i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
                .collect()
        } else {
            t.int64_data.clone()
        }),
        INT32 => ConstData::I64(if !raw.is_empty() {
            if raw.len() != numel.saturating_mul(4) {
                return Err(format!("{} raw bytes for {numel} int32s", raw.len()));
            }
            raw.chunks_exact(4)
                .map(|b| i64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                .collect()
        } else {
            t.int32_data.iter().map(|v| i64::from(*v)).collect()
        }),
        other => return Err(format!("element type {other} (only float, int32, int64)")),
    };
    let c = Const { dims, data };
    if c.numel() != numel {
        return Err(format!("{} values for dimensions {:?}", c.numel(), c.dims));
    }
    Ok(c)
}

/// The translator's state: values by name, spans handed out in order, ops so far.
struct Translator<'g> {
    values: HashMap<&'g str, Value>,
    scratch: usize,
    ops: Vec<Op>,
    opset: i64,
}

/// Where a node's translation failed (the caller adds op and node names).
type Step<T> = Result<T, String>;

impl<'g> Translator<'g> {
    fn alloc(&mut self, len: usize) -> Step<Span> {
        if len == 0 {
            return Err("an empty tensor".into());
        }
        let at = self.scratch;
        let end = at
            .checked_add(len)
            .filter(|e| *e <= MAX_SCRATCH)
            .ok_or_else(|| {
                format!("the values of one row exceed {MAX_SCRATCH} (this path's bound)")
            })?;
        self.scratch = end;
        Ok(Span { at, len })
    }

    fn input(&self, node: &'g pb::NodeProto, i: usize) -> Step<&Value> {
        let name = node
            .input
            .get(i)
            .filter(|n| !n.is_empty())
            .ok_or_else(|| format!("input {i} is missing"))?;
        self.values.get(name.as_str()).ok_or_else(|| {
            format!("input {name:?} is not computed before this node (a value this path does not produce, or nodes out of order)")
        })
    }

    fn optional_input(&self, node: &'g pb::NodeProto, i: usize) -> Step<Option<&Value>> {
        match node.input.get(i) {
            None => Ok(None),
            Some(n) if n.is_empty() => Ok(None),
            Some(_) => self.input(node, i).map(Some),
        }
    }

    fn row(&self, node: &'g pb::NodeProto, i: usize) -> Step<Span> {
        match self.input(node, i)? {
            Value::Row(s) => Ok(*s),
            Value::Const(_) => Err(format!(
                "input {i} is a constant where this path needs a batch value"
            )),
        }
    }

    fn constant(&self, node: &'g pb::NodeProto, i: usize) -> Step<Rc<Const>> {
        match self.input(node, i)? {
            Value::Const(c) => Ok(c.clone()),
            Value::Row(_) => Err(format!(
                "input {i} is computed from the observation where this path needs a constant"
            )),
        }
    }

    fn define(&mut self, node: &'g pb::NodeProto, value: Value) -> Step<()> {
        let name = node
            .output
            .first()
            .filter(|n| !n.is_empty())
            .ok_or_else(|| "the node has no output".to_string())?;
        self.values.insert(name.as_str(), value);
        Ok(())
    }

    fn push(&mut self, node: &'g pb::NodeProto, op: Op, y: Span) -> Step<()> {
        self.ops.push(op);
        self.define(node, Value::Row(y))
    }

    fn node(&mut self, node: &'g pb::NodeProto) -> Step<()> {
        if !(node.domain.is_empty() || node.domain == "ai.onnx") {
            return Err(format!("operator domain {:?}", node.domain));
        }
        let op = node.op_type.as_str();
        if let Some(f) = unary_of(op, node)? {
            return self.unary(node, f);
        }
        if let Some(f) = binary_of(op) {
            return self.binary(node, f);
        }
        match op {
            "Constant" => {
                let c = constant_value(node)?;
                self.define(node, Value::Const(Rc::new(c)))
            }
            "Identity" => {
                let v = self.input(node, 0)?.clone();
                self.define(node, v)
            }
            "Flatten" => {
                let axis = attr_int(node, "axis").unwrap_or(1);
                if axis != 1 && axis != -1 {
                    return Err(format!("axis {axis} (only 1 on a [batch, n] value)"));
                }
                let x = self.row(node, 0)?;
                self.define(node, Value::Row(x))
            }
            "Gemm" => self.gemm(node),
            "MatMul" => {
                let x = self.row(node, 0)?;
                let b = self.constant(node, 1)?;
                let (k, n, w) = match (b.dims.as_slice(), b.f32s()) {
                    ([k, n], Some(w)) => (*k, *n, w),
                    _ => return Err("weights that are not a 2-D float constant".into()),
                };
                // B is [k, n]: already input-major.
                self.dense(node, x, k, n, |i, j| w.get(i * n + j).copied(), 1.0, None)
            }
            "Clip" => self.clip(node),
            "Concat" => {
                let axis = attr_int(node, "axis").ok_or("no axis attribute")?;
                if axis != 1 && axis != -1 {
                    return Err(format!("axis {axis} (only the feature axis, 1)"));
                }
                let parts = (0..node.input.len())
                    .map(|i| self.row(node, i))
                    .collect::<Step<Vec<Span>>>()?;
                let len = parts.iter().map(|p| p.len).sum();
                let y = self.alloc(len)?;
                self.push(node, Op::Concat { parts, y }, y)
            }
            "Slice" => self.slice(node),
            "Gather" => {
                let axis = attr_int(node, "axis").unwrap_or(0);
                if axis != 1 && axis != -1 {
                    return Err(format!("axis {axis} (only the feature axis, 1)"));
                }
                let x = self.row(node, 0)?;
                let idx = self.constant(node, 1)?;
                let (Some(idx), 1) = (idx.i64s(), idx.dims.len()) else {
                    return Err("indices that are not a 1-D integer constant".into());
                };
                let columns = idx
                    .iter()
                    .map(|i| {
                        let c = if *i < 0 { *i + x.len as i64 } else { *i };
                        usize::try_from(c)
                            .ok()
                            .filter(|c| *c < x.len)
                            .ok_or_else(|| format!("index {i} outside 0..{}", x.len))
                    })
                    .collect::<Step<Vec<usize>>>()?;
                let y = self.alloc(columns.len())?;
                let columns = columns.into_boxed_slice();
                self.push(node, Op::Columns { x, y, columns }, y)
            }
            other => Err(format!(
                "operator {other} is not supported by the exact path"
            )),
        }
    }

    fn unary(&mut self, node: &'g pb::NodeProto, f: Unary) -> Step<()> {
        match self.input(node, 0)?.clone() {
            Value::Row(x) => {
                let y = self.alloc(x.len)?;
                self.push(node, Op::Unary { f, x, y }, y)
            }
            Value::Const(c) => {
                let data = c.f32s().ok_or("an integer constant")?;
                let folded = Const {
                    dims: c.dims.clone(),
                    data: ConstData::F32(data.iter().map(|v| f.apply(*v)).collect()),
                };
                self.define(node, Value::Const(Rc::new(folded)))
            }
        }
    }

    fn binary(&mut self, node: &'g pb::NodeProto, f: Binary) -> Step<()> {
        let a = self.input(node, 0)?.clone();
        let b = self.input(node, 1)?.clone();
        let side = |v: &Value| -> Step<(Operand, usize)> {
            match v {
                Value::Row(s) => Ok((Operand::Row(*s), s.len)),
                Value::Const(c) => {
                    let row = c.as_row().ok_or_else(|| {
                        format!(
                            "a constant of shape {:?} (only a scalar, [n] or [1, n] broadcast over the batch)",
                            c.dims
                        )
                    })?;
                    Ok((Operand::Const(row.into()), row.len()))
                }
            }
        };
        match (&a, &b) {
            (Value::Const(ca), Value::Const(cb)) => {
                let folded = fold_binary(f, ca, cb)?;
                self.define(node, Value::Const(Rc::new(folded)))
            }
            _ => {
                let (oa, la) = side(&a)?;
                let (ob, lb) = side(&b)?;
                let len = match (la, lb) {
                    (x, y) if x == y => x,
                    (1, y) => y,
                    (x, 1) => x,
                    (x, y) => return Err(format!("widths {x} and {y} do not broadcast")),
                };
                let y = self.alloc(len)?;
                self.push(node, Op::Binary { f, a: oa, b: ob, y }, y)
            }
        }
    }

    fn clip(&mut self, node: &'g pb::NodeProto) -> Step<()> {
        let x = self.row(node, 0)?;
        let bound = |t: &Self, i: usize, attr: &str, default: f32| -> Step<f32> {
            if t.opset < 11 {
                return Ok(attr_float(node, attr).unwrap_or(default));
            }
            match t.optional_input(node, i)? {
                None => Ok(default),
                Some(Value::Const(c)) => c
                    .scalar_f32()
                    .ok_or_else(|| format!("{attr} is not one float")),
                Some(Value::Row(_)) => Err(format!("{attr} computed from the observation")),
            }
        };
        let lo = bound(self, 1, "min", f32::NEG_INFINITY)?;
        let hi = bound(self, 2, "max", f32::INFINITY)?;
        let y = self.alloc(x.len)?;
        self.push(node, Op::Clip { x, y, lo, hi }, y)
    }

    fn gemm(&mut self, node: &'g pb::NodeProto) -> Step<()> {
        if attr_int(node, "transA").unwrap_or(0) != 0 {
            return Err("transA = 1".into());
        }
        let trans_b = attr_int(node, "transB").unwrap_or(0) != 0;
        let alpha = attr_float(node, "alpha").unwrap_or(1.0);
        let beta = attr_float(node, "beta").unwrap_or(1.0);
        let x = self.row(node, 0)?;
        let b = self.constant(node, 1)?;
        let ([r, c], Some(w)) = (b.dims.as_slice(), b.f32s()) else {
            return Err("weights that are not a 2-D float constant".into());
        };
        let (k, n) = if trans_b { (*c, *r) } else { (*r, *c) };
        let bias = match self.optional_input(node, 2)? {
            None => None,
            Some(Value::Row(_)) => return Err("a bias computed from the observation".into()),
            Some(Value::Const(cst)) => {
                let data = cst
                    .as_row()
                    .filter(|d| d.len() == 1 || d.len() == n)
                    .ok_or_else(|| format!("a bias of shape {:?} for {n} outputs", cst.dims))?;
                let full: Vec<f32> = (0..n)
                    .map(|j| {
                        let v = if data.len() == 1 { data[0] } else { data[j] };
                        if beta == 1.0 { v } else { beta * v }
                    })
                    .collect();
                Some(full)
            }
        };
        let weight = |i: usize, j: usize| {
            if trans_b {
                w.get(j * k + i).copied()
            } else {
                w.get(i * n + j).copied()
            }
        };
        self.dense(node, x, k, n, weight, alpha, bias)
    }

    /// Appends a dense layer `x [k] -> y [n]`, weights by (input, output).
    #[allow(clippy::too_many_arguments)]
    fn dense(
        &mut self,
        node: &'g pb::NodeProto,
        x: Span,
        k: usize,
        n: usize,
        weight: impl Fn(usize, usize) -> Option<f32>,
        alpha: f32,
        bias: Option<Vec<f32>>,
    ) -> Step<()> {
        if x.len != k {
            return Err(format!("{} inputs for weights of {k} rows", x.len));
        }
        if k == 0 || n == 0 {
            return Err("an empty weight matrix".into());
        }
        let mut panels = Vec::new();
        let mut col = 0;
        while col < n {
            let left = n - col;
            let width = if left >= 32 {
                PanelWidth::W32
            } else if left > 4 {
                PanelWidth::W8
            } else {
                PanelWidth::W4
            };
            panels.push(Panel {
                width,
                col,
                w_at: 0,
            });
            col += width.get();
        }
        let total: usize = panels.iter().map(|p| p.width.get() * k).sum();
        if total > MAX_SCRATCH {
            return Err(format!("a weight matrix of more than {MAX_SCRATCH} values"));
        }
        let mut weights = Vec::with_capacity(total);
        for p in &mut panels {
            p.w_at = weights.len();
            let width = p.width.get();
            for i in 0..k {
                for j in p.col..p.col + width {
                    // Columns past n pad the last panel with zeros (never stored).
                    let v = if j < n {
                        weight(i, j).ok_or("weights shorter than their shape")?
                    } else {
                        0.0
                    };
                    weights.push(v);
                }
            }
        }
        let y = self.alloc(n)?;
        let op = Op::Dense {
            x,
            y,
            panels,
            weights: weights.into_boxed_slice(),
            alpha: (alpha != 1.0).then_some(alpha),
            bias: bias.map(Vec::into_boxed_slice),
        };
        self.push(node, op, y)
    }

    fn slice(&mut self, node: &'g pb::NodeProto) -> Step<()> {
        let x = self.row(node, 0)?;
        let ints = |t: &Self, i: usize, attr: &str| -> Step<Option<Vec<i64>>> {
            if t.opset < 10 {
                return Ok(attr_ints(node, attr));
            }
            match t.optional_input(node, i)? {
                None => Ok(None),
                Some(Value::Const(c)) => c
                    .i64s()
                    .map(|v| Some(v.to_vec()))
                    .ok_or_else(|| format!("{attr} is not an integer constant")),
                Some(Value::Row(_)) => Err(format!("{attr} computed from the observation")),
            }
        };
        let starts = ints(self, 1, "starts")?.ok_or("no starts")?;
        let ends = ints(self, 2, "ends")?.ok_or("no ends")?;
        let axes = ints(self, 3, "axes")?.unwrap_or_else(|| (0..starts.len() as i64).collect());
        let steps = ints(self, 4, "steps")?.unwrap_or_else(|| vec![1; starts.len()]);
        let ([start], [end], [axis], [step]) = (
            starts.as_slice(),
            ends.as_slice(),
            axes.as_slice(),
            steps.as_slice(),
        ) else {
            return Err("a slice over more than one axis".into());
        };
        if *axis != 1 && *axis != -1 {
            return Err(format!("axis {axis} (only the feature axis, 1)"));
        }
        let columns = slice_columns(*start, *end, *step, x.len)?;
        let y = self.alloc(columns.len())?;
        let columns = columns.into_boxed_slice();
        self.push(node, Op::Columns { x, y, columns }, y)
    }
}

/// The indices ONNX `Slice` takes from a dimension of `dim` (negative indices count from the
/// end, bounds are clamped, `step` may be negative).
fn slice_columns(start: i64, end: i64, step: i64, dim: usize) -> Step<Vec<usize>> {
    let d = i64::try_from(dim).map_err(|_| "a dimension too large".to_string())?;
    let resolve = |v: i64| if v < 0 { v.saturating_add(d) } else { v };
    let (start, end) = (resolve(start), resolve(end));
    let mut columns = Vec::new();
    if step > 0 {
        let (mut i, end) = (start.clamp(0, d), end.clamp(0, d));
        while i < end {
            columns.push(i as usize);
            i = i.saturating_add(step);
        }
    } else if step < 0 {
        let (mut i, end) = (start.clamp(0, d - 1), end.clamp(-1, d - 1));
        while i > end {
            columns.push(i as usize);
            i = i.saturating_add(step);
        }
    } else {
        return Err("step 0".into());
    }
    Ok(columns)
}

fn fold_binary(f: Binary, a: &Const, b: &Const) -> Step<Const> {
    let (Some(x), Some(y)) = (a.f32s(), b.f32s()) else {
        return Err("integer arithmetic".into());
    };
    let (dims, data) = if a.dims == b.dims {
        (
            a.dims.clone(),
            x.iter().zip(y).map(|(p, q)| f.apply(*p, *q)).collect(),
        )
    } else if let [q] = y {
        if a.dims.len() < b.dims.len() {
            return Err("constants that broadcast to a higher rank".into());
        }
        (a.dims.clone(), x.iter().map(|p| f.apply(*p, *q)).collect())
    } else if let [p] = x {
        if b.dims.len() < a.dims.len() {
            return Err("constants that broadcast to a higher rank".into());
        }
        (b.dims.clone(), y.iter().map(|q| f.apply(*p, *q)).collect())
    } else {
        return Err(format!("constants of shapes {:?} and {:?}", a.dims, b.dims));
    };
    Ok(Const {
        dims,
        data: ConstData::F32(data),
    })
}

fn attr<'n>(node: &'n pb::NodeProto, name: &str) -> Option<&'n pb::AttributeProto> {
    node.attribute.iter().find(|a| a.name == name)
}

fn attr_int(node: &pb::NodeProto, name: &str) -> Option<i64> {
    attr(node, name).map(|a| a.i)
}

fn attr_float(node: &pb::NodeProto, name: &str) -> Option<f32> {
    attr(node, name).map(|a| a.f)
}

fn attr_ints(node: &pb::NodeProto, name: &str) -> Option<Vec<i64>> {
    attr(node, name).map(|a| a.ints.clone())
}

fn unary_of(op: &str, node: &pb::NodeProto) -> Step<Option<Unary>> {
    Ok(Some(match op {
        "Tanh" => Unary::Tanh,
        "Sigmoid" => Unary::Sigmoid,
        "Relu" => Unary::Relu,
        "LeakyRelu" => Unary::LeakyRelu(attr_float(node, "alpha").unwrap_or(0.01).to_bits()),
        "Sin" => Unary::Sin,
        "Cos" => Unary::Cos,
        "Exp" => Unary::Exp,
        "Log" => Unary::Log,
        "Neg" => Unary::Neg,
        "Abs" => Unary::Abs,
        "Sqrt" => Unary::Sqrt,
        "Reciprocal" => Unary::Reciprocal,
        _ => return Ok(None),
    }))
}

fn binary_of(op: &str) -> Option<Binary> {
    Some(match op {
        "Add" => Binary::Add,
        "Sub" => Binary::Sub,
        "Mul" => Binary::Mul,
        "Div" => Binary::Div,
        _ => return None,
    })
}

/// A `Constant` node's value: `value` (a tensor), `value_float(s)` or `value_int(s)`.
fn constant_value(node: &pb::NodeProto) -> Step<Const> {
    let a = node.attribute.first().ok_or("a Constant without a value")?;
    match a.name.as_str() {
        "value" => {
            let t = a.t.as_ref().ok_or("a value attribute without a tensor")?;
            decode_tensor(t)
        }
        "value_float" => Ok(Const {
            dims: vec![],
            data: ConstData::F32(vec![a.f]),
        }),
        "value_floats" => Ok(Const {
            dims: vec![a.floats.len()],
            data: ConstData::F32(a.floats.clone()),
        }),
        "value_int" => Ok(Const {
            dims: vec![],
            data: ConstData::I64(vec![a.i]),
        }),
        "value_ints" => Ok(Const {
            dims: vec![a.ints.len()],
            data: ConstData::I64(a.ints.clone()),
        }),
        other => Err(format!("a Constant given as {other}")),
    }
}

/// Translates `model`'s graph for the exact path, or says which node it cannot run.
pub(crate) fn translate(
    model: &pb::ModelProto,
    names: &Names<'_>,
) -> Result<ExactPlan, Unsupported> {
    let whole = |reason: String| Unsupported {
        op: "(graph)".into(),
        node: "(graph)".into(),
        reason,
    };
    let graph = model
        .graph
        .as_ref()
        .ok_or_else(|| whole("no graph".into()))?;
    let opset = model
        .opset_import
        .iter()
        .find(|o| o.domain.is_empty() || o.domain == "ai.onnx")
        .map_or(i64::MAX, |o| o.version);
    let mut t = Translator {
        values: HashMap::new(),
        scratch: 0,
        ops: Vec::new(),
        opset,
    };
    for init in &graph.initializer {
        let c = decode_tensor(init).map_err(|e| Unsupported {
            op: "(initializer)".into(),
            node: init.name.clone(),
            reason: e,
        })?;
        t.values
            .insert(init.name.as_str(), Value::Const(Rc::new(c)));
    }
    let (obs_name, n) = names.obs;
    let obs = t.alloc(n).map_err(whole)?;
    t.values.insert(obs_name, Value::Row(obs));
    let state = match names.state {
        Some((input, _, m)) => {
            let s = t.alloc(m).map_err(whole)?;
            t.values.insert(input, Value::Row(s));
            Some(s)
        }
        None => None,
    };
    for (index, node) in graph.node.iter().enumerate() {
        t.node(node).map_err(|reason| Unsupported {
            op: node.op_type.clone(),
            node: if node.name.is_empty() {
                format!("#{index}")
            } else {
                node.name.clone()
            },
            reason,
        })?;
    }
    let output = |name: &str, width: usize| -> Result<Span, Unsupported> {
        match t.values.get(name) {
            Some(Value::Row(s)) if s.len == width => Ok(*s),
            Some(Value::Row(s)) => Err(whole(format!(
                "output {name:?} has {} values per row, the sidecar says {width}",
                s.len
            ))),
            Some(Value::Const(_)) => Err(whole(format!(
                "output {name:?} is a constant, not computed from the observation"
            ))),
            None => Err(whole(format!("output {name:?} is not computed"))),
        }
    };
    let out = output(names.out.0, names.out.1)?;
    let state_out = match names.state {
        Some((_, name, m)) => Some(output(name, m)?),
        None => None,
    };
    Ok(ExactPlan {
        ops: t.ops,
        scratch: t.scratch,
        obs,
        state,
        out,
        state_out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slice_columns_follow_onnx() {
        assert_eq!(
            slice_columns(0, 36, 1, 47).unwrap(),
            (0..36).collect::<Vec<_>>()
        );
        assert_eq!(
            slice_columns(-3, i64::MAX, 1, 47).unwrap(),
            vec![44, 45, 46]
        );
        assert_eq!(slice_columns(44, 100, 1, 47).unwrap(), vec![44, 45, 46]);
        assert_eq!(slice_columns(0, 10, 4, 47).unwrap(), vec![0, 4, 8]);
        assert_eq!(slice_columns(-1, i64::MIN, -1, 3).unwrap(), vec![2, 1, 0]);
        assert_eq!(slice_columns(5, 2, -2, 47).unwrap(), vec![5, 3]);
        assert!(slice_columns(3, 2, 1, 47).unwrap().is_empty());
        assert!(slice_columns(0, 1, 0, 47).is_err());
    }

    #[test]
    fn dense_sums_each_output_in_input_order() {
        // One output over 40 inputs whose order matters in f32: big + small + -big.
        let k = 40;
        let mut x = vec![1.0f32; k];
        x[0] = 1.0e8;
        x[1] = 1.0;
        x[2] = -1.0e8;
        let weights: Vec<f32> = (0..k).flat_map(|_| [1.0f32; 4]).collect();
        let panels = [Panel {
            width: PanelWidth::W4,
            col: 0,
            w_at: 0,
        }];
        let mut out = [0.0f32; 3];
        dense(&x, &mut out, &panels, &weights, None, None).unwrap();
        let mut want = 0.0f32;
        for v in &x {
            want += v;
        }
        assert_eq!(out[0].to_bits(), want.to_bits());
        assert_eq!(want, 37.0, "((1e8 + 1) - 1e8) + 37 ones = 0 + 37 in f32");
    }

    #[test]
    fn unary_functions_are_libm() {
        for x in [-3.5f32, -0.3, 0.0, 0.1, 0.7, 2.0, 12.0] {
            assert_eq!(Unary::Tanh.apply(x).to_bits(), libm::tanhf(x).to_bits());
            assert_eq!(
                Unary::Sigmoid.apply(x).to_bits(),
                (1.0 / (1.0 + libm::expf(-x))).to_bits()
            );
            assert_eq!(Unary::Sin.apply(x).to_bits(), libm::sinf(x).to_bits());
        }
        assert_eq!(Unary::Relu.apply(-2.0), 0.0);
        assert!(Unary::Relu.apply(f32::NAN).is_nan());
        assert_eq!(Unary::Abs.apply(-2.0), 2.0);
        assert_eq!(Unary::LeakyRelu(0.5f32.to_bits()).apply(-2.0), -1.0);
    }
}
