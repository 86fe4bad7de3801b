//! Identification of a response table from the `iris` model's step responses, by the paper's
//! procedure (section 4.2.1), and the step-response comparisons behind `scoutflow identify`.
//!
//! 1. Step responses of the `iris` model, sampled every 0.1 s for 4 s, each starting in steady
//!    flight at the initial velocity ([`crate::IrisModel::trim`]): [`STEP_CASES`] on body x (linear) and
//!    on the yaw rate (angular).
//! 2. Per sample t of the rise (before the response first reaches the setpoint), the remaining
//!    difference `delta_t = |v_des - v_t|` and the response coefficient
//!    `tau_t = (v_{t+1} - v_t) / (v_des - v_t)`.
//! 3. Samples are grouped between consecutive breakpoints ([`LINEAR_BREAKPOINTS`],
//!    [`ANGULAR_BREAKPOINTS`], the paper's deltas); each group's mean tau becomes the row of one
//!    of its two breakpoints (see [`BIN_RULE`]), clamped to [0, 1] and rounded to 6 decimals.
//!    A breakpoint with no samples copies the nearest row below it that has some (above it where
//!    none below has).

use scoutflow_msg::BodyVelocity;

use crate::{
    IrisParams, Limits, ModelKind, ResponseTable, TableRow, VehicleError, VehicleModel,
    VehicleState,
};

/// The paper's linear breakpoints, m/s, largest first.
pub const LINEAR_BREAKPOINTS: [f64; 14] = [
    1.0, 0.7, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3, 0.25, 0.2, 0.15, 0.1, 0.05,
];
/// The paper's angular breakpoints, rad/s, largest first.
pub const ANGULAR_BREAKPOINTS: [f64; 7] = [1.0, 0.4, 0.3, 0.2, 0.15, 0.1, 0.05];
/// Step cases (initial, final setpoint): m/s on body x for the linear table, rad/s on the yaw
/// rate for the angular table.
pub const STEP_CASES: [(f64, f64); 4] = [(0.0, 0.25), (0.0, 0.5), (0.5, 0.0), (-0.5, 0.5)];
/// Sample interval of the step responses, seconds (the local-planner step).
pub const SAMPLE_DT_S: f64 = 0.1;
/// Length of each step response, seconds.
pub const RESPONSE_DURATION_S: f64 = 4.0;
/// Differences smaller than this (m/s or rad/s) are not used: tau would be ill-conditioned.
pub const MIN_DIFF: f64 = 1e-4;

/// Which breakpoint a group of samples between two breakpoints is assigned to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinRule {
    /// The paper's words: the larger of the two breakpoints.
    Larger,
    /// The smaller one: the row the lookup (largest delta <= difference) picks for them.
    Smaller,
}

/// The rule the shipped table uses.
pub const BIN_RULE: BinRule = BinRule::Smaller;

/// Which velocity a step response excites.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Body x velocity, m/s (the linear table).
    Linear,
    /// Yaw rate, rad/s (the angular table).
    Angular,
}

impl Axis {
    fn velocity(self, value: f64) -> BodyVelocity {
        match self {
            Axis::Linear => BodyVelocity::new(value, 0.0, 0.0),
            Axis::Angular => BodyVelocity::new(0.0, 0.0, value),
        }
    }

    fn read(self, v: BodyVelocity) -> f64 {
        match self {
            Axis::Linear => v.vx_mps,
            Axis::Angular => v.yaw_rate_radps,
        }
    }

    /// `linear` or `angular`.
    pub fn name(self) -> &'static str {
        match self {
            Axis::Linear => "linear",
            Axis::Angular => "angular",
        }
    }
}

/// The step response `[t_s, v]` of a copy of `model` (reset first), starting in steady motion at
/// `from` with the setpoint switched to `to` at t = 0, stepped every `dt_s` for `duration_s`.
pub fn step_response(
    model: &VehicleModel,
    axis: Axis,
    from: f64,
    to: f64,
    duration_s: f64,
    dt_s: f64,
) -> Vec<[f64; 2]> {
    let mut model = model.clone();
    model.reset();
    let mut state = VehicleState {
        vel: axis.velocity(from),
        ..VehicleState::default()
    };
    if let VehicleModel::Iris(iris) = &mut model {
        iris.trim(&state);
    }
    let steps = if dt_s > 0.0 {
        (duration_s / dt_s).round().max(0.0) as usize
    } else {
        0
    };
    let mut out = Vec::with_capacity(steps + 1);
    out.push([0.0, axis.read(state.vel)]);
    for k in 1..=steps {
        model.step(&mut state, axis.velocity(to), dt_s);
        out.push([k as f64 * dt_s, axis.read(state.vel)]);
    }
    out
}

