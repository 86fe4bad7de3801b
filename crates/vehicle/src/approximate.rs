//! The `approximate` model: the paper's section 4.2.1 transition function.

use scoutflow_msg::BodyVelocity;

use crate::{Limits, ResponseTable, VehicleState, integrate_pose};

/// The step length the response tables are defined for, seconds (the local-planner step).
pub const TABLE_STEP_S: f64 = 0.1;

/// Per axis, `v_new = v + tau(|v_des - v|) * (v_des - v)`: the velocity closes the fraction `tau`
/// of the remaining difference in one step, `tau` looked up in the linear table for body x and y
/// and in the angular table for the yaw rate.
///
/// The paper prints `v_new = v + v * tau`, which from rest never moves and otherwise drifts away
/// from zero whatever the setpoint; we read it as a move toward the setpoint (see
/// `docs/vehicle-models.md`). The table is per 0.1 s step ([`TABLE_STEP_S`]); a step of another
/// length `dt` closes `1 - (1 - tau)^(dt / 0.1)` of the difference, so that two 0.05 s steps
/// close what one 0.1 s step does (for a constant `tau`).
#[derive(Debug, Clone, PartialEq)]
pub struct ApproximateModel {
    /// The response table.
    pub table: ResponseTable,
    /// Limits the setpoint is clamped to.
    pub limits: Limits,
}

impl Default for ApproximateModel {
    /// The identified table and SPEC.md's limits.
    fn default() -> Self {
        Self::new(ResponseTable::identified(), Limits::default())
    }
}

impl ApproximateModel {
    /// A model with the given table and limits.
    pub fn new(table: ResponseTable, limits: Limits) -> Self {
        Self { table, limits }
    }

    /// The new body velocity after one 0.1 s step from `vel` toward `setpoint` (clamped here).
    pub fn next_velocity(&self, vel: BodyVelocity, setpoint: BodyVelocity) -> BodyVelocity {
        self.next_velocity_after(vel, setpoint, TABLE_STEP_S)
    }

    /// The new body velocity after a step of `dt_s` seconds.
    pub fn next_velocity_after(
        &self,
        vel: BodyVelocity,
        setpoint: BodyVelocity,
        dt_s: f64,
    ) -> BodyVelocity {
        let sp = crate::model::safe_setpoint(&self.limits, setpoint);
        let steps = dt_s / TABLE_STEP_S;
        let step = |v: f64, target: f64, tau: &dyn Fn(f64) -> f64| {
            let diff = target - v;
            let t = tau(diff);
            let t = if (steps - 1.0).abs() < 1e-12 {
                t
            } else {
                1.0 - (1.0 - t).powf(steps)
            };
            v + t * diff
        };
        BodyVelocity::new(
            step(vel.vx_mps, sp.vx_mps, &|d| self.table.linear_tau(d)),
            step(vel.vy_mps, sp.vy_mps, &|d| self.table.linear_tau(d)),
            step(vel.yaw_rate_radps, sp.yaw_rate_radps, &|d| {
                self.table.angular_tau(d)
            }),
        )
    }

    /// Advances the state by one step: new velocity from the table, pose by the mean velocity.
    pub fn step(&mut self, state: &mut VehicleState, setpoint: BodyVelocity, dt_s: f64) {
        let new_vel = self.next_velocity_after(state.vel, setpoint, dt_s);
        state.pose = integrate_pose(&state.pose, state.vel, new_vel, dt_s);
        state.vel = new_vel;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TableRow;

    fn table() -> ResponseTable {
        ResponseTable {
            linear: vec![
                TableRow {
                    delta: 0.4,
                    tau: 0.5,
                },
                TableRow {
                    delta: 0.2,
                    tau: 0.25,
                },
                TableRow {
                    delta: 0.05,
                    tau: 0.1,
                },
            ],
            angular: vec![
                TableRow {
                    delta: 0.1,
                    tau: 0.8,
                },
                TableRow {
                    delta: 0.01,
                    tau: 0.4,
                },
            ],
        }
    }

    #[test]
    fn uses_the_right_row() {
        let m = ApproximateModel::new(table(), Limits::default());
        // x: diff 0.5 -> row 0.4, tau 0.5 -> 0.25. y: diff -0.3 -> row 0.2, tau 0.25 -> -0.075.
        // yaw: diff 0.05 -> row 0.01, tau 0.4 -> 0.02.
        let v = m.next_velocity(BodyVelocity::default(), BodyVelocity::new(0.5, -0.3, 0.05));
        assert!((v.vx_mps - 0.25).abs() < 1e-12, "{v:?}");
        assert!((v.vy_mps + 0.075).abs() < 1e-12, "{v:?}");
        assert!((v.yaw_rate_radps - 0.02).abs() < 1e-12, "{v:?}");
        // diff 0.02, below every row: the smallest (tau 0.1).
        let v = m.next_velocity(
            BodyVelocity::new(0.48, 0.0, 0.0),
            BodyVelocity::new(0.5, 0.0, 0.0),
        );
        assert!((v.vx_mps - 0.482).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn moves_toward_the_setpoint_monotonically() {
        for table in [ResponseTable::identified(), ResponseTable::paper(), table()] {
            let mut m = ApproximateModel::new(table, Limits::default());
            let mut state = VehicleState::default();
            let sp = BodyVelocity::new(0.5, -0.5, 0.5);
            let mut last = state.vel;
            for _ in 0..200 {
                m.step(&mut state, sp, 0.1);
                let v = state.vel;
                assert!(v.vx_mps >= last.vx_mps && v.vx_mps <= 0.5, "{v:?}");
                assert!(v.vy_mps <= last.vy_mps && v.vy_mps >= -0.5, "{v:?}");
                assert!(v.yaw_rate_radps >= last.yaw_rate_radps && v.yaw_rate_radps <= 0.5);
                last = v;
            }
            assert!(last.vx_mps > 0.0 && last.yaw_rate_radps > 0.0);
        }
    }

    #[test]
    fn setpoint_is_clamped() {
        let m = ApproximateModel::new(ResponseTable::instant(), Limits::default());
        let v = m.next_velocity(BodyVelocity::default(), BodyVelocity::new(3.0, -3.0, 9.0));
        assert_eq!(v, BodyVelocity::new(0.5, -0.5, 0.5));
    }
}
