//! PX4's flight modes as MAVLink carries them.
//!
//! PX4 puts its mode in HEARTBEAT `custom_mode` as a little-endian union: bytes 0-1 reserved,
//! byte 2 the main mode, byte 3 the sub mode (`px4_custom_mode.h`). The same two numbers go
//! into `MAV_CMD_DO_SET_MODE` as param2 and param3, with param1 =
//! `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`.

use core::fmt;

use mavlink::dialects::common::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};

/// PX4 main mode MANUAL.
pub const MAIN_MANUAL: u8 = 1;
/// PX4 main mode ALTCTL.
pub const MAIN_ALTCTL: u8 = 2;
/// PX4 main mode POSCTL.
pub const MAIN_POSCTL: u8 = 3;
/// PX4 main mode AUTO (its sub mode says which).
pub const MAIN_AUTO: u8 = 4;
/// PX4 main mode ACRO.
pub const MAIN_ACRO: u8 = 5;
/// PX4 main mode OFFBOARD.
pub const MAIN_OFFBOARD: u8 = 6;
/// PX4 main mode STABILIZED.
pub const MAIN_STABILIZED: u8 = 7;
/// PX4 AUTO sub mode LOITER (the "Hold" mode of QGroundControl).
pub const AUTO_LOITER: u8 = 3;
/// PX4 AUTO sub mode LAND.
pub const AUTO_LAND: u8 = 6;

/// A PX4 flight mode: main mode and sub mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Px4Mode {
    /// Main mode (`MAIN_*`).
    pub main: u8,
    /// Sub mode (`AUTO_*` under AUTO, else 0).
    pub sub: u8,
}

impl Px4Mode {
    /// OFFBOARD: the vehicle flies the setpoints of an external controller.
    pub const OFFBOARD: Self = Self {
        main: MAIN_OFFBOARD,
        sub: 0,
    };
    /// AUTO.LOITER ("Hold"): the vehicle holds its position.
    pub const HOLD: Self = Self {
        main: MAIN_AUTO,
        sub: AUTO_LOITER,
    };

    /// The mode in a HEARTBEAT's `custom_mode`.
    pub const fn from_custom_mode(custom_mode: u32) -> Self {
        let b = custom_mode.to_le_bytes();
        Self {
            main: b[2],
            sub: b[3],
        }
    }

    /// The HEARTBEAT `custom_mode` of this mode.
    pub const fn custom_mode(self) -> u32 {
        u32::from_le_bytes([0, 0, self.main, self.sub])
    }

    /// Whether this is OFFBOARD.
    pub const fn is_offboard(self) -> bool {
        self.main == MAIN_OFFBOARD
    }

    /// Whether this is AUTO.LOITER (Hold).
    pub const fn is_hold(self) -> bool {
        self.main == MAIN_AUTO && self.sub == AUTO_LOITER
    }

    /// The HEARTBEAT a PX4 quadrotor in this mode sends (what the protocol tests and the
    /// `mavlink_frames` fuzz target play as the autopilot).
    pub fn heartbeat(self, armed: bool, system_status: MavState) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.custom_mode(),
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode,
            system_status,
            mavlink_version: 3,
        })
    }

    /// The DO_SET_MODE parameters 1 to 3 that request this mode.
    pub fn set_mode_params(self) -> [f32; 3] {
        // MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1.
        [1.0, f32::from(self.main), f32::from(self.sub)]
    }
}

impl fmt::Display for Px4Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let main = match self.main {
            MAIN_MANUAL => "MANUAL",
            MAIN_ALTCTL => "ALTCTL",
            MAIN_POSCTL => "POSCTL",
            MAIN_AUTO => "AUTO",
            MAIN_ACRO => "ACRO",
            MAIN_OFFBOARD => "OFFBOARD",
            MAIN_STABILIZED => "STABILIZED",
            other => return write!(f, "main mode {other}/sub mode {}", self.sub),
        };
        if self.main != MAIN_AUTO {
            return f.write_str(main);
        }
        let sub = match self.sub {
            1 => "READY",
            2 => "TAKEOFF",
            AUTO_LOITER => "LOITER",
            4 => "MISSION",
            5 => "RTL",
            AUTO_LAND => "LAND",
            other => return write!(f, "AUTO sub mode {other}"),
        };
        write!(f, "AUTO.{sub}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn custom_mode_carries_main_in_byte_2_and_sub_in_byte_3() {
        // PX4 OFFBOARD is 6 << 16; AUTO.LOITER is 4 << 16 | 3 << 24 (PX4's custom mode union).
        assert_eq!(Px4Mode::OFFBOARD.custom_mode(), 6 << 16);
        assert_eq!(Px4Mode::HOLD.custom_mode(), (4 << 16) | (3 << 24));
        assert_eq!(Px4Mode::from_custom_mode(0x0304_0000), Px4Mode::HOLD);
        assert_eq!(
            Px4Mode::from_custom_mode(0x0006_0000 | 0xffff),
            Px4Mode::OFFBOARD,
            "the reserved low bytes do not matter"
        );
        for m in [
            Px4Mode::OFFBOARD,
            Px4Mode::HOLD,
            Px4Mode { main: 3, sub: 0 },
        ] {
            assert_eq!(Px4Mode::from_custom_mode(m.custom_mode()), m);
        }
    }

    #[test]
    fn modes_are_named_as_px4_names_them() {
        assert_eq!(Px4Mode::OFFBOARD.to_string(), "OFFBOARD");
        assert_eq!(Px4Mode::HOLD.to_string(), "AUTO.LOITER");
        assert_eq!(Px4Mode { main: 3, sub: 0 }.to_string(), "POSCTL");
        assert_eq!(
            Px4Mode { main: 99, sub: 1 }.to_string(),
            "main mode 99/sub mode 1"
        );
        assert!(Px4Mode::HOLD.is_hold() && !Px4Mode::HOLD.is_offboard());
        assert!(!Px4Mode { main: 4, sub: 6 }.is_hold());
        assert_eq!(Px4Mode::HOLD.set_mode_params(), [1.0, 4.0, 3.0]);
    }
}
