//! The local-planner operator of Scoutflow's dataflow.
