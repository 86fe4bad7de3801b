//! [`Policy`]: an ONNX file and its sidecar, checked and translated for the exact path (or, for a
//! graph that path does not support, optimised into a tract plan).

use std::collections::{BTreeMap, HashMap};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use prost::Message;
use sha2::{Digest, Sha256};
use tract_onnx::pb;
use tract_onnx::prelude::*;

use crate::error::PolicyError;
use crate::exact::{ExactPlan, Inference, Names, translate};
use crate::graph_check::{BatchDim, CheckError, Expected, Interface, check_interface};
use crate::sidecar::{PolicyKind, Sidecar};

/// Lower-case hex sha256 of `bytes` (the sidecar's `sha256`).
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The sidecar path of a policy ONNX file: same name, `.json` extension.
pub fn sidecar_path(onnx_path: &Path) -> PathBuf {
    onnx_path.with_extension("json")
}

/// A loaded, checked policy ready to run (the deterministic action).
///
/// It runs on the exact path ([`Inference::Exact`], the same bits on every CPU) when its
/// graph uses only the operators that path supports, else on tract ([`Inference::Tract`],
/// with a warning at load); [`inference`](Self::inference) says which.
///
/// A policy keeps nothing between calls. A recurrent one (sidecar field `state`) takes its
/// memory as a second input and returns the next memory: the caller carries it
/// ([`act_with_state`](Self::act_with_state); [`crate::OnnxLocalPolicy`] does it for the
/// local planner).
#[derive(Debug, Clone)]
pub struct Policy {
    onnx_path: PathBuf,
    sidecar: Sidecar,
    io: Interface,
    engine: Engine,
}

/// What evaluates the graph.
#[derive(Debug, Clone)]
enum Engine {
    /// Our own evaluator (`crate::exact`).
    Exact(Arc<ExactPlan>),
    /// tract's plans; `fallback` says why the exact path was not taken (`None` when tract was
    /// asked for).
    Tract {
        plans: Plans,
        fallback: Option<String>,
    },
}

impl Policy {
    /// Loads `onnx_path` and the sidecar beside it, refusing the pair on any disagreement
    /// (`docs/policy-format.md`, "Refusal"). Never panics on bad files.
    ///
    /// The graph runs on the exact path when it can; a graph with an operator that path does
    /// not support runs on tract instead, and the load logs a warning naming the operator
    /// ([`inference`](Self::inference), [`fallback_reason`](Self::fallback_reason)).
    pub fn load(onnx_path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        Self::load_inner(onnx_path.as_ref(), None)
    }

    /// [`load`](Self::load) with the engine chosen: [`Inference::Exact`] refuses a graph the
    /// exact path cannot run (`NotExact`) instead of falling back; [`Inference::Tract`] runs
    /// tract even where the exact path could (to compare the two, or to measure them).
    pub fn load_with(
        onnx_path: impl AsRef<Path>,
        inference: Inference,
    ) -> Result<Self, PolicyError> {
        Self::load_inner(onnx_path.as_ref(), Some(inference))
    }

