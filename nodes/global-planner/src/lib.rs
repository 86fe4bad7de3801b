//! The global-planner operator of Scoutflow's dataflow.
