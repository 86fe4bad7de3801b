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
    /// Lost its offboard link (no command for [`OFFBOARD_LOSS_S`]) and is landing: it holds
    /// its position, still in the flight plane, until `until_s`.
    Landing {
        /// When it is down, simulated seconds.
        until_s: f64,
    },
    /// Landed after an offboard loss: on the floor, out of the flight plane (no longer an
    /// obstacle to anyone, and not seen by the range sensors).
    Landed {
        /// When it touched down, simulated seconds.
        time_s: f64,
    },
}

/// How long a vehicle flies on without commands before its autopilot takes over (PX4's
/// `COM_OF_LOSS_T`, 1 s by default), seconds.
pub const OFFBOARD_LOSS_S: f64 = 1.0;

/// How long the autopilot's landing takes from the flight altitude, seconds (1.5 m at PX4's
/// default landing speed `MPC_LAND_SPEED` of 0.7 m/s, rounded up).
pub const LANDING_S: f64 = 2.5;

impl VehicleStatus {
    /// Whether the vehicle's body is in the flight plane (a hazard to others).
    pub fn airborne(&self) -> bool {
        !matches!(self, VehicleStatus::Landed { .. })
    }
}

/// A vehicle model's part of one tick: the command it steps under, and for a vehicle that was
/// already landing, when its landing ends.
#[derive(Debug, Clone, Copy)]
struct Move {
    vehicle: usize,
    command: BodyVelocity,
    landing: Option<f64>,
}

