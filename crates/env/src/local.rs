//! The loop both local envs share: the runner's ticks with the simulator and the map manager.

use std::sync::Arc;

use scoutflow_local_planner::apply_action;
use scoutflow_map_manager::{MapManager, MapManagerConfig, MapManagerOutput};
use scoutflow_msg::{BodyVelocity, LocalAction, Pose2};
use scoutflow_simulator::{Measurement, SimConfig, Simulator};
use scoutflow_world::World;

use crate::{EnvError, LocalOptions};

/// Simulator and map-manager ticks per env step (0.05 s each: the local planner's 0.1 s).
pub(crate) const TICKS_PER_STEP: usize = 2;
/// The clock tick, seconds (the map manager's 20 Hz).
pub(crate) const TICK_S: f64 = 0.05;

/// One vehicle's operators for one episode.
#[derive(Debug, Clone)]
pub(crate) struct LocalCore {
    pub world: Arc<World>,
    pub sim: Simulator,
    pub mm: MapManager,
    pub setpoint: BodyVelocity,
    pub opts: LocalOptions,
    /// The measurement of the latest tick.
    pub last: Measurement,
}

/// What the ticks of one step saw.
pub(crate) struct TickReport {
    /// The map-manager output of the last tick.
    pub out: MapManagerOutput,
    /// Whether the vehicle collided.
    pub collided: bool,
}

impl LocalCore {
    /// Operators for a vehicle at `start` in room `room`; `seed` fixes the pose noise. The map
    /// manager never declares a search complete (the env decides when the episode ends).
    pub fn new(
        world: Arc<World>,
        opts: LocalOptions,
        start: Pose2,
        room: usize,
        seed: u64,
    ) -> Result<Self, EnvError> {
        let sim_cfg = SimConfig {
            model: opts.model,
            dt_s: TICK_S,
            noise: opts.noise(),
        };
        let mut sim = Simulator::new(world.clone(), sim_cfg, &[start], seed);
        let mm_cfg = MapManagerConfig {
            search_threshold: f64::INFINITY,
            ..MapManagerConfig::default()
        };
        let mm = MapManager::new(world.clone(), mm_cfg, room);
        let last = sim
            .measure(0)
            .ok_or_else(|| EnvError::NoEpisode("the simulator has no vehicle".into()))?;
        Ok(Self {
            world,
            sim,
            mm,
            setpoint: BodyVelocity::default(),
            opts,
            last,
        })
    }

    /// The map manager's tick on the latest measurement.
    pub fn observe(&mut self) -> MapManagerOutput {
        self.mm
            .on_pose(&self.last.pose_estimate, &self.last.vel, &[])
    }

    /// One env step: the new setpoint, then two ticks of simulator and map manager, stopping
    /// early on a collision or when the map manager completes a macro action (an arrival). `on_tick` sees each tick's pose estimate (before the map manager).
    pub fn step(&mut self, action: &[f32; 3], mut on_tick: impl FnMut(&Pose2)) -> TickReport {
        self.begin_step(action);
        for tick in 0..TICKS_PER_STEP {
            let collided = !self.sim.step(&[self.setpoint]).is_empty();
            if let Some(report) = self.after_tick(collided, tick, &mut on_tick) {
                return report;
            }
        }
        self.unobserved()
    }

    /// [`LocalCore::step`] of several cores, one action each, with no `on_tick`: the same
    /// bits as stepping each in turn, but every tick's vehicle models step together
    /// ([`Simulator::step_many`]).
    pub fn step_many(cores: &mut [&mut LocalCore], actions: &[[f32; 3]]) -> Vec<TickReport> {
        for (core, a) in cores.iter_mut().zip(actions) {
            core.begin_step(a);
        }
        let mut reports: Vec<Option<TickReport>> = (0..cores.len()).map(|_| None).collect();
        for tick in 0..TICKS_PER_STEP {
            let (active, setpoints): (Vec<usize>, Vec<[Option<BodyVelocity>; 1]>) = cores
                .iter()
                .zip(&reports)
                .enumerate()
                .filter(|(_, (_, r))| r.is_none())
                .map(|(i, (c, _))| (i, [Some(c.setpoint)]))
                .unzip();
            if active.is_empty() {
                break;
            }
            let mut sims: Vec<&mut Simulator> = cores
                .iter_mut()
                .zip(&reports)
                .filter(|(_, r)| r.is_none())
                .map(|(c, _)| &mut c.sim)
                .collect();
            let commands: Vec<&[Option<BodyVelocity>]> =
                setpoints.iter().map(|c| c.as_slice()).collect();
            let collided = Simulator::step_many(&mut sims, &commands);
            for (i, hit) in active.into_iter().zip(collided) {
                reports[i] = cores[i].after_tick(!hit.is_empty(), tick, &mut |_| {});
            }
        }
        cores
            .iter_mut()
            .zip(reports)
            .map(|(c, r)| r.unwrap_or_else(|| c.unobserved()))
            .collect()
    }

    /// A step's start: the action applied to the setpoint.
    fn begin_step(&mut self, action: &[f32; 3]) {
        let a = LocalAction {
            dvx_mps: action[0],
            dvy_mps: action[1],
            dyaw_rate_radps: action[2],
        };
        self.setpoint = apply_action(&self.opts.limits, &self.setpoint, &a);
    }

    /// A tick's end, once the simulator stepped: the measurement, the map manager, and the
    /// step's report if the step ends here (a collision, a completed macro action, its last
    /// tick).
    fn after_tick(
        &mut self,
        collided: bool,
        tick: usize,
        on_tick: &mut impl FnMut(&Pose2),
    ) -> Option<TickReport> {
        if let Some(m) = self.sim.measure(0) {
            self.last = m;
        }
        on_tick(&self.last.pose_estimate);
        let (pose, vel) = (self.last.pose_estimate, self.last.vel);
        let (completed, newly_explored) = self.mm.advance(&pose, &vel);
        // Only the step's last tick is observed (the observation only reads: skipping it
        // on the others changes nothing but the time, 23 % of an iris step).
        (collided || completed.is_some() || tick + 1 == TICKS_PER_STEP).then(|| TickReport {
            out: MapManagerOutput {
                local: self.mm.local_observation(&pose, &vel, &[]),
                completed,
                newly_explored,
            },
            collided,
        })
    }

    /// The report of a step that ended without an observation (none: the last tick observes).
    fn unobserved(&mut self) -> TickReport {
        TickReport {
            out: self.observe(),
            collided: false,
        }
    }
}

/// Reads a 3-value action.
pub(crate) fn action3(action: &[f32]) -> Result<[f32; 3], EnvError> {
    match action {
        [a, b, c] => Ok([*a, *b, *c]),
        _ => Err(EnvError::BadAction(format!(
            "a local action has 3 values, got {}",
            action.len()
        ))),
    }
}