    fn load_inner(onnx_path: &Path, wanted: Option<Inference>) -> Result<Self, PolicyError> {
        let onnx_path = onnx_path.to_path_buf();
        let bytes = std::fs::read(&onnx_path).map_err(|source| PolicyError::MissingOnnx {
            path: onnx_path.clone(),
            source,
        })?;
        let json_path = sidecar_path(&onnx_path);
        let json = std::fs::read(&json_path).map_err(|source| PolicyError::MissingSidecar {
            path: json_path.clone(),
            source,
        })?;
        let sidecar = parse_sidecar(&json_path, &json, &onnx_path)?;
        let actual = sha256_hex(&bytes);
        if !actual.eq_ignore_ascii_case(&sidecar.sha256) {
            return Err(PolicyError::ShaMismatch {
                path: onnx_path,
                expected: sidecar.sha256,
                actual,
            });
        }
        let bad = |reason: String| PolicyError::BadOnnx {
            path: onnx_path.clone(),
            reason,
        };
        let proto = pb::ModelProto::decode(bytes.as_slice()).map_err(|e| {
            bad(format!(
                "protobuf decoding failed ({e}); truncated or not ONNX"
            ))
        })?;
        let expected = Expected {
            input: (&sidecar.input.name, sidecar.input.size),
            output: (&sidecar.output.name, sidecar.output.size),
            state: sidecar
                .state
                .as_ref()
                .map(|s| (s.input.as_str(), s.output.as_str(), s.size)),
        };
        let io = check_interface(&proto, &expected).map_err(|e| match e {
            CheckError::NotAModel(m) => bad(m.0),
            CheckError::Mismatch(m) => PolicyError::ShapeMismatch {
                path: onnx_path.clone(),
                what: m.what,
                expected: m.expected,
                got: m.got,
            },
        })?;
        let state_size = sidecar.state.as_ref().map_or(0, |s| s.size);
        let exact = if wanted == Some(Inference::Tract) {
            None
        } else {
            let names = Names {
                obs: (&sidecar.input.name, sidecar.input.size),
                out: (&sidecar.output.name, sidecar.output.size),
                state: sidecar
                    .state
                    .as_ref()
                    .map(|s| (s.input.as_str(), s.output.as_str(), s.size)),
            };
            Some(translate(&proto, &names))
        };
        let engine = match exact {
            Some(Ok(plan)) => Engine::Exact(Arc::new(plan)),
            Some(Err(why)) if wanted == Some(Inference::Exact) => {
                return Err(PolicyError::NotExact {
                    path: onnx_path,
                    reason: format!("node {}: {}", why.node, why.reason),
                    op: why.op,
                });
            }
            other => {
                let fallback = other.and_then(Result::err).map(|why| {
                    tracing::warn!(
                        policy = %onnx_path.display(),
                        op = %why.op,
                        "the deterministic inference path cannot run this policy ({why}); \
                         it runs on tract, whose last bits depend on the CPU"
                    );
                    why.to_string()
                });
                let plans = catch_unwind(AssertUnwindSafe(|| {
                    build_plans(&proto, sidecar.input.size, state_size, &io)
                }))
                .map_err(|_| bad("tract panicked while building the plan".to_string()))?
                .map_err(|e| bad(format!("tract could not build a plan: {e:#}")))?;
                Engine::Tract { plans, fallback }
            }
        };
        let policy = Policy {
            onnx_path,
            sidecar,
            io,
            engine,
        };
        policy.probe()?;
        Ok(policy)
    }

    /// Runs one zero observation (and zero state) and checks the outputs' shapes, so a bad
    /// graph fails at load.
    fn probe(&self) -> Result<(), PolicyError> {
        let n = self.sidecar.input.size;
        let m = self.state_size();
        // Batch 1 runs tract's concrete plan, batch 2 the symbolic one (when there is one).
        let batches: &[usize] = match &self.engine {
            Engine::Tract { plans, .. } if plans.any.is_none() => &[1],
            _ => &[1, 2],
        };
        for &batch in batches {
            let state = vec![0.0; m * batch];
            let (out, state_out) =
                self.run_raw(&vec![0.0; n * batch], &state, batch)
                    .map_err(|e| match e {
                        PolicyError::Inference { path, reason } => {
                            PolicyError::BadOnnx { path, reason }
                        }
                        other => other,
                    })?;
            if out.len() != batch * self.sidecar.output.size {
                return Err(PolicyError::ShapeMismatch {
                    path: self.onnx_path.clone(),
                    what: format!("output of a batch of {batch}"),
                    expected: format!("{} values", batch * self.sidecar.output.size),
                    got: format!("{} values", out.len()),
                });
            }
            if let Some(spec) = &self.sidecar.state
                && state_out.len() != batch * m
            {
                return Err(PolicyError::ShapeMismatch {
                    path: self.onnx_path.clone(),
                    what: format!("state output {:?} of a batch of {batch}", spec.output),
                    expected: format!("{} values", batch * m),
                    got: format!("{} values", state_out.len()),
                });
            }
        }
        Ok(())
    }

