//! MAVLink's command protocol for one request at a time: COMMAND_LONG out, COMMAND_ACK in,
//! resent (with `confirmation` counting up) when no final answer comes within a timeout.

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavResult};

/// What a command asks of the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Request {
    /// Arm the motors (MAV_CMD_COMPONENT_ARM_DISARM, param1 = 1).
    Arm,
    /// Switch to PX4 OFFBOARD (MAV_CMD_DO_SET_MODE, main mode 6).
    Offboard,
    /// Switch to PX4 AUTO.LOITER, "Hold" (MAV_CMD_DO_SET_MODE, main mode 4, sub mode 3).
    Hold,
    /// PX4's own take-off (MAV_CMD_NAV_TAKEOFF, param7 the altitude above mean sea level).
    Takeoff,
}

impl core::fmt::Display for Request {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Arm => "arming (MAV_CMD_COMPONENT_ARM_DISARM)",
            Self::Offboard => "OFFBOARD (MAV_CMD_DO_SET_MODE)",
            Self::Hold => "Hold (MAV_CMD_DO_SET_MODE AUTO.LOITER)",
            Self::Takeoff => "the take-off (MAV_CMD_NAV_TAKEOFF)",
        })
    }
}

/// How a command ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Outcome {
    /// MAV_RESULT_ACCEPTED.
    Accepted,
    /// A final refusal, or TEMPORARILY_REJECTED on the last attempt: the MAV_RESULT code.
    Refused(u8),
    /// No answer to any attempt.
    NoAnswer,
}

/// The command in flight.
#[derive(Debug, Clone)]
pub(crate) struct Pending {
    pub(crate) request: Request,
    command: MavCmd,
    params: [f32; 7],
    last_sent_s: f64,
    sends: u32,
    /// None: resend for as long as it takes (hold).
    max_sends: Option<u32>,
    last_result: Option<u8>,
}

impl Pending {
    /// A command for `request` with MAVLink's parameters.
    pub(crate) fn new(request: Request, params: [f32; 7], max_sends: Option<u32>) -> Self {
        let command = match request {
            Request::Arm => MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            Request::Offboard | Request::Hold => MavCmd::MAV_CMD_DO_SET_MODE,
            Request::Takeoff => MavCmd::MAV_CMD_NAV_TAKEOFF,
        };
        Self {
            request,
            command,
            params,
            last_sent_s: f64::NEG_INFINITY,
            sends: 0,
            max_sends,
            last_result: None,
        }
    }

    /// The same command, first sent no sooner than one timeout after `time_s`.
    pub(crate) fn not_before(mut self, time_s: f64) -> Self {
        self.last_sent_s = time_s;
        self
    }

    /// The COMMAND_LONG to send now, if one is due at `time_s`; `Err` when the attempts are
    /// used up.
    pub(crate) fn due(
        &mut self,
        time_s: f64,
        timeout_s: f64,
        target: (u8, u8),
    ) -> Result<Option<COMMAND_LONG_DATA>, Outcome> {
        if time_s - self.last_sent_s < timeout_s {
            return Ok(None);
        }
        if self.max_sends.is_some_and(|m| self.sends >= m) {
            return Err(match self.last_result {
                Some(code) => Outcome::Refused(code),
                None => Outcome::NoAnswer,
            });
        }
        let confirmation = u8::try_from(self.sends).unwrap_or(u8::MAX);
        self.sends += 1;
        self.last_sent_s = time_s;
        let p = self.params;
        Ok(Some(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: self.command,
            target_system: target.0,
            target_component: target.1,
            confirmation,
        }))
    }

    /// A COMMAND_ACK for `command`: the final outcome, if this answer is final.
    pub(crate) fn on_ack(
        &mut self,
        time_s: f64,
        command: MavCmd,
        result: MavResult,
    ) -> Option<Outcome> {
        if command != self.command || self.sends == 0 {
            return None;
        }
        match result {
            MavResult::MAV_RESULT_ACCEPTED => Some(Outcome::Accepted),
            MavResult::MAV_RESULT_IN_PROGRESS => {
                // Still working on it: wait a full timeout more before resending.
                self.last_sent_s = time_s;
                None
            }
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED => {
                // Resent when its timeout expires (PX4 rejects OFFBOARD until setpoints flow).
                self.last_result = Some(result as u8);
                None
            }
            other => Some(Outcome::Refused(other as u8)),
        }
    }

    /// How many times it has been sent.
    pub(crate) fn sends(&self) -> u32 {
        self.sends
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn resends_with_counting_confirmation_then_gives_up() {
        let mut p = Pending::new(Request::Arm, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], Some(3));
        let first = p.due(0.0, 0.5, (1, 1)).unwrap().unwrap();
        assert_eq!(first.command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
        assert_eq!(
            (first.confirmation, first.param1, first.target_system),
            (0, 1.0, 1)
        );
        assert!(p.due(0.4, 0.5, (1, 1)).unwrap().is_none(), "not yet due");
        assert_eq!(p.due(0.5, 0.5, (1, 1)).unwrap().unwrap().confirmation, 1);
        assert_eq!(p.due(1.0, 0.5, (1, 1)).unwrap().unwrap().confirmation, 2);
        assert_eq!(p.due(1.5, 0.5, (1, 1)).unwrap_err(), Outcome::NoAnswer);
        assert_eq!(p.sends(), 3);
    }

    #[test]
    fn acks_end_it_or_keep_it_waiting() {
        let mut p = Pending::new(
            Request::Offboard,
            [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            Some(2),
        );
        assert_eq!(
            p.on_ack(
                0.0,
                MavCmd::MAV_CMD_DO_SET_MODE,
                MavResult::MAV_RESULT_ACCEPTED
            ),
            None,
            "an ack before the first send is someone else's"
        );
        p.due(0.0, 0.5, (1, 1)).unwrap();
        assert_eq!(
            p.on_ack(
                0.1,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                MavResult::MAV_RESULT_ACCEPTED
            ),
            None,
            "another command's ack"
        );
        assert_eq!(
            p.on_ack(
                0.1,
                MavCmd::MAV_CMD_DO_SET_MODE,
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED
            ),
            None
        );
        assert!(
            p.due(0.5, 0.5, (1, 1)).unwrap().is_some(),
            "resent after the timeout"
        );
        assert_eq!(
            p.on_ack(
                0.6,
                MavCmd::MAV_CMD_DO_SET_MODE,
                MavResult::MAV_RESULT_IN_PROGRESS
            ),
            None
        );
        assert!(
            p.due(1.0, 0.5, (1, 1)).unwrap().is_none(),
            "in progress extends the wait"
        );
        assert_eq!(
            p.due(1.2, 0.5, (1, 1)).unwrap_err(),
            Outcome::Refused(MavResult::MAV_RESULT_TEMPORARILY_REJECTED as u8),
            "the last answer is reported when the attempts run out"
        );
        let mut q = Pending::new(Request::Hold, [0.0; 7], None);
        q.due(0.0, 0.5, (1, 1)).unwrap();
        assert_eq!(
            q.on_ack(
                0.1,
                MavCmd::MAV_CMD_DO_SET_MODE,
                MavResult::MAV_RESULT_DENIED
            ),
            Some(Outcome::Refused(2))
        );
        for k in 1..100 {
            assert!(
                q.due(f64::from(k), 0.5, (1, 1)).unwrap().is_some(),
                "hold never gives up"
            );
        }
    }
}
