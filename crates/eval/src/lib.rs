//! Scoutflow's evaluation cases: the paper's section 5 on a stricter protocol (SPEC.md).
//!
//! Every trial is seeded; its start pose is drawn from its seed (uniform in the start room, at
//! least 1 m from every hazard, any heading), and every contender flies the same seeds, so rows are
//! paired comparisons. Coverage is true coverage (from the true trajectory), on the `iris` model
//! unless told otherwise. The paper's figures come from `data/paper/walker2019.json`, labelled as
//! reference data.

mod case1;
mod case2;
mod case3;
mod common;
pub mod doors;
mod generalise;
mod global;
mod paper;
mod pictures;
mod rooms;
pub mod stats;
mod swarm;

pub use case1::{Case1Options, Case1Report, Case1Row, eval_case1, lanes_contender, trial_config};
pub use case2::{Case2Options, Case2Report, Case2Row, eval_case2};
pub use case3::{
    CASE3_RATIO_GOAL, CASE3_SEED, CASE3_WORLDS, Case3Options, Case3Report, Case3Row, MissionTrace,
    breakdown, case3_pictures, eval_case3, scripted_contender,
};
pub use common::{Contender, EvalError, PlannerFactory, Trial, draw_start};
pub use generalise::{
    BUILDING_KINDS, BUILDING_SEED_OFFSET, GenMission, GenRow, GenWorld, GeneraliseOptions,
    GeneraliseReport, eval_generalise, held_out_worlds,
};
pub use global::{
    FOUR_ROOM_GRAPH_NAMES, GLOBAL_MAPS, GlobalDecider, GlobalEvalError, GlobalOptions,
    GlobalReport, GlobalRow, GlobalScore, GlobalWorld, OPTIMAL_TOLERANCE, PolicyDecider,
    SolverDecider, StateOptions, WorstState, eval_global, q_from_values, score_decider,
    score_solver, score_worlds, scored_states, tour_values, training_config,
};
pub use paper::{PaperCase1, PaperCase2, PaperCase3, PaperReference};
pub use pictures::{coverage_chart, trajectory_picture};
pub use rooms::{GenRoom, RoomsOptions, RoomsReport, RoomsRow, eval_rooms, generated_rooms};
pub use swarm::{
    KILL_AT_FRACTION, KILLED_VEHICLE, SWARM_WORLDS, SwarmOptions, SwarmReport, SwarmRow,
    eval_swarm, swarm_picture,
};