    /// Which engine runs the graph: [`Inference::Exact`] (the same bits on every CPU) or
    /// [`Inference::Tract`] (a fallback, or asked for with [`load_with`](Self::load_with)).
    pub fn inference(&self) -> Inference {
        match self.engine {
            Engine::Exact(_) => Inference::Exact,
            Engine::Tract { .. } => Inference::Tract,
        }
    }

    /// Why the graph runs on tract although the exact path was wanted: the first operator
    /// (or property) that path does not support. `None` on the exact path, and when tract
    /// was asked for.
    pub fn fallback_reason(&self) -> Option<&str> {
        match &self.engine {
            Engine::Tract { fallback, .. } => fallback.as_deref(),
            Engine::Exact(_) => None,
        }
    }

    /// The sidecar, as loaded and validated.
    pub fn sidecar(&self) -> &Sidecar {
        &self.sidecar
    }

    /// The policy's kind.
    pub fn kind(&self) -> PolicyKind {
        self.sidecar.kind
    }

    /// The policy's name (from the sidecar).
    pub fn name(&self) -> &str {
        &self.sidecar.name
    }

    /// The ONNX file it was loaded from.
    pub fn onnx_path(&self) -> &Path {
        &self.onnx_path
    }

    /// Features per observation.
    pub fn input_size(&self) -> usize {
        self.sidecar.input.size
    }

    /// Values per output (3 for local policies, rooms for global ones).
    pub fn output_size(&self) -> usize {
        self.sidecar.output.size
    }

    /// Values of a recurrent policy's state (sidecar `state.size`); 0 for a stateless one.
    pub fn state_size(&self) -> usize {
        self.sidecar.state.as_ref().map_or(0, |s| s.size)
    }

    /// Whether the policy carries a state from one step to the next.
    pub fn is_recurrent(&self) -> bool {
        self.sidecar.state.is_some()
    }

    /// The deterministic output for one observation of `input_size()` values.
    ///
    /// A recurrent policy runs from the zero state (the state of a room's first step) and only
    /// its main output is returned; use [`act_with_state`](Self::act_with_state) to carry the
    /// state.
    pub fn act(&self, obs: &[f32]) -> Result<Vec<f32>, PolicyError> {
        self.act_batch(obs, 1)
    }

    /// The outputs for `batch` observations laid out row after row; returns
    /// `batch * output_size()` values. A graph with a fixed batch of 1 is run row by row.
    /// A recurrent policy runs every row from the zero state, as [`act`](Self::act).
    pub fn act_batch(&self, obs: &[f32], batch: usize) -> Result<Vec<f32>, PolicyError> {
        let state = vec![0.0; batch.saturating_mul(self.state_size())];
        Ok(self.act_batch_with_state(obs, &state, batch)?.0)
    }

    /// One step of a recurrent policy: the output for `obs` (`input_size()` values) from the
    /// state `state` (`state_size()` values), and the next state. A stateless policy takes and
    /// returns an empty state.
    pub fn act_with_state(
        &self,
        obs: &[f32],
        state: &[f32],
    ) -> Result<(Vec<f32>, Vec<f32>), PolicyError> {
        self.act_batch_with_state(obs, state, 1)
    }

