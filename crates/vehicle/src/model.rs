//! [`VehicleModel`]: the three models behind one enum.

use scoutflow_msg::BodyVelocity;

use crate::{
    ApproximateModel, IrisModel, Limits, ModelKind, ResponseTable, VehicleState, integrate_pose,
};

/// A vehicle model, chosen by [`ModelKind`]. Deterministic: the same calls give the same states.
#[derive(Debug, Clone, PartialEq)]
pub enum VehicleModel {
    /// The velocity equals the (clamped) setpoint after one step. Its defensive clamp uses
    /// SPEC.md's limits ([`Limits::default`]); callers clamp to their own limits first.
    Basic,
    /// The response-table model of the paper's section 4.2.1.
    Approximate(ApproximateModel),
    /// The PX4-like cascade integrated at 1 kHz, the evaluation model.
    Iris(IrisModel),
}

impl VehicleModel {
    /// The model of this kind with its defaults (the identified table for `approximate`,
    /// [`crate::IrisParams::default`] for `iris`, SPEC.md's limits).
    pub fn new(kind: ModelKind) -> Self {
        match kind {
            ModelKind::Basic => VehicleModel::Basic,
            ModelKind::Approximate => VehicleModel::Approximate(ApproximateModel::default()),
            ModelKind::Iris => VehicleModel::Iris(IrisModel::default()),
        }
    }

    /// An `approximate` model with the given table and limits.
    pub fn approximate(table: ResponseTable, limits: Limits) -> Self {
        VehicleModel::Approximate(ApproximateModel::new(table, limits))
    }

    /// An `iris` model with the given parameters and limits.
    pub fn iris(params: crate::IrisParams, limits: Limits) -> Self {
        VehicleModel::Iris(IrisModel::new(params, limits))
    }

    /// Which kind of model this is.
    pub fn kind(&self) -> ModelKind {
        match self {
            VehicleModel::Basic => ModelKind::Basic,
            VehicleModel::Approximate(_) => ModelKind::Approximate,
            VehicleModel::Iris(_) => ModelKind::Iris,
        }
    }

    /// The limits the model clamps setpoints to.
    pub fn limits(&self) -> Limits {
        match self {
            VehicleModel::Basic => Limits::default(),
            VehicleModel::Approximate(m) => m.limits,
            VehicleModel::Iris(m) => m.limits,
        }
    }

    /// Advances `state` by `dt_s` seconds (the local-planner step, 0.1 s) under the body-frame
    /// velocity setpoint. The setpoint is clamped to the limits again here; a NaN or infinite
    /// component counts as 0. A `dt_s` that is not a positive finite number leaves the state as it
    /// is.
    pub fn step(&mut self, state: &mut VehicleState, setpoint_in_body: BodyVelocity, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        match self {
            VehicleModel::Basic => {
                let new_vel = safe_setpoint(&Limits::default(), setpoint_in_body);
                state.pose = integrate_pose(&state.pose, state.vel, new_vel, dt_s);
                state.vel = new_vel;
            }
            VehicleModel::Approximate(m) => m.step(state, setpoint_in_body, dt_s),
            VehicleModel::Iris(m) => m.step(state, setpoint_in_body, dt_s),
        }
    }

    /// [`VehicleModel::step`] of many models, each with its own state and setpoint, over one
    /// `dt_s`: the same bits as stepping them one after another. The iris models among them are
    /// stepped together by [`IrisModel::step_many`], whose interleaved substeps take 0.6 of the
    /// time of one after another (`cargo bench -p scoutflow-vehicle --bench iris`).
    ///
    /// [`IrisModel::step_many`]: crate::IrisModel::step_many
    pub fn step_many(
        batch: &mut [(&mut VehicleModel, &mut VehicleState, BodyVelocity)],
        dt_s: f64,
    ) {
        let mut iris = Vec::with_capacity(batch.len());
        for (model, state, sp) in batch.iter_mut() {
            match model {
                VehicleModel::Iris(m) => iris.push((m, &mut **state, *sp)),
                other => other.step(state, *sp, dt_s),
            }
        }
        IrisModel::step_many(&mut iris, dt_s);
    }

    /// Clears any internal state (the iris model's tilt and integrators); the vehicle state is the
    /// caller's and is not touched.
    pub fn reset(&mut self) {
        if let VehicleModel::Iris(m) = self {
            m.reset();
        }
    }
}

/// The setpoint with non-finite components replaced by 0, clamped to the limits.
pub(crate) fn safe_setpoint(limits: &Limits, setpoint: BodyVelocity) -> BodyVelocity {
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    limits.clamp(BodyVelocity::new(
        finite(setpoint.vx_mps),
        finite(setpoint.vy_mps),
        finite(setpoint.yaw_rate_radps),
    ))
}
