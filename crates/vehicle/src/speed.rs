//! The fastest ground speed each vehicle model can reach (SPEC.md "Kinematic lower bound": "use
//! the model's real top speed if it overshoots the limit").
//!
//! Body x and body y setpoints are each clamped to the limit, so a setpoint's ground speed is at
//! most `hypot(limit, limit)` (v_diag). What the vehicle flies can exceed that where the model
//! overshoots:
//!
//! - `basic`: the velocity is the clamped setpoint: v_diag.
//! - `approximate`: per axis `v' = v + t (v_sp - v)` with `t` from the response table. With every
//!   `t` in [0, 1] the velocity never leaves the setpoints' range, so v_diag; a `t` in (1, 2)
//!   lets it overshoot, to at most `limit t / (2 - t)` per axis (the bound that step keeps).
//! - `iris`: a world-frame velocity loop (PI, attitude lag, drag). For small tilts it is linear
//!   and the same on both axes, so the world velocity is a convolution of the world setpoint
//!   with one impulse response `g`, and |v| <= ||g||_1 max |v_sp| (the peak-to-peak gain) for
//!   any setpoint history, turned by any heading. [`top_ground_speed_mps`] measures `g` on the
//!   model itself, at an amplitude small enough that the tilt's tangent is its angle, with
//!   setpoints held for one 0.05 s tick (the finest rate anything commands it at), every 1 ms
//!   substep, and takes the worst phase within the tick; then adds [`IRIS_NONLINEAR_MARGIN`]
//!   for the tangent's gain at the tilts a 0.5 m/s vehicle flies (below 10 degrees: tan x / x
//!   < 1.011). `the_iris_model_never_beats_its_top_speed` flies the model with the setpoint
//!   pattern that excites that worst case, and with random ones, at full amplitude.

use scoutflow_msg::{BodyVelocity, Pose2};

use crate::{IrisModel, Limits, ModelKind, ResponseTable, VehicleState};

/// The setpoint tick the iris model's impulse response is measured over, seconds.
pub const COMMAND_TICK_S: f64 = 0.05;

/// Margin on the iris model's linear peak-to-peak gain for the tangent of its tilt (2 %).
pub const IRIS_NONLINEAR_MARGIN: f64 = 1.02;

/// How long the iris model's impulse response is followed, seconds (it has decayed below
/// 1e-9 of its peak by then).
const IRIS_RESPONSE_S: f64 = 60.0;

/// The fastest ground speed, m/s, that a vehicle of `kind` can fly when its body x and y
/// setpoints are each clamped to `limits.max_vel_xy_mps` (and to the model's own SPEC.md
/// limit, which its defensive clamp applies).
pub fn top_ground_speed_mps(kind: ModelKind, limits: &Limits) -> f64 {
    let lim = limits
        .max_vel_xy_mps
        .abs()
        .min(Limits::default().max_vel_xy_mps);
    let v_diag = lim * std::f64::consts::SQRT_2;
    match kind {
        ModelKind::Basic => v_diag,
        ModelKind::Approximate => {
            approximate_overshoot(&ResponseTable::identified(), COMMAND_TICK_S) * v_diag
        }
        ModelKind::Iris => iris_peak_gain() * IRIS_NONLINEAR_MARGIN * v_diag,
    }
}

/// The approximate model's worst overshoot factor over the setpoint for steps of `dt_s`
/// (1 when every response coefficient lies in [0, 1]; infinite when one reaches 2).
pub fn approximate_overshoot(table: &ResponseTable, dt_s: f64) -> f64 {
    let steps = dt_s / crate::TABLE_STEP_S;
    let worst = table
        .linear
        .iter()
        .map(|row| {
            let t = row.tau;
            if (steps - 1.0).abs() < 1e-12 || !(0.0..=1.0).contains(&t) {
                t
            } else {
                1.0 - (1.0 - t).powf(steps)
            }
        })
        .fold(0.0_f64, f64::max);
    if worst <= 1.0 {
        1.0
    } else if worst < 2.0 {
        worst / (2.0 - worst)
    } else {
        f64::INFINITY
    }
}

/// The iris model's peak-to-peak gain from world setpoint to world velocity (default
/// parameters), for setpoints held over ticks of [`COMMAND_TICK_S`]: the largest, over the
/// phase within a tick, of the sum of |g| over every tick.
pub fn iris_peak_gain() -> f64 {
    let (response, per_tick) = iris_pulse_response();
    let mut worst = 0.0_f64;
    for phase in 0..per_tick {
        let sum: f64 = response
            .iter()
            .skip(phase)
            .step_by(per_tick)
            .map(|g| g.abs())
            .sum();
        worst = worst.max(sum);
    }
    worst
}

