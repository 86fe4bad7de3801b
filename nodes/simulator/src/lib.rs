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
    ticks: u64,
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
            ticks: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Simulated time, seconds: steps taken times the step length (no summed rounding).
    pub fn time_s(&self) -> f64 {
        self.ticks as f64 * self.config.dt_s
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
            time_s: self.time_s(),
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
        self.ticks += 1;
        let now_s = self.time_s();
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
                v.status = VehicleStatus::Collided { time_s: now_s };
                v.state.vel = BodyVelocity::default();
                collided.push(i);
            }
        }
        collided
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoutflow_map::parse_map;
    use scoutflow_world::WorldConfig;

    fn room_world() -> Arc<World> {
        let map = parse_map(
            "name: box\nrooms:\n  - {id: r, min: [0, 0], max: [10, 10]}\nstarts:\n  - {position: [5, 5]}\n",
            "test",
        )
        .unwrap();
        Arc::new(World::new(map, WorldConfig::default()))
    }

    #[test]
    fn flying_into_a_wall_is_a_collision_and_stops_the_vehicle() {
        let world = room_world();
        let cfg = SimConfig {
            model: ModelKind::Basic,
            ..SimConfig::default()
        };
        let mut sim = Simulator::new(world, cfg, &[Pose2::new(5.0, 5.0, 0.0)], 1);
        let forward = BodyVelocity::new(0.5, 0.0, 0.0);
        let mut hit = None;
        for _ in 0..400 {
            if !sim.step(&[forward]).is_empty() {
                hit = Some(sim.time_s());
                break;
            }
        }
        // The wall's face is at x = 9.95; the disc (0.3 m) touches it at x = 9.65, 4.65 m away:
        // 9.3 s at 0.5 m/s (the basic model reaches the setpoint in its first step).
        let t = hit.expect("the vehicle hits the wall");
        assert!((t - 9.3).abs() <= 0.051, "collision at {t} s");
        let v = &sim.vehicles()[0];
        assert!(matches!(v.status(), VehicleStatus::Collided { .. }));
        let x = v.state().pose.x_m;
        sim.step(&[forward]);
        assert_eq!(
            sim.vehicles()[0].state().pose.x_m,
            x,
            "a collided vehicle stays put"
        );
    }

    #[test]
    fn two_vehicles_that_meet_both_collide() {
        let world = room_world();
        let cfg = SimConfig {
            model: ModelKind::Basic,
            ..SimConfig::default()
        };
        let starts = [
            Pose2::new(3.0, 5.0, 0.0),
            Pose2::new(7.0, 5.0, std::f64::consts::PI),
        ];
        let mut sim = Simulator::new(world, cfg, &starts, 1);
        let forward = BodyVelocity::new(0.5, 0.0, 0.0);
        let mut collided = Vec::new();
        for _ in 0..100 {
            collided = sim.step(&[forward, forward]);
            if !collided.is_empty() {
                break;
            }
        }
        assert_eq!(collided, vec![0, 1]);
        // Discs of 0.3 m touch when the centres are 0.6 m apart: each flew 1.7 m.
        assert!((sim.time_s() - 3.4).abs() <= 0.051, "{}", sim.time_s());
    }

    #[test]
    fn clean_measurements_are_the_truth_and_noisy_ones_are_seeded() {
        let world = room_world();
        let start = [Pose2::new(5.0, 5.0, 0.3)];
        let mut clean = Simulator::new(world.clone(), SimConfig::default(), &start, 1);
        assert_eq!(clean.measure(0).unwrap().pose_estimate, start[0]);
        assert!(clean.measure(1).is_none());
        let noisy = SimConfig {
            noise: PoseNoise::default(),
            ..SimConfig::default()
        };
        let mut a = Simulator::new(world.clone(), noisy, &start, 9);
        let mut b = Simulator::new(world, noisy, &start, 9);
        let (ma, mb) = (a.measure(0).unwrap(), b.measure(0).unwrap());
        assert_eq!(ma, mb);
        assert_ne!(ma.pose_estimate, start[0]);
    }
}