    /// [`act_with_state`](Self::act_with_state) for `batch` rows: observations and states laid
    /// out row after row; returns `batch * output_size()` outputs and `batch * state_size()`
    /// next states. Errors: `ObservationLength`, `StateLength`, `NonFiniteOutput`,
    /// `NonFiniteState`, `Inference`.
    pub fn act_batch_with_state(
        &self,
        obs: &[f32],
        state: &[f32],
        batch: usize,
    ) -> Result<(Vec<f32>, Vec<f32>), PolicyError> {
        let n = self.sidecar.input.size;
        let m = self.state_size();
        let k = self.sidecar.output.size;
        let expected = batch.saturating_mul(n);
        if obs.len() != expected {
            return Err(PolicyError::ObservationLength {
                path: self.onnx_path.clone(),
                expected,
                got: obs.len(),
            });
        }
        let expected = batch.saturating_mul(m);
        if state.len() != expected {
            return Err(PolicyError::StateLength {
                path: self.onnx_path.clone(),
                expected,
                got: state.len(),
            });
        }
        let row_by_row = matches!(&self.engine, Engine::Tract { plans, .. } if plans.any.is_none());
        let (out, state_out) = if batch == 0 {
            (Vec::new(), Vec::new())
        } else if row_by_row && batch > 1 {
            let mut all = Vec::with_capacity(batch * k);
            let mut all_state = Vec::with_capacity(batch * m);
            for (i, row) in obs.chunks_exact(n).enumerate() {
                let (o, s) = self.run_raw(row, &state[i * m..(i + 1) * m], 1)?;
                all.extend(o);
                all_state.extend(s);
            }
            (all, all_state)
        } else {
            self.run_raw(obs, state, batch)?
        };
        for (what, got, want) in [
            ("values", out.len(), batch * k),
            ("state values", state_out.len(), batch * m),
        ] {
            if got != want {
                return Err(PolicyError::Inference {
                    path: self.onnx_path.clone(),
                    reason: format!(
                        "graph returned {got} {what} for a batch of {batch}, expected {want}"
                    ),
                });
            }
        }
        if let Some((index, value)) = out.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PolicyError::NonFiniteOutput {
                path: self.onnx_path.clone(),
                index,
                value: *value,
            });
        }
        if let Some((index, value)) = state_out.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PolicyError::NonFiniteState {
                path: self.onnx_path.clone(),
                index,
                value: *value,
            });
        }
        Ok((out, state_out))
    }

    /// Runs the engine for `batch` rows; `state` is ignored (and the returned state empty) for
    /// a stateless policy.
    fn run_raw(
        &self,
        obs: &[f32],
        state: &[f32],
        batch: usize,
    ) -> Result<(Vec<f32>, Vec<f32>), PolicyError> {
        match &self.engine {
            Engine::Exact(plan) => {
                plan.run(obs, state, batch)
                    .map_err(|e| PolicyError::Inference {
                        path: self.onnx_path.clone(),
                        reason: format!("exact path: {}", e.0),
                    })
            }
            Engine::Tract { plans, .. } => self.run_tract(plans, obs, state, batch),
        }
    }

    /// Runs tract's plan for `batch` rows.
    fn run_tract(
        &self,
        plans: &Plans,
        obs: &[f32],
        state: &[f32],
        batch: usize,
    ) -> Result<(Vec<f32>, Vec<f32>), PolicyError> {
        let fail = |e: TractError| PolicyError::Inference {
            path: self.onnx_path.clone(),
            reason: format!("{e:#}"),
        };
        let input = Tensor::from_shape(&[batch, self.sidecar.input.size], obs).map_err(fail)?;
        let inputs: TVec<TValue> = match self.io.state {
            None => tvec!(input.into()),
            Some((state_input, _)) => {
                let state = Tensor::from_shape(&[batch, self.state_size()], state).map_err(fail)?;
                // check_interface placed the two inputs at 0 and 1.
                if state_input < self.io.obs_input {
                    tvec!(state.into(), input.into())
                } else {
                    tvec!(input.into(), state.into())
                }
            }
        };
        let plan = plans.plan_for(batch);
        let outputs = plan.run(inputs).map_err(fail)?;
        let take = |index: usize| -> Result<Vec<f32>, PolicyError> {
            let value = outputs.get(index).ok_or_else(|| PolicyError::Inference {
                path: self.onnx_path.clone(),
                reason: format!(
                    "the plan returned {} outputs, output {index} is missing",
                    outputs.len()
                ),
            })?;
            value
                .try_as_plain_ram()
                .and_then(|v| v.as_slice::<f32>().map(|s| s.to_vec()))
                .map_err(fail)
        };
        let out = take(self.io.main_output)?;
        let state_out = match self.io.state {
            Some((_, state_output)) => take(state_output)?,
            None => Vec::new(),
        };
        Ok((out, state_out))
    }
}