/// One identification sample: the remaining difference and the response coefficient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// |v_des - v_t|.
    pub delta: f64,
    /// (v_{t+1} - v_t) / (v_des - v_t).
    pub tau: f64,
}

/// The samples of one step response toward `to`: every step of the rise, up to the first sample
/// at or past the setpoint (the overshoot and settling after it are left out).
pub fn response_samples(response: &[[f64; 2]], to: f64) -> Vec<Sample> {
    let Some(first) = response.first() else {
        return Vec::new();
    };
    let direction = (to - first[1]).signum();
    let mut samples = Vec::new();
    for pair in response.windows(2) {
        let (v, v_next) = (pair[0][1], pair[1][1]);
        let diff = to - v;
        if diff * direction <= MIN_DIFF {
            break;
        }
        samples.push(Sample {
            delta: diff.abs(),
            tau: (v_next - v) / diff,
        });
    }
    samples
}

/// Table rows from samples: group between consecutive `breakpoints` (largest first), average,
/// assign by `rule`, fill breakpoints without samples from their neighbours.
pub fn table_rows(
    table: &'static str,
    breakpoints: &[f64],
    samples: &[Sample],
    rule: BinRule,
) -> Result<Vec<TableRow>, VehicleError> {
    let n = breakpoints.len();
    let mut sums = vec![(0.0f64, 0usize); n];
    for s in samples {
        // Index of the largest breakpoint <= delta (None: below the smallest).
        let at_or_below = breakpoints.iter().position(|&b| b <= s.delta);
        let row = match (rule, at_or_below) {
            (BinRule::Smaller, Some(i)) => i,
            (BinRule::Smaller, None) => n - 1,
            // Between breakpoint i and the larger i - 1: the larger. At or above the largest: it.
            (BinRule::Larger, Some(i)) => i.saturating_sub(1),
            (BinRule::Larger, None) => n - 1,
        };
        if let Some(slot) = sums.get_mut(row) {
            slot.0 += s.tau;
            slot.1 += 1;
        }
    }
    let means: Vec<Option<f64>> = sums
        .iter()
        .map(|&(sum, count)| (count > 0).then(|| sum / count as f64))
        .collect();
    let mut rows = Vec::with_capacity(n);
    for (i, &delta) in breakpoints.iter().enumerate() {
        let below = means[i..].iter().flatten().next();
        let above = means[..i].iter().rev().flatten().next();
        let mean = below
            .or(above)
            .copied()
            .ok_or(VehicleError::NoSamples(table))?;
        let tau = (mean.clamp(0.0, 1.0) * 1e6).round() / 1e6;
        rows.push(TableRow { delta, tau });
    }
    Ok(rows)
}

/// The time a response first reaches 90 % of the step `from -> to`, seconds (infinite if never),
/// and its overshoot: the peak beyond `to` in percent of the step (negative if it never gets
/// there).
pub fn rise_and_overshoot(response: &[[f64; 2]], from: f64, to: f64) -> (f64, f64) {
    let frac = |v: f64| (v - from) / (to - from);
    let t90 = response
        .iter()
        .find(|p| frac(p[1]) >= 0.9)
        .map_or(f64::INFINITY, |p| p[0]);
    let peak = response
        .iter()
        .map(|p| frac(p[1]))
        .fold(f64::NEG_INFINITY, f64::max);
    (t90, (peak - 1.0) * 100.0)
}

/// Root-mean-square difference of the values of two series (paired by index, shorter length).
pub fn rms_error(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    let sum: f64 = a.iter().zip(b).map(|(p, q)| (p[1] - q[1]).powi(2)).sum();
    (sum / n as f64).sqrt()
}

/// How well a table model follows the iris model on one step case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaseFit {
    /// Axis of the step.
    pub axis: Axis,
    /// Initial velocity.
    pub from: f64,
    /// Final setpoint.
    pub to: f64,
    /// RMS difference, identified table vs iris, over the 0.1 s samples.
    pub rms_identified: f64,
    /// RMS difference, the paper's table vs iris.
    pub rms_paper: f64,
}

/// The result of an identification.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// The identified table.
    pub table: ResponseTable,
    /// Samples used for the linear table.
    pub linear_samples: usize,
    /// Samples used for the angular table.
    pub angular_samples: usize,
    /// Fit per step case and axis.
    pub fits: Vec<CaseFit>,
    /// The `source` line of the table file: how the table was made.
    pub source: String,
}

