//! The map-manager operator of Scoutflow's dataflow.