fn parse_sidecar(json_path: &Path, json: &[u8], onnx_path: &Path) -> Result<Sidecar, PolicyError> {
    let invalid = |field: String, reason: String| PolicyError::InvalidSidecar {
        path: json_path.to_path_buf(),
        field,
        reason,
    };
    let text = std::str::from_utf8(json)
        .map_err(|e| invalid("(json)".into(), format!("is not UTF-8 text: {e}")))?;
    let sidecar = Sidecar::from_json_str(text).map_err(|i| invalid(i.field, i.reason))?;
    sidecar.validate().map_err(|i| invalid(i.field, i.reason))?;
    let file_name = onnx_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if sidecar.onnx != file_name {
        return Err(invalid(
            "onnx".into(),
            format!("is {:?} but the file loaded is {file_name:?}", sidecar.onnx),
        ));
    }
    Ok(sidecar)
}

/// Most batch sizes that get a plan of their own (others share the symbolic plan).
const MAX_CONCRETE_PLANS: usize = 8;

type Plan = Arc<TypedRunnableModel>;

/// The optimised plans of one graph.
#[derive(Debug, Clone)]
struct Plans {
    /// Batch fixed to 1 (the latency path of `act`).
    one: Plan,
    /// Symbolic batch, when the graph allows it.
    any: Option<Plan>,
    /// The decluttered model with its batch symbol, to make plans for other batch sizes.
    generic: Option<(Arc<TypedModel>, Symbol)>,
    /// Plans made for other batch sizes, shared by clones.
    concrete: Arc<Mutex<BTreeMap<usize, Plan>>>,
}

impl Plans {
    /// The plan for `batch`: batch 1's, a cached concrete one, or the symbolic one.
    fn plan_for(&self, batch: usize) -> Plan {
        let Some(any) = &self.any else {
            return self.one.clone();
        };
        if batch == 1 {
            return self.one.clone();
        }
        let (Some((typed, sym)), Ok(mut cache)) = (&self.generic, self.concrete.lock()) else {
            return any.clone();
        };
        if let Some(p) = cache.get(&batch) {
            return p.clone();
        }
        if cache.len() < MAX_CONCRETE_PLANS
            && let Ok(Ok(p)) = catch_unwind(AssertUnwindSafe(|| concrete_plan(typed, sym, batch)))
        {
            cache.insert(batch, p.clone());
            return p;
        }
        any.clone()
    }
}

/// A plan with the batch symbol set to `batch`: its kernels are picked at build time.
fn concrete_plan(typed: &TypedModel, sym: &Symbol, batch: usize) -> TractResult<Plan> {
    let subs = HashMap::from([(sym.clone(), TDim::Val(batch as i64))]);
    typed.set_symbols(&subs)?.into_optimized()?.into_runnable()
}

fn build_plans(
    proto: &pb::ModelProto,
    in_size: usize,
    state_size: usize,
    io: &Interface,
) -> TractResult<Plans> {
    // Our own checks cover the declared outputs; tract infers them (value_info of other
    // exporters carries symbols that would clash with ours, see FACTS.md).
    let framework = tract_onnx::onnx()
        .with_ignore_output_shapes(true)
        .with_ignore_value_info(true);
    let mut model = framework.model_for_proto_model(proto)?;
    let concrete = Arc::new(Mutex::new(BTreeMap::new()));
    if io.batch == BatchDim::One {
        model = model.with_input_fact(io.obs_input, f32::fact([1, in_size]).into())?;
        if let Some((state_input, _)) = io.state {
            model = model.with_input_fact(state_input, f32::fact([1, state_size]).into())?;
        }
        let one = model.into_optimized()?.into_runnable()?;
        return Ok(Plans {
            one,
            any: None,
            generic: None,
            concrete,
        });
    }
    let b = model.symbols.sym("batch");
    let fact = f32::fact(&[b.to_dim(), in_size.to_dim()]);
    model = model.with_input_fact(io.obs_input, fact.into())?;
    if let Some((state_input, _)) = io.state {
        let fact = f32::fact(&[b.to_dim(), state_size.to_dim()]);
        model = model.with_input_fact(state_input, fact.into())?;
    }
    let typed = model.into_typed()?.into_decluttered()?;
    let one = concrete_plan(&typed, &b, 1)?;
    let any = typed.clone().into_optimized()?.into_runnable()?;
    Ok(Plans {
        one,
        any: Some(any),
        generic: Some((Arc::new(typed), b)),
        concrete,
    })
}
