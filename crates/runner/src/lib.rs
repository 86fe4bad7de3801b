//! Scoutflow's in-process lockstep runner.
