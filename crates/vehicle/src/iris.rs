//! The `iris` model: a planar PX4-like cascade standing in for the paper's Gazebo 3DR Iris.
//!
//! Horizontal: a world-frame PI velocity loop (like PX4's `MPC_XY_VEL_P_ACC` / `_I_ACC`) gives an
//! acceleration command, mapped to a tilt `atan(a / g)` and limited (tilt limit, and the tilt at
//! which the thrust limit can still hold altitude); the tilt follows with a first-order attitude
//! lag; the vehicle accelerates with `g tan(tilt)` minus linear drag.
//! Yaw: a PI yaw-rate loop gives a yaw-acceleration command (limited), which the vehicle follows
//! with a first-order torque lag, minus linear yaw damping.
//! Integrated with explicit Euler (trapezoidal for the pose) at `1 / substep_s` (1 kHz).

use scoutflow_msg::{BodyVelocity, Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::{Limits, VehicleState};

/// Standard gravity, m/s^2.
const G_MPS2: f64 = 9.80665;

/// Parameters of the `iris` model. The defaults give a 0 -> 0.5 m/s step that reaches 90 % in
/// 1.1 s with about 6 % overshoot, and a 0 -> 0.5 rad/s yaw-rate step that reaches 90 % in 0.6 s
/// with about 7 % overshoot (measured in `docs/vehicle-models.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IrisParams {
    /// Velocity-loop proportional gain, (m/s^2) per (m/s) (1.6; PX4 `MPC_XY_VEL_P_ACC` is 1.8).
    pub vel_p: f64,
    /// Velocity-loop integral gain, (m/s^2) per m (0.8; PX4 `MPC_XY_VEL_I_ACC` is 0.4).
    pub vel_i: f64,
    /// Tilt limit, radians (35 degrees; PX4 `MPC_TILTMAX_AIR` is 45).
    pub tilt_max_rad: f64,
    /// Maximum thrust over weight (2.0): the tilt cannot pass `acos(1 / thrust_to_weight)` (60
    /// degrees), where full thrust just holds altitude.
    pub thrust_to_weight: f64,
    /// Attitude time constant, seconds (0.15): tilt follows its command with this first-order lag.
    pub attitude_tau_s: f64,
    /// Linear drag, 1/s (0.3): deceleration per unit of world-frame velocity.
    pub drag_per_s: f64,
    /// Yaw-rate loop proportional gain, (rad/s^2) per (rad/s) (3.0).
    pub yaw_rate_p: f64,
    /// Yaw-rate loop integral gain, (rad/s^2) per rad (2.0).
    pub yaw_rate_i: f64,
    /// Yaw-acceleration limit, rad/s^2 (10).
    pub yaw_accel_max_radps2: f64,
    /// Yaw torque time constant, seconds (0.15).
    pub yaw_tau_s: f64,
    /// Yaw damping, 1/s (0.5).
    pub yaw_drag_per_s: f64,
    /// Integration substep, seconds (0.001: 1 kHz).
    pub substep_s: f64,
}

impl Default for IrisParams {
    fn default() -> Self {
        Self {
            vel_p: 1.6,
            vel_i: 0.8,
            tilt_max_rad: 35f64.to_radians(),
            thrust_to_weight: 2.0,
            attitude_tau_s: 0.15,
            drag_per_s: 0.3,
            yaw_rate_p: 3.0,
            yaw_rate_i: 2.0,
            yaw_accel_max_radps2: 10.0,
            yaw_tau_s: 0.15,
            yaw_drag_per_s: 0.5,
            substep_s: 0.001,
        }
    }
}

impl IrisParams {
    /// The tilt limit in force: the smaller of `tilt_max_rad` and the thrust-limited tilt.
    pub fn effective_tilt_max_rad(&self) -> f64 {
        let thrust_tilt = if self.thrust_to_weight > 1.0 {
            (1.0 / self.thrust_to_weight).acos()
        } else {
            0.0
        };
        self.tilt_max_rad.min(thrust_tilt).max(0.0)
    }
}

/// Most substeps one `step` call runs (guards against a huge `dt_s`).
const MAX_SUBSTEPS: usize = 1_000_000;

/// The `iris` model's internal state (pose and velocity live in [`VehicleState`]).
#[derive(Debug, Clone, PartialEq)]
pub struct IrisModel {
    /// Parameters.
    pub params: IrisParams,
    /// Limits the setpoint is clamped to.
    pub limits: Limits,
    /// Tilt, world frame, radians: the direction and size of the thrust's horizontal lean.
    tilt_rad: [f64; 2],
    /// Integral of the world-frame velocity error, metres.
    vel_err_int_m: [f64; 2],
    /// Yaw acceleration, rad/s^2.
    yaw_accel_radps2: f64,
    /// Integral of the yaw-rate error, radians.
    yaw_err_int_rad: f64,
}

impl Default for IrisModel {
    fn default() -> Self {
        Self::new(IrisParams::default(), Limits::default())
    }
}