/// The iris model's velocity, per unit of setpoint, every substep after a setpoint held for
/// one tick from rest; and the substeps per tick.
fn iris_pulse_response() -> (Vec<f64>, usize) {
    let model = IrisModel::default();
    let h = model.params.substep_s.max(1e-6);
    let per_tick = ((COMMAND_TICK_S / h).round() as usize).max(1);
    let n = (IRIS_RESPONSE_S / h).round() as usize;
    let amplitude = 1e-4;
    let mut model = model;
    let mut state = VehicleState {
        pose: Pose2::new(0.0, 0.0, 0.0),
        vel: BodyVelocity::default(),
    };
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let sp = if k < per_tick { amplitude } else { 0.0 };
        model.step(&mut state, BodyVelocity::new(sp, 0.0, 0.0), h);
        out.push(state.vel.vx_mps / amplitude);
    }
    (out, per_tick)
}

/// The setpoint sequence, one value per tick, that drives the iris model's linear part to its
/// peak-to-peak gain at the end of `ticks` ticks (the sign of the pulse response read backwards).
pub fn iris_worst_setpoints(ticks: usize) -> Vec<f64> {
    let (response, per_tick) = iris_pulse_response();
    // The peak phase.
    let mut best = (0.0_f64, 0usize);
    for phase in 0..per_tick {
        let sum: f64 = response
            .iter()
            .skip(phase)
            .step_by(per_tick)
            .map(|g| g.abs())
            .sum();
        if sum > best.0 {
            best = (sum, phase);
        }
    }
    let taps: Vec<f64> = response
        .iter()
        .skip(best.1)
        .step_by(per_tick)
        .copied()
        .collect();
    (0..ticks)
        .map(|k| {
            let lag = ticks - 1 - k;
            taps.get(lag)
                .map_or(0.0, |g| if *g >= 0.0 { 1.0 } else { -1.0 })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::VehicleModel;

    #[test]
    fn basic_and_approximate_fly_at_most_v_diag() {
        let lim = Limits::default();
        let v_diag = 0.5 * std::f64::consts::SQRT_2;
        assert!((top_ground_speed_mps(ModelKind::Basic, &lim) - v_diag).abs() < 1e-12);
        assert!((top_ground_speed_mps(ModelKind::Approximate, &lim) - v_diag).abs() < 1e-12);
    }

    #[test]
    fn the_iris_model_overshoots_by_a_few_percent() {
        let g = iris_peak_gain();
        assert!(g > 1.0 && g < 1.5, "peak gain {g}");
    }

    /// Flies the real model (full amplitude, with its tangent and clamps) with the worst
    /// pattern of the linear part and with random bang-bang setpoints on both axes; no substep
    /// may exceed the top speed.
    #[test]
    fn the_iris_model_never_beats_its_top_speed() {
        let lim = Limits::default();
        let top = top_ground_speed_mps(ModelKind::Iris, &lim);
        let per_tick = (COMMAND_TICK_S / 0.001).round() as usize;
        let fly = |pattern: &dyn Fn(usize) -> (f64, f64, f64)| -> f64 {
            let mut model = VehicleModel::new(ModelKind::Iris);
            let mut state = VehicleState {
                pose: Pose2::new(0.0, 0.0, 0.0),
                vel: BodyVelocity::default(),
            };
            let mut peak = 0.0_f64;
            for k in 0..4000 {
                let (x, y, yaw) = pattern(k);
                let sp = BodyVelocity::new(x * 0.5, y * 0.5, yaw * 0.5);
                for _ in 0..per_tick {
                    model.step(&mut state, sp, 0.001);
                    peak = peak.max(state.vel.vx_mps.hypot(state.vel.vy_mps));
                }
            }
            peak
        };
        let worst = iris_worst_setpoints(4000);
        let peak = fly(&|k| (worst[k], worst[k], 0.0));
        assert!(peak <= top, "worst pattern: {peak} > {top}");
        assert!(
            peak > 0.97 * top,
            "the pattern reaches the bound: {peak} vs {top}"
        );
        // Random bang-bang on both axes and the yaw rate (a turning body turns the setpoint).
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let bits: Vec<u64> = (0..4000).map(|_| next()).collect();
        let sign = |b: u64, i: u32| if (b >> i) & 1 == 1 { 1.0 } else { -1.0 };
        let hold: Vec<u64> = (0..4000).map(|k| bits[k / 7 * 7]).collect();
        let peak = fly(&|k| (sign(hold[k], 0), sign(hold[k], 1), sign(hold[k], 2)));
        assert!(peak <= top, "random pattern: {peak} > {top}");
    }
}
