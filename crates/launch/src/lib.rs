//! Scoutflow's launched dataflow: every operator of `dataflow.yaml` as its own process.
//!
//! - [`ports`]: a node's inputs and outputs over iceoryx2 (same vehicle) or Zenoh (elsewhere),
//!   as the graph decides.
//! - [`hosts`]: the thin `main` of each operator: it opens its ports, waits until its consumers
//!   are connected, then moves samples between the ports and the operator's plain state machine
//!   (the same structs the in-process runner and the learning environments use).
//! - [`operators`]: the simulator, map manager, planners and low-level control as step machines,
//!   and the scheduler that runs a process group's on one thread.
//! - [`live`]: `--foxglove HOST:PORT`, the live view over Foxglove's WebSocket protocol.
//! - [`sendlog`]: `launch --record`: each process logs what its outputs send, the launcher
//!   merges the logs into one MCAP.
//! - [`supervisor`]: `scoutflow launch`: validates the graph, runs the Zenoh router, starts every
//!   node as a process, shows their health, restarts them per their policy, shuts everything
//!   down on Ctrl-C or SIGTERM and removes the shared-memory files.
//! - [`ground`]: the ground-station process (`scoutflow ground-station --connect ...`).
//! - [`http_status`]: the ground station's JSON status endpoint and live page.
//! - [`ground_map`]: the ground station's merged copy of the swarm's map, recovered whole from
//!   the vehicles when it starts or comes back.
//! - [`swarm_link`]: one swarm vehicle's map deltas, claims and poses over Zenoh, checked on
//!   arrival, with liveliness.
//!
//! # Lockstep
//!
//! In lockstep mode the clock source (the simulator) starts tick k by publishing pose sample k
//! (its sequence number is the tick), and advances only when tick k has been answered by the
//! map manager (its status for tick k) and by low-level control (its command for tick k), which
//! in turn waited for the local planner's setpoint for tick k, which waited for the map
//! manager's observation for tick k. The global planner is asked within the map manager's tick,
//! as a request and reply over Zenoh. Every node thus computes what the in-process runner
//! computes, in the same order, and the trace is the same byte for byte (a test compares them).
//! In realtime mode the simulator steps on the wall clock with the latest command instead.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

pub mod fleet_hosts;
pub mod ground;
pub mod ground_map;
pub mod hosts;
pub mod http_status;
pub mod journal;
pub mod live;
pub mod mavlink_host;
pub mod operators;
pub mod policies;
pub mod ports;
pub mod sendlog;
pub mod supervisor;
pub mod swarm_hosts;
pub mod swarm_link;

/// Process exit code of a node whose mission ended without completing (time limit, collision,
/// stuck): the launcher exits with it too.
pub const EXIT_NOT_COMPLETED: i32 = 2;
/// Process exit code of a node (and of the launcher) stopped by SIGINT or SIGTERM.
pub const EXIT_INTERRUPTED: i32 = 130;
/// Exit code of a MAVLink vehicle node (and of its launch) whose autopilot was lost: no
/// heartbeat for `failsafe.link_timeout_s`, an autopilot reboot, a failed serial link.
pub const EXIT_AUTOPILOT_LOST: i32 = 3;
/// Exit code of a MAVLink vehicle node that would not or could not fly: a vehicle on the
/// ground without `takeoff: true`, in a mode not allowed to be taken over, a refused request,
/// not ready in time.
pub const EXIT_WOULD_NOT_FLY: i32 = 4;
/// Exit code of a MAVLink vehicle node whose vehicle was taken from the mission (a mode change
/// or a disarm by a pilot, a ground station or PX4's own failsafe).
pub const EXIT_PREEMPTED: i32 = 5;

/// How often a launched node looks for its launcher ([`Shutdown::stop_when_orphaned`]).
pub const ORPHAN_POLL: std::time::Duration = std::time::Duration::from_millis(50);

/// Points stdout and stderr at `/dev/null`, so that writing to them no longer fails (their
/// reader, the launcher, is gone) and nothing that prints can panic.
fn silence_stdio() -> std::io::Result<()> {
    let null = std::fs::OpenOptions::new().write(true).open("/dev/null")?;
    nix::unistd::dup2_stdout(&null)?;
    nix::unistd::dup2_stderr(&null)?;
    Ok(())
}

/// Set when the process was asked to stop (SIGINT or SIGTERM).
#[derive(Debug, Clone, Default)]
pub struct Shutdown(Arc<AtomicBool>);

impl Shutdown {
    /// A flag that SIGINT and SIGTERM raise.
    pub fn on_signals() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        Ok(Self(flag))
    }

    /// Also raises the flag when this process's launcher dies: a thread polls the parent
    /// process id every [`ORPHAN_POLL`] and requests a stop once it changes (the process was
    /// reparented). A launched node (`scoutflow node`, `scoutflow swarm-node`) calls it so a
    /// launcher killed with SIGKILL, which cannot stop its children, leaves none running.
    /// A process whose parent is already init (1) has no launcher to watch.
    ///
    /// The flag is raised first; then the process's stdout and stderr, pipes that the dead
    /// launcher read, are pointed at `/dev/null`, and only then is the launcher's death
    /// logged. (Logging first was the bug of issue 19: the write to the broken pipe failed,
    /// `tracing-subscriber` reported that with `eprintln!`, which panics on a broken pipe, and
    /// the watch thread died before it raised the flag, so nodes in flight kept running.)
    pub fn stop_when_orphaned(&self) -> std::io::Result<()> {
        let parent = std::os::unix::process::parent_id();
        if parent == 1 {
            return Ok(());
        }
        let flag = Arc::clone(&self.0);
        std::thread::Builder::new()
            .name("orphan-watch".into())
            .spawn(move || {
                loop {
                    if std::os::unix::process::parent_id() != parent {
                        flag.store(true, Ordering::SeqCst);
                        let silenced = silence_stdio();
                        tracing::warn!(
                            launcher = parent,
                            "the launcher is gone (killed?): stopping this node"
                        );
                        if let Err(e) = silenced {
                            tracing::debug!("stdout/stderr not redirected: {e}");
                        }
                        return;
                    }
                    std::thread::sleep(ORPHAN_POLL);
                }
            })?;
        Ok(())
    }

    /// Whether a stop was requested.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// Requests a stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
}