impl IrisModel {
    /// A model at rest with the given parameters and limits.
    pub fn new(params: IrisParams, limits: Limits) -> Self {
        Self {
            params,
            limits,
            tilt_rad: [0.0; 2],
            vel_err_int_m: [0.0; 2],
            yaw_accel_radps2: 0.0,
            yaw_err_int_rad: 0.0,
        }
    }

    /// Clears the internal states (tilt, integrators, yaw acceleration): hovering.
    pub fn reset(&mut self) {
        *self = Self::new(self.params, self.limits);
    }

    /// The size of the current tilt, radians.
    pub fn tilt_rad(&self) -> f64 {
        self.tilt_rad[0].hypot(self.tilt_rad[1])
    }

    /// Sets the internal states to the equilibrium of flying steadily at `state.vel` (tilt and
    /// integrators balance the drag), so that a run can start in motion.
    pub fn trim(&mut self, state: &VehicleState) {
        let p = self.params;
        let v_w = state
            .pose
            .rotate_to_world([state.vel.vx_mps, state.vel.vy_mps]);
        for ((tilt, int), v) in self
            .tilt_rad
            .iter_mut()
            .zip(&mut self.vel_err_int_m)
            .zip(v_w)
        {
            let a = p.drag_per_s * v;
            *tilt = (a / G_MPS2).atan();
            *int = if p.vel_i > 0.0 { a / p.vel_i } else { 0.0 };
        }
        let yaw_accel = p.yaw_drag_per_s * state.vel.yaw_rate_radps;
        self.yaw_accel_radps2 = yaw_accel;
        self.yaw_err_int_rad = if p.yaw_rate_i > 0.0 {
            yaw_accel / p.yaw_rate_i
        } else {
            0.0
        };
    }

    /// Advances the state by `dt_s` in substeps of about `params.substep_s`. The body-frame
    /// setpoint is turned into the world frame once, at the yaw the step starts with (as PX4 does
    /// with a body-frame offboard setpoint when it arrives).
    pub fn step(&mut self, state: &mut VehicleState, setpoint: BodyVelocity, dt_s: f64) {
        let Some(mut run) = self.begin(state, setpoint, dt_s) else {
            return;
        };
        for _ in 0..run.n {
            self.substep(&mut run);
        }
        run.finish(state);
    }

    /// [`IrisModel::step`] of many models at once, each with its own state and setpoint: the
    /// same operations on each model in the same order, so the same bits as stepping them one
    /// after another, but the substeps of different models are interleaved. One model's substep
    /// is a chain of dependent operations (`hypot`, `atan`, `tan`, divisions) that leaves most
    /// of the CPU idle; the next model's chain fills it.
    pub fn step_many(models: &mut [(&mut IrisModel, &mut VehicleState, BodyVelocity)], dt_s: f64) {
        let mut runs: Vec<Option<Run>> = models
            .iter_mut()
            .map(|(m, state, sp)| m.begin(state, *sp, dt_s))
            .collect();
        let n = runs.iter().flatten().map(|r| r.n).max().unwrap_or(0);
        for i in 0..n {
            for ((m, _, _), run) in models.iter_mut().zip(&mut runs) {
                if let Some(run) = run
                    && i < run.n
                {
                    m.substep(run);
                }
            }
        }
        for ((_, state, _), run) in models.iter_mut().zip(runs) {
            if let Some(run) = run {
                run.finish(state);
            }
        }
    }

