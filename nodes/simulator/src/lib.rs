//! The simulator operator of Scoutflow's dataflow.
