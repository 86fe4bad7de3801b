//! The simulator operator of Scoutflow: the Iris swarm backend.
//!
//! One process (or one in-process struct) holds every simulated vehicle of a world: their true
//! states, their vehicle models, pose noise, collision checks (walls, obstacles and, in a swarm,
//! each other) and the true coverage, which is marked from the true trajectory whatever the
//! vehicles believe. A collision ends that vehicle's trial: it stops where it touched.
//!
//! Time advances only when [`Simulator::step`] is called, so the same struct runs as fast as the
//! machine allows in lockstep, or paced to real time by a runner that waits.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_vehicle::{ModelKind, PoseNoise, VehicleModel, VehicleState};
use scoutflow_world::{Exploration, World};

/// Configuration of the simulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Vehicle model every vehicle flies with.
    pub model: ModelKind,
    /// Length of one simulator step, seconds (the map-manager period, 0.05 s by default).
    pub dt_s: f64,
    /// Pose noise of the pose estimates the vehicles receive.
    pub noise: PoseNoise,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            model: ModelKind::Iris,
            dt_s: 0.05,
            noise: PoseNoise::none(),
        }
    }
}

/// Whether a vehicle still flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VehicleStatus {
    /// Flying.
    Flying,
    /// Touched a wall, an obstacle or another vehicle at this time; stopped.
    Collided {
        /// Simulated time of the collision, seconds.
        time_s: f64,
    },
}

/// One simulated vehicle.
#[derive(Debug, Clone)]
pub struct SimVehicle {
    model: VehicleModel,
    state: VehicleState,
    status: VehicleStatus,
}

impl SimVehicle {
    /// True state.
    pub fn state(&self) -> &VehicleState {
        &self.state
    }

    /// Whether it flies.
    pub fn status(&self) -> VehicleStatus {
        self.status
    }
}

/// What a vehicle's sensors report: a pose estimate (noisy in noisy-pose runs) and the measured
/// body velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Simulated time, seconds.
    pub time_s: f64,
    /// Pose estimate in the world frame.
    pub pose_estimate: Pose2,
    /// Measured velocity in the body frame.
    pub vel: BodyVelocity,
}

/// The simulator operator: a plain state machine, no I/O.
#[derive(Debug, Clone)]
pub struct Simulator {
    world: Arc<World>,
    config: SimConfig,
    vehicles: Vec<SimVehicle>,
    truth: Exploration,
    time_s: f64,
    rng: ChaCha8Rng,
}

impl Simulator {
    /// A simulator with one vehicle at each start pose; `seed` fixes the pose noise.
    pub fn new(world: Arc<World>, config: SimConfig, starts: &[Pose2], seed: u64) -> Self {
        let mut truth = Exploration::new(&world);
        let vehicles = starts
            .iter()
            .map(|&pose| {
                truth.mark_seen(&world, pose.position());
                SimVehicle {
                    model: VehicleModel::new(config.model),
                    state: VehicleState {
                        pose,
                        vel: BodyVelocity::default(),
                    },
                    status: VehicleStatus::Flying,
                }
            })
            .collect();
        Self {
            world,
            config,
            vehicles,
            truth,
            time_s: 0.0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The vehicles, by index.
    pub fn vehicles(&self) -> &[SimVehicle] {
        &self.vehicles
    }

    /// True coverage, marked from the true trajectories.
    pub fn truth(&self) -> &Exploration {
        &self.truth
    }

    /// The world.
    pub fn world(&self) -> &Arc<World> {
        &self.world
    }

    /// The sensor reading of vehicle `i` now (draws fresh pose noise), or `None` if there is no
    /// such vehicle.
    pub fn measure(&mut self, i: usize) -> Option<Measurement> {
        let v = self.vehicles.get(i)?;
        let pose_estimate = self.config.noise.sample(&v.state.pose, &mut self.rng);
        Some(Measurement {
            time_s: self.time_s,
            pose_estimate,
            vel: v.state.vel,
        })
    }

    /// Advances every flying vehicle by one step under its command (missing commands hover);
    /// returns the indices of the vehicles that collided in this step.
    pub fn step(&mut self, commands: &[BodyVelocity]) -> Vec<usize> {
        let dt = self.config.dt_s;
        for (i, v) in self.vehicles.iter_mut().enumerate() {
            if v.status == VehicleStatus::Flying {
                let cmd = commands.get(i).copied().unwrap_or_default();
                v.model.step(&mut v.state, cmd, dt);
            }
        }
        self.time_s += dt;
        let positions: Vec<[f64; 2]> = self
            .vehicles
            .iter()
            .map(|v| v.state.pose.position())
            .collect();
        let mut collided = Vec::new();
        for (i, v) in self.vehicles.iter_mut().enumerate() {
            if v.status != VehicleStatus::Flying {
                continue;
            }
            let p = positions[i];
            let others: Vec<[f64; 2]> = positions
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, q)| *q)
                .collect();
            self.truth.mark_seen(&self.world, p);
            if self.world.collides(p, &others) {
                v.status = VehicleStatus::Collided {
                    time_s: self.time_s,
                };
                v.state.vel = BodyVelocity::default();
                collided.push(i);
            }
        }
        collided
    }
}