/// One simulated vehicle.
#[derive(Debug, Clone)]
pub struct SimVehicle {
    model: VehicleModel,
    state: VehicleState,
    status: VehicleStatus,
    /// Consecutive steps without a command.
    silent_steps: u64,
    /// Whether a command ever reached it (the offboard-loss failsafe arms on the first one, as
    /// PX4's does when offboard mode is entered).
    commanded: bool,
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
                    silent_steps: 0,
                    commanded: false,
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
        let cmds: Vec<Option<BodyVelocity>> = (0..self.vehicles.len())
            .map(|i| Some(commands.get(i).copied().unwrap_or_default()))
            .collect();
        self.step_with(&cmds)
    }

    /// [`Simulator::step`] where `None` means no command reached vehicle i this step (its
    /// companion computer is gone). Such a vehicle hovers; after [`OFFBOARD_LOSS_S`] without a
    /// command (counted from its first command: before that it waits on the ground's word, as an
    /// autopilot not yet in offboard mode does) its autopilot lands it ([`VehicleStatus::Landing`], then
    /// [`VehicleStatus::Landed`] after [`LANDING_S`]), as PX4's offboard-loss failsafe does.
    pub fn step_with(&mut self, commands: &[Option<BodyVelocity>]) -> Vec<usize> {
        let moves = self.begin_tick(commands);
        let dt = self.config.dt_s;
        for m in &moves {
            let v = &mut self.vehicles[m.vehicle];
            v.model.step(&mut v.state, m.command, dt);
        }
        self.end_tick(&moves)
    }

    /// [`Simulator::step_with`] of several simulators at once, one command list each: the same
    /// bits as stepping each in turn, but their vehicle models step together
    /// ([`VehicleModel::step_many`]: the iris models' substeps interleave, 0.6 of the time).
    /// Simulators of different ticks (`dt_s`) are stepped in turn.
    pub fn step_many(
        sims: &mut [&mut Simulator],
        commands: &[&[Option<BodyVelocity>]],
    ) -> Vec<Vec<usize>> {
        let dt = sims.first().map_or(0.0, |s| s.config.dt_s);
        if sims.iter().any(|s| s.config.dt_s.to_bits() != dt.to_bits()) {
            return sims
                .iter_mut()
                .zip(commands)
                .map(|(s, c)| s.step_with(c))
                .collect();
        }
        let moves: Vec<Vec<Move>> = sims
            .iter_mut()
            .zip(commands.iter().chain(std::iter::repeat(&(&[] as &[_]))))
            .map(|(s, c)| s.begin_tick(c))
            .collect();
        let mut batch = Vec::new();
        for (sim, moves) in sims.iter_mut().zip(&moves) {
            let mut next = moves.iter().peekable();
            for (i, v) in sim.vehicles.iter_mut().enumerate() {
                if let Some(m) = next.next_if(|m| m.vehicle == i) {
                    batch.push((&mut v.model, &mut v.state, m.command));
                }
            }
        }
        VehicleModel::step_many(&mut batch, dt);
        sims.iter_mut()
            .zip(&moves)
            .map(|(s, m)| s.end_tick(m))
            .collect()
    }

    /// The first part of a tick: the offboard-loss failsafe's transitions, and which vehicle
    /// models step under which command (in vehicle order).
    fn begin_tick(&mut self, commands: &[Option<BodyVelocity>]) -> Vec<Move> {
        let dt = self.config.dt_s;
        let now_s = (self.ticks + 1) as f64 * dt;
        let mut moves = Vec::with_capacity(self.vehicles.len());
        for (i, v) in self.vehicles.iter_mut().enumerate() {
            let cmd = commands.get(i).copied().flatten();
            v.commanded |= cmd.is_some();
            v.silent_steps = if cmd.is_some() || !v.commanded {
                0
            } else {
                v.silent_steps + 1
            };
            match v.status {
                VehicleStatus::Flying => {
                    if v.silent_steps as f64 * dt >= OFFBOARD_LOSS_S - 1e-9 {
                        v.status = VehicleStatus::Landing {
                            until_s: now_s + LANDING_S,
                        };
                    }
                    moves.push(Move {
                        vehicle: i,
                        command: cmd.unwrap_or_default(),
                        landing: None,
                    });
                }
                VehicleStatus::Landing { until_s } => moves.push(Move {
                    vehicle: i,
                    command: BodyVelocity::default(),
                    landing: Some(until_s),
                }),
                VehicleStatus::Collided { .. } | VehicleStatus::Landed { .. } => {}
            }
        }
        moves
    }

    /// The rest of a tick, once the models have stepped: landings that end, the clock, true
    /// coverage and collisions; returns the vehicles that collided.
    fn end_tick(&mut self, moves: &[Move]) -> Vec<usize> {
        let now_s = (self.ticks + 1) as f64 * self.config.dt_s;
        for m in moves {
            let v = &mut self.vehicles[m.vehicle];
            if let Some(until_s) = m.landing
                && now_s >= until_s - 1e-9
            {
                v.status = VehicleStatus::Landed { time_s: now_s };
                v.state.vel = BodyVelocity::default();
            }
        }
        self.ticks += 1;
        let positions: Vec<Option<[f64; 2]>> = self
            .vehicles
            .iter()
            .map(|v| v.status.airborne().then(|| v.state.pose.position()))
            .collect();
        let mut collided = Vec::new();
        for (i, v) in self.vehicles.iter_mut().enumerate() {
            if !matches!(
                v.status,
                VehicleStatus::Flying | VehicleStatus::Landing { .. }
            ) {
                continue;
            }
            let p = v.state.pose.position();
            let others: Vec<[f64; 2]> = positions
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .filter_map(|(_, q)| *q)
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
    fn a_vehicle_without_commands_lands_and_leaves_the_flight_plane() {
        let world = room_world();
        let cfg = SimConfig {
            model: ModelKind::Basic,
            ..SimConfig::default()
        };
        let starts = [Pose2::new(3.0, 5.0, 0.0), Pose2::new(5.0, 5.0, 0.0)];
        let mut sim = Simulator::new(world, cfg, &starts, 1);
        let go = BodyVelocity::new(0.5, 0.0, 0.0);
        // Before its first command a vehicle waits (no failsafe yet).
        for _ in 0..100 {
            sim.step_with(&[Some(BodyVelocity::default()), None]);
        }
        assert_eq!(sim.vehicles()[1].status(), VehicleStatus::Flying);
        sim.step_with(&[Some(BodyVelocity::default()), Some(BodyVelocity::default())]);
        // Then vehicle 1 gets nothing: it holds for OFFBOARD_LOSS_S, lands for LANDING_S.
        let t0 = sim.time_s();
        let mut landed_at = None;
        for _ in 0..200 {
            sim.step_with(&[Some(BodyVelocity::default()), None]);
            if let VehicleStatus::Landed { time_s } = sim.vehicles()[1].status() {
                landed_at = Some(time_s);
                break;
            }
        }
        let t = landed_at.expect("it lands") - t0;
        assert!(
            (t - (OFFBOARD_LOSS_S + LANDING_S)).abs() <= 0.051,
            "landed {t} s after its last command"
        );
        assert_eq!(
            sim.vehicles()[1].state().pose.x_m,
            5.0,
            "it held its position"
        );
        // Vehicle 0 now flies over the landed one without a collision.
        for _ in 0..120 {
            assert!(sim.step_with(&[Some(go), None]).is_empty());
        }
        assert!(
            sim.vehicles()[0].state().pose.x_m > 5.5,
            "it flew through where the other landed"
        );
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

    #[test]
    fn stepping_simulators_together_gives_the_bits_of_stepping_them_in_turn() {
        // Three iris simulators, two vehicles each: one flies into a wall, one loses its
        // commands (offboard loss, landing, landed), one is a basic model among them.
        let world = room_world();
        let make = |model| {
            let cfg = SimConfig {
                model,
                ..SimConfig::default()
            };
            let starts = [Pose2::new(5.0, 5.0, 0.0), Pose2::new(2.0, 2.0, 1.0)];
            vec![
                Simulator::new(world.clone(), cfg, &starts, 7),
                Simulator::new(world.clone(), SimConfig { ..cfg }, &starts, 8),
                Simulator::new(
                    world.clone(),
                    SimConfig {
                        model: ModelKind::Basic,
                        ..cfg
                    },
                    &starts,
                    9,
                ),
            ]
        };
        let (mut a, mut b) = (make(ModelKind::Iris), make(ModelKind::Iris));
        for tick in 0..400u32 {
            let t = f64::from(tick) * 0.05;
            let cmds: Vec<Vec<Option<BodyVelocity>>> = (0..3)
                .map(|k| {
                    let go = BodyVelocity::new(0.5, 0.1 * t.sin(), 0.2 * (0.3 * t).cos());
                    let silent = k == 1 && tick > 100;
                    vec![
                        Some(go),
                        (!silent).then_some(BodyVelocity::new(0.2, 0.2, 0.0)),
                    ]
                })
                .collect();
            let one: Vec<Vec<usize>> = a
                .iter_mut()
                .zip(&cmds)
                .map(|(s, c)| s.step_with(c))
                .collect();
            let mut refs: Vec<&mut Simulator> = b.iter_mut().collect();
            let slices: Vec<&[Option<BodyVelocity>]> = cmds.iter().map(|c| c.as_slice()).collect();
            let many = Simulator::step_many(&mut refs, &slices);
            assert_eq!(one, many, "tick {tick}");
        }
        for (sa, sb) in a.iter_mut().zip(b.iter_mut()) {
            for (va, vb) in sa.vehicles().iter().zip(sb.vehicles()) {
                assert_eq!(format!("{:?}", va), format!("{:?}", vb));
            }
            assert_eq!(sa.measure(1), sb.measure(1));
        }
        assert!(matches!(
            a[1].vehicles()[1].status(),
            VehicleStatus::Landed { .. }
        ));
        assert!(
            a.iter()
                .any(|s| matches!(s.vehicles()[0].status(), VehicleStatus::Collided { .. }))
        );
    }
}