    /// What a step starts from; `None` for a `dt_s` that is not a positive number.
    fn begin(&self, state: &VehicleState, setpoint: BodyVelocity, dt_s: f64) -> Option<Run> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return None;
        }
        let sp = crate::model::safe_setpoint(&self.limits, setpoint);
        let sp_w = state.pose.rotate_to_world([sp.vx_mps, sp.vy_mps]);
        let h_nominal = if self.params.substep_s > 0.0 {
            self.params.substep_s
        } else {
            0.001
        };
        let n = ((dt_s / h_nominal).round() as usize).clamp(1, MAX_SUBSTEPS);
        let h = dt_s / n as f64;
        let pose = state.pose;
        let v_w = pose.rotate_to_world([state.vel.vx_mps, state.vel.vy_mps]);
        Some(Run {
            n,
            k: SubstepConsts::new(&self.params, h),
            sp_w,
            sp_yaw_rate: sp.yaw_rate_radps,
            pose,
            v_w,
            rate: state.vel.yaw_rate_radps,
        })
    }

    /// One substep of a step: velocity, yaw rate and pose.
    #[inline(always)]
    fn substep(&mut self, run: &mut Run) {
        let h = run.k.h;
        let v_new = self.substep_xy(run.v_w, run.sp_w, &run.k);
        let rate_new = self.substep_yaw(run.rate, run.sp_yaw_rate, &run.k);
        run.pose.x_m += 0.5 * (run.v_w[0] + v_new[0]) * h;
        run.pose.y_m += 0.5 * (run.v_w[1] + v_new[1]) * h;
        run.pose.yaw_rad += 0.5 * (run.rate + rate_new) * h;
        run.v_w = v_new;
        run.rate = rate_new;
    }

    /// One horizontal substep; returns the new world-frame velocity.
    #[inline(always)]
    fn substep_xy(&mut self, v_w: [f64; 2], sp_w: [f64; 2], k: &SubstepConsts) -> [f64; 2] {
        let p = &self.params;
        let h = k.h;
        let err = [sp_w[0] - v_w[0], sp_w[1] - v_w[1]];
        let a_cmd = [
            p.vel_p * err[0] + p.vel_i * self.vel_err_int_m[0],
            p.vel_p * err[1] + p.vel_i * self.vel_err_int_m[1],
        ];
        let a_norm = a_cmd[0].hypot(a_cmd[1]);
        let tilt_cmd_norm = (a_norm / G_MPS2).atan();
        let tilt_max = k.tilt_max_rad;
        let saturated = tilt_cmd_norm > tilt_max;
        let scale = if a_norm > 0.0 {
            tilt_cmd_norm.min(tilt_max) / a_norm
        } else {
            0.0
        };
        // Conditional integration (anti-windup): hold the integrator while the tilt saturates.
        if !saturated {
            self.vel_err_int_m[0] += err[0] * h;
            self.vel_err_int_m[1] += err[1] * h;
        }
        let lag = k.attitude_lag;
        for (tilt, a) in self.tilt_rad.iter_mut().zip(a_cmd) {
            *tilt += (a * scale - *tilt) * lag;
        }
        let tilt = self.tilt_rad();
        let a_mag = if tilt > 0.0 {
            G_MPS2 * tilt.tan() / tilt
        } else {
            G_MPS2
        };
        [
            v_w[0] + (a_mag * self.tilt_rad[0] - p.drag_per_s * v_w[0]) * h,
            v_w[1] + (a_mag * self.tilt_rad[1] - p.drag_per_s * v_w[1]) * h,
        ]
    }

    /// One yaw substep; returns the new yaw rate.
    #[inline(always)]
    fn substep_yaw(&mut self, rate: f64, sp_rate: f64, k: &SubstepConsts) -> f64 {
        let p = &self.params;
        let h = k.h;
        let err = sp_rate - rate;
        let cmd = p.yaw_rate_p * err + p.yaw_rate_i * self.yaw_err_int_rad;
        let limit = k.yaw_accel_limit;
        if cmd.abs() <= limit {
            self.yaw_err_int_rad += err * h;
        }
        let cmd = cmd.clamp(-limit, limit);
        let lag = k.yaw_lag;
        self.yaw_accel_radps2 += (cmd - self.yaw_accel_radps2) * lag;
        rate + (self.yaw_accel_radps2 - p.yaw_drag_per_s * rate) * h
    }
}

/// One step in progress: its substeps and the state they carry.
struct Run {
    /// Substeps of the step.
    n: usize,
    /// What every substep shares.
    k: SubstepConsts,
    /// The setpoint's velocity, world frame.
    sp_w: [f64; 2],
    /// The setpoint's yaw rate.
    sp_yaw_rate: f64,
    /// The pose so far (yaw not yet wrapped).
    pose: Pose2,
    /// The velocity so far, world frame.
    v_w: [f64; 2],
    /// The yaw rate so far.
    rate: f64,
}

impl Run {
    /// Writes the step's end into `state`.
    fn finish(self, state: &mut VehicleState) {
        let mut pose = self.pose;
        pose.yaw_rad = wrap_angle(pose.yaw_rad);
        let v_b = pose.rotate_to_body(self.v_w);
        state.pose = Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad);
        state.vel = BodyVelocity::new(v_b[0], v_b[1], self.rate);
    }
}

/// What every substep of one [`IrisModel::step`] shares: the substep and the quantities of the
/// parameters and the substep alone, worked out once per step instead of once per substep (the
/// thrust-limited tilt's `acos` was a fifth of the model's time). The same expressions, so the
/// same bits.
struct SubstepConsts {
    /// Substep, seconds.
    h: f64,
    /// [`IrisParams::effective_tilt_max_rad`].
    tilt_max_rad: f64,
    /// The attitude lag's share per substep, `h / max(tau, h)` at most 1.
    attitude_lag: f64,
    /// The yaw torque lag's share per substep.
    yaw_lag: f64,
    /// The yaw-acceleration limit (not negative).
    yaw_accel_limit: f64,
}

impl SubstepConsts {
    fn new(p: &IrisParams, h: f64) -> Self {
        Self {
            h,
            tilt_max_rad: p.effective_tilt_max_rad(),
            attitude_lag: (h / p.attitude_tau_s.max(h)).min(1.0),
            yaw_lag: (h / p.yaw_tau_s.max(h)).min(1.0),
            yaw_accel_limit: p.yaw_accel_max_radps2.max(0.0),
        }
    }
}
