//! The low-level-control operator of Scoutflow's dataflow.