impl Identification {
    /// The table file text, as shipped in `data/response-tables/identified.json`.
    pub fn to_json(&self) -> String {
        self.table.to_json(&self.source)
    }
}

fn source(rule: BinRule) -> String {
    let assigned = match rule {
        BinRule::Larger => "the larger breakpoint (the paper's words)",
        BinRule::Smaller => "the smaller breakpoint (the row the lookup uses for them)",
    };
    format!(
        "Identified by `scoutflow identify` from the iris model's step responses \
         (IrisParams::default(), limits 0.5 m/s and 0.5 rad/s; steps 0->0.25, 0->0.5, 0.5->0, \
         -0.5->0.5, sampled every 0.1 s for 4 s): tau = (v[t+1] - v[t]) / (v_des - v[t]) over \
         the rise, averaged between the paper's delta breakpoints and assigned to {assigned}. \
         Read as v_new = v + tau * (v_des - v) per 0.1 s step. See docs/vehicle-models.md."
    )
}

/// [`identify_with`] with the shipped rule, [`BIN_RULE`].
pub fn identify(params: &IrisParams) -> Result<Identification, VehicleError> {
    identify_with(params, BIN_RULE)
}

/// Runs the step responses of an iris model with `params` (SPEC.md limits), identifies the table
/// with `rule` and measures the fit of it and of the paper's table.
pub fn identify_with(params: &IrisParams, rule: BinRule) -> Result<Identification, VehicleError> {
    let iris = VehicleModel::iris(*params, Limits::default());
    let mut tables = Vec::new();
    let mut counts = Vec::new();
    for (axis, breakpoints) in [
        (Axis::Linear, &LINEAR_BREAKPOINTS[..]),
        (Axis::Angular, &ANGULAR_BREAKPOINTS[..]),
    ] {
        let samples: Vec<Sample> = STEP_CASES
            .iter()
            .flat_map(|&(from, to)| {
                let r = step_response(&iris, axis, from, to, RESPONSE_DURATION_S, SAMPLE_DT_S);
                response_samples(&r, to)
            })
            .collect();
        counts.push(samples.len());
        tables.push(table_rows(axis.name(), breakpoints, &samples, rule)?);
    }
    let angular = tables.pop().unwrap_or_default();
    let linear = tables.pop().unwrap_or_default();
    let table = ResponseTable { linear, angular };
    table.validate()?;
    let identified = VehicleModel::approximate(table.clone(), Limits::default());
    let paper = VehicleModel::approximate(ResponseTable::paper(), Limits::default());
    let mut fits = Vec::new();
    for axis in [Axis::Linear, Axis::Angular] {
        for &(from, to) in &STEP_CASES {
            let run = |m: &VehicleModel| {
                step_response(m, axis, from, to, RESPONSE_DURATION_S, SAMPLE_DT_S)
            };
            let truth = run(&iris);
            fits.push(CaseFit {
                axis,
                from,
                to,
                rms_identified: rms_error(&run(&identified), &truth),
                rms_paper: rms_error(&run(&paper), &truth),
            });
        }
    }
    Ok(Identification {
        table,
        linear_samples: counts.first().copied().unwrap_or(0),
        angular_samples: counts.get(1).copied().unwrap_or(0),
        fits,
        source: source(rule),
    })
}

/// The named step responses of a step `from -> to` on `axis` for the plots: `basic`,
/// `approximate (identified)`, `approximate (paper)` (each at 0.1 s), `iris` (at 0.01 s).
pub fn comparison(axis: Axis, from: f64, to: f64, duration_s: f64) -> Vec<(String, Vec<[f64; 2]>)> {
    let models = [
        (
            "basic".to_string(),
            VehicleModel::new(ModelKind::Basic),
            SAMPLE_DT_S,
        ),
        (
            "approximate (identified table)".to_string(),
            VehicleModel::approximate(ResponseTable::identified(), Limits::default()),
            SAMPLE_DT_S,
        ),
        (
            "approximate (paper's table)".to_string(),
            VehicleModel::approximate(ResponseTable::paper(), Limits::default()),
            SAMPLE_DT_S,
        ),
        ("iris".to_string(), VehicleModel::new(ModelKind::Iris), 0.01),
    ];
    models
        .into_iter()
        .map(|(name, model, dt_s)| {
            (
                name,
                step_response(&model, axis, from, to, duration_s, dt_s),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests;
