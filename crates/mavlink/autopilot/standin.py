#!/usr/bin/env python3
"""A PX4-like autopilot stand-in, written with pymavlink only (no Scoutflow code).

It sends to a MAVLink 2 link listening on UDP (`udpin:` on the other side), like PX4 SITL's
offboard port, and behaves as much like PX4 as Scoutflow's backend needs:

- HEARTBEAT at 1 Hz: MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, the armed flag and PX4's custom
  mode (main mode in byte 2, sub mode in byte 3) reflecting the requests it accepted;
- EXTENDED_SYS_STATE at 10 Hz (the landed state: on the ground, taking off, in the air,
  landing) unless --no-landed-state, and GLOBAL_POSITION_INT (its local origin at --origin-amsl
  metres above sea level) unless --no-global-position;
- --start landed (the default: on the ground, disarmed, in Position) or --start airborne
  (armed, holding at --down in AUTO.LOITER, or in --mode);
- COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM (DENIED with --refuse-arming, as PX4's pre-arm
  checks do), MAV_CMD_NAV_TAKEOFF (armed and on the ground: AUTO.TAKEOFF, a climb at 1 m/s to
  param7 above sea level, or to 2.5 m when it is NaN, as PX4's MIS_TAKEOFF_ALT, then
  AUTO.LOITER) and MAV_CMD_DO_SET_MODE (custom main/sub mode), answered with COMMAND_ACK;
  OFFBOARD is TEMPORARILY_REJECTED unless setpoints are already streaming (two in the last
  second, the last within 0.5 s), as PX4 does; an armed vehicle left on the ground for 10 s
  disarms (PX4's COM_DISARM_PRFLT);
- a kinematic vehicle: in OFFBOARD and armed it flies the last SET_POSITION_TARGET_LOCAL_NED
  per axis as PX4 does: x/y velocity (MAV_FRAME_LOCAL_NED as given, MAV_FRAME_BODY_NED rotated
  by its heading), the yaw rate, and the height either from a z position (a proportional loop,
  1.5/s, at most 1 m/s: PX4's position controller) or from vz; --sink adds a downward drift in
  OFFBOARD (a vehicle whose height is only commanded in velocity sinks with it); --estimate-drift
  makes its height estimate (what LOCAL_POSITION_NED and GLOBAL_POSITION_INT report, and what
  its z loop holds, as PX4's does) climb away from the truth at that rate once airborne, as
  PX4's estimate did in SIH; --rangefinder sends a downward DISTANCE_SENSOR (10 Hz) of the true
  height; in any other
  mode it holds still; without a setpoint for --offboard-loss seconds in OFFBOARD it takes its
  offboard-loss action by itself (--offboard-loss-action: hold, or land as PX4 does by default
  without RC: AUTO.LAND at 0.7 m/s, disarmed on the ground);
- LOCAL_POSITION_NED and ATTITUDE at --rate Hz;
- with --garbage, bad bytes now and then: random datagrams, a truncated frame, a frame with a
  broken checksum, and a well-formed HEARTBEAT whose MAV_TYPE does not exist.

Every setpoint, command, mode change and ground-side heartbeat is recorded as one JSON object
per line in --record (flushed line by line), and its state (position, height, mode) twice a
second. Runs for --duration seconds or until SIGTERM (kill it with SIGKILL to play a crash).
"""

import argparse
import json
import math
import os
import random
import signal
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_OFFBOARD = 1, 2, 3, 4, 6
AUTO_TAKEOFF, AUTO_LOITER, AUTO_LAND = 2, 3, 6
FRAME_LOCAL_NED, FRAME_BODY_NED = 1, 8
MASK_X, MASK_Y, MASK_Z = 0x1, 0x2, 0x4
MASK_VX, MASK_VY, MASK_VZ = 0x8, 0x10, 0x20
MASK_YAW_RATE = 0x800
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4
MODES = {
    "hold": (MAIN_AUTO, AUTO_LOITER),
    "position": (MAIN_POSCTL, 0),
    "altitude": (MAIN_ALTCTL, 0),
    "manual": (MAIN_MANUAL, 0),
}
Z_GAIN, Z_SPEED_MAX = 1.5, 1.0
TAKEOFF_SPEED, LAND_SPEED, MIS_TAKEOFF_ALT = 1.0, 0.7, 2.5
DISARM_PREFLIGHT_S = 10.0


def custom_mode(main, sub):
    return (main << 16) | (sub << 24)


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


class StandIn:
    def __init__(self, args):
        self.args = args
        self.conn = mavutil.mavlink_connection(
            f"udpout:{args.host}:{args.port}",
            source_system=args.sysid,
            source_component=args.compid,
            dialect="common",
        )
        self.mav = self.conn.mav
        self.m = mavutil.mavlink
        self.record = open(args.record, "w", encoding="utf-8") if args.record else None
        self.t0 = time.monotonic()
        self.airborne = args.start == "airborne"
        if self.airborne:
            self.main, self.sub = MODES[args.mode or "hold"]
            self.armed = True
            self.d = args.down
            self.landed = LANDED_IN_AIR
        else:
            self.main, self.sub = MODES[args.mode or "position"]
            self.armed = args.armed
            self.d = 0.0
            self.landed = LANDED_ON_GROUND
        self.n, self.e = args.north, args.east
        self.bias = 0.0  # the height estimate less the truth, m
        self.yaw = wrap(args.yaw)
        self.takeoff_to = None  # height of an accepted take-off, m
        self.armed_on_ground_since = self.now() if self.armed and not self.airborne else None
        self.vn = self.ve = self.vd = self.yaw_rate = 0.0
        self.setpoint = None  # (frame, mask, vx, vy, vz, yaw_rate, z)
        self.setpoint_times = []
        self.counts = {"setpoints": 0, "commands": 0, "gcs_heartbeats": 0, "garbage": 0, "other": 0}
        self.rng = random.Random(7)

    def now(self):
        return time.monotonic() - self.t0

    def log(self, event, **fields):
        if self.record:
            line = {"t": round(self.now(), 4), "event": event}
            line.update(fields)
            # Strict JSON: a NaN parameter (PX4's "unset") is written as null.
            self.record.write(json.dumps(line, default=str).replace("NaN", "null") + "\n")
            self.record.flush()

    def set_mode(self, main, sub, cause):
        if (main, sub) != (self.main, self.sub):
            self.main, self.sub = main, sub
            self.log("mode", main=main, sub=sub, armed=self.armed, cause=cause)

    def signal_ok(self):
        t = self.now()
        recent = [s for s in self.setpoint_times if t - s <= 1.0]
        return len(recent) >= 2 and t - recent[-1] <= 0.5

    def for_us(self, msg):
        return msg.target_system in (0, self.args.sysid) and msg.target_component in (0, self.args.compid)

    def handle(self, msg):
        kind = msg.get_type()
        v2 = msg.get_msgbuf()[0] == 0xFD
        src = [msg.get_srcSystem(), msg.get_srcComponent()]
        if kind == "HEARTBEAT":
            self.counts["gcs_heartbeats"] += 1
            self.log("gcs_heartbeat", type=msg.type, autopilot=msg.autopilot, src=src, v2=v2)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self.counts["setpoints"] += 1
            self.log(
                "setpoint",
                frame=msg.coordinate_frame,
                type_mask=msg.type_mask,
                x=msg.x,
                y=msg.y,
                z=msg.z,
                vx=msg.vx,
                vy=msg.vy,
                vz=msg.vz,
                yaw_rate=msg.yaw_rate,
                heading=self.yaw,
                down=self.d,
                target=[msg.target_system, msg.target_component],
                src=src,
                v2=v2,
            )
            if self.for_us(msg):
                t = self.now()
                self.setpoint_times = [s for s in self.setpoint_times if t - s <= 1.0] + [t]
                self.setpoint = (
                    msg.coordinate_frame, msg.type_mask, msg.vx, msg.vy, msg.vz, msg.yaw_rate, msg.z
                )
        elif kind == "COMMAND_LONG":
            self.counts["commands"] += 1
            if self.for_us(msg):
                result = self.command(msg)
                self.mav.command_ack_send(msg.command, result, 0, 0, src[0], src[1])
            else:
                result = None
            params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
            self.log(
                "command",
                command=msg.command,
                params=params,
                confirmation=msg.confirmation,
                result=result,
                target=[msg.target_system, msg.target_component],
                src=src,
                v2=v2,
            )
        else:
            self.counts["other"] += 1

    def set_armed(self, armed, cause):
        if armed != self.armed:
            self.armed = armed
            self.armed_on_ground_since = self.now() if armed and self.landed == LANDED_ON_GROUND else None
            self.log("mode", main=self.main, sub=self.sub, armed=self.armed, cause=cause)

    def command(self, msg):
        m = self.m
        if msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = msg.param1 >= 0.5
            if arm and self.args.refuse_arming:
                return m.MAV_RESULT_DENIED
            if arm and self.main == MAIN_OFFBOARD and not self.signal_ok():
                return m.MAV_RESULT_TEMPORARILY_REJECTED
            self.set_armed(arm, "command")
            return m.MAV_RESULT_ACCEPTED
        if msg.command == m.MAV_CMD_NAV_TAKEOFF:
            if not self.armed or self.landed != LANDED_ON_GROUND:
                return m.MAV_RESULT_DENIED
            amsl = msg.param7
            height = MIS_TAKEOFF_ALT if math.isnan(amsl) else amsl - self.args.origin_amsl
            if not 0.2 <= height <= 100.0:
                return m.MAV_RESULT_DENIED
            self.takeoff_to = height
            self.landed = LANDED_TAKEOFF
            self.armed_on_ground_since = None
            self.set_mode(MAIN_AUTO, AUTO_TAKEOFF, "command")
            return m.MAV_RESULT_ACCEPTED
        if msg.command == m.MAV_CMD_DO_SET_MODE:
            if int(msg.param1) & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED == 0:
                return m.MAV_RESULT_UNSUPPORTED
            main, sub = int(msg.param2), int(msg.param3)
            if main == MAIN_OFFBOARD:
                if not self.signal_ok():
                    return m.MAV_RESULT_TEMPORARILY_REJECTED
                self.set_mode(MAIN_OFFBOARD, 0, "command")
                return m.MAV_RESULT_ACCEPTED
            if (main, sub) in ((MAIN_AUTO, AUTO_LOITER), (MAIN_POSCTL, 0), (MAIN_ALTCTL, 0)):
                self.set_mode(main, sub, "command")
                return m.MAV_RESULT_ACCEPTED
            return m.MAV_RESULT_DENIED
        return m.MAV_RESULT_UNSUPPORTED

    def step(self, dt):
        self.vn = self.ve = self.vd = self.yaw_rate = 0.0
        height = -self.d
        if self.main == MAIN_OFFBOARD and self.armed and self.setpoint is not None:
            frame, mask, vx, vy, vz, yaw_rate, z = self.setpoint
            if mask & (MASK_VX | MASK_VY) == 0:
                if frame == FRAME_BODY_NED:
                    c, s = math.cos(self.yaw), math.sin(self.yaw)
                    self.vn, self.ve = c * vx - s * vy, s * vx + c * vy
                elif frame == FRAME_LOCAL_NED:
                    self.vn, self.ve = vx, vy
            if mask & MASK_Z == 0 and frame == FRAME_LOCAL_NED:
                # PX4 reads a position only in the local frame (NaN in BODY_NED).
                # The loop holds the estimate (down = d - bias), as PX4's does.
                self.vd = max(-Z_SPEED_MAX, min(Z_SPEED_MAX, Z_GAIN * (z - (self.d - self.bias))))
            elif mask & MASK_VZ == 0:
                self.vd = vz
            self.vd += self.args.sink
            if mask & MASK_YAW_RATE == 0:
                self.yaw_rate = yaw_rate
        elif self.main == MAIN_AUTO and self.sub == AUTO_TAKEOFF and self.armed:
            self.vd = -TAKEOFF_SPEED
            if self.takeoff_to is not None and height + TAKEOFF_SPEED * dt >= self.takeoff_to:
                self.vd = -(self.takeoff_to - height) / max(dt, 1e-3)
                self.landed = LANDED_IN_AIR
                self.set_mode(MAIN_AUTO, AUTO_LOITER, "takeoff_done")
        elif self.main == MAIN_AUTO and self.sub == AUTO_LAND and self.armed:
            self.vd = LAND_SPEED
            self.landed = LANDED_LANDING
        if self.landed != LANDED_ON_GROUND:
            self.bias += self.args.estimate_drift * dt
        self.n += self.vn * dt
        self.e += self.ve * dt
        self.d = min(0.0, self.d + self.vd * dt)
        self.yaw = wrap(self.yaw + self.yaw_rate * dt)
        if self.d >= 0.0 and self.landed in (LANDED_IN_AIR, LANDED_LANDING) and self.vd > 0:
            self.landed = LANDED_ON_GROUND
            if self.main == MAIN_AUTO and self.sub == AUTO_LAND:
                self.set_armed(False, "landed")
        elif self.d < -0.05 and self.landed == LANDED_ON_GROUND and self.armed:
            self.landed = LANDED_IN_AIR
        if (
            self.armed_on_ground_since is not None
            and self.landed == LANDED_ON_GROUND
            and self.now() - self.armed_on_ground_since > DISARM_PREFLIGHT_S
        ):
            self.set_armed(False, "disarm_preflight")

    def send_state(self):
        ms = int(self.now() * 1000) & 0xFFFFFFFF
        self.mav.local_position_ned_send(ms, self.n, self.e, self.d - self.bias, self.vn, self.ve, self.vd)
        self.mav.attitude_send(ms, 0.0, 0.0, self.yaw, 0.0, 0.0, self.yaw_rate)

    def send_slow_state(self, k):
        ms = int(self.now() * 1000) & 0xFFFFFFFF
        if not self.args.no_landed_state:
            self.mav.extended_sys_state_send(0, self.landed)
        if not self.args.no_global_position:
            alt_mm = int(round((self.args.origin_amsl - self.d + self.bias) * 1000.0))
            rel_mm = int(round((-self.d + self.bias) * 1000.0))
            self.mav.global_position_int_send(ms, 473977000, 85456000, alt_mm, rel_mm, 0, 0, 0, 65535)
        if self.args.rangefinder:
            m = self.m
            self.mav.distance_sensor_send(
                ms, 10, 10000, int(round(-self.d * 100.0)), m.MAV_DISTANCE_SENSOR_LASER, 0,
                m.MAV_SENSOR_ROTATION_PITCH_270, 0,
            )
        if k % 5 == 0:
            self.log("state", north=self.n, east=self.e, down=self.d, bias=self.bias, yaw=self.yaw, main=self.main,
                     sub=self.sub, armed=self.armed, landed=self.landed)

    def send_heartbeat(self):
        m = self.m
        base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= m.MAV_MODE_FLAG_SAFETY_ARMED
        status = m.MAV_STATE_ACTIVE if self.armed else m.MAV_STATE_STANDBY
        self.mav.heartbeat_send(
            m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_PX4, base, custom_mode(self.main, self.sub), status
        )

    def send_garbage(self, k):
        kind = k % 4
        if kind == 0:
            data = bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 300)))
            data = data[:10] + b"\xfd" + data[10:]
        else:
            frame = bytearray(self.mav.local_position_ned_encode(1, 1, 2, 3, 4, 5, 6).pack(self.mav))
            if kind == 1:
                data = bytes(frame[: len(frame) // 2])
            elif kind == 2:
                frame[-1] ^= 0xFF
                data = bytes(frame)
            else:
                # A frame with a valid checksum whose MAV_TYPE (200) is no MAV_TYPE.
                data = self.mav.heartbeat_encode(200, self.m.MAV_AUTOPILOT_PX4, 0, 0, 0).pack(self.mav)
        self.counts["garbage"] += 1
        self.conn.write(data)
        self.log("garbage", kind=["random", "truncated", "bad_crc", "bad_enum"][kind], length=len(data))

    def run(self):
        stop = {"now": False}
        signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
        period = 1.0 / self.args.rate
        next_state = next_hb = next_garbage = next_slow = 0.0
        slow = 0
        last_step = self.now()
        garbage = 0
        self.log("start", sysid=self.args.sysid, compid=self.args.compid, north=self.n, east=self.e, yaw=self.yaw)
        while not stop["now"] and self.now() < self.args.duration:
            while True:
                msg = self.conn.recv_match(blocking=False)
                if msg is None:
                    break
                if msg.get_type() == "BAD_DATA":
                    self.counts["other"] += 1
                    continue
                self.handle(msg)
            t = self.now()
            if (
                self.main == MAIN_OFFBOARD
                and (not self.setpoint_times or t - self.setpoint_times[-1] > self.args.offboard_loss)
            ):
                if self.args.offboard_loss_action == "land":
                    self.set_mode(MAIN_AUTO, AUTO_LAND, "offboard_lost")
                else:
                    self.set_mode(MAIN_AUTO, AUTO_LOITER, "offboard_lost")
            if t >= next_slow:
                self.send_slow_state(slow)
                slow += 1
                next_slow = t + 0.1
            if t >= next_state:
                self.step(t - last_step)
                last_step = t
                self.send_state()
                next_state = t + period
            if t >= next_hb:
                self.send_heartbeat()
                next_hb = t + 1.0
            if self.args.garbage and t >= next_garbage:
                self.send_garbage(garbage)
                garbage += 1
                next_garbage = t + 0.25
            time.sleep(0.002)
        self.log("end", counts=self.counts, north=self.n, east=self.e, down=self.d, yaw=self.yaw)
        if self.record:
            self.record.close()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--port", type=int, required=True, help="UDP port the link listens on")
    p.add_argument("--host", default="127.0.0.1", help="host the link listens on")
    p.add_argument("--record", help="JSON-lines file of everything received")
    p.add_argument("--duration", type=float, default=60.0, help="seconds to run")
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--compid", type=int, default=1)
    p.add_argument("--rate", type=float, default=50.0, help="LOCAL_POSITION_NED and ATTITUDE rate, Hz")
    p.add_argument("--north", type=float, default=0.0, help="start position north, m")
    p.add_argument("--east", type=float, default=0.0, help="start position east, m")
    p.add_argument("--down", type=float, default=-1.5, help="start height down with --start airborne, m")
    p.add_argument("--yaw", type=float, default=0.0, help="start heading, rad clockwise from north")
    p.add_argument("--start", choices=["landed", "airborne"], default="landed",
                   help="on the ground disarmed (default), or armed and flying at --down")
    p.add_argument("--mode", choices=sorted(MODES), help="start mode (default hold airborne, position landed)")
    p.add_argument("--armed", action="store_true", help="landed but armed")
    p.add_argument("--refuse-arming", action="store_true", help="deny every arming request")
    p.add_argument("--sink", type=float, default=0.0, help="downward drift in OFFBOARD, m/s")
    p.add_argument("--estimate-drift", type=float, default=0.0,
                   help="the height estimate climbs away from the truth at this rate in the air, m/s")
    p.add_argument("--rangefinder", action="store_true", help="send a downward DISTANCE_SENSOR of the true height")
    p.add_argument("--origin-amsl", type=float, default=488.0, help="local origin above sea level, m")
    p.add_argument("--no-landed-state", action="store_true", help="send no EXTENDED_SYS_STATE")
    p.add_argument("--no-global-position", action="store_true", help="send no GLOBAL_POSITION_INT")
    p.add_argument("--offboard-loss", type=float, default=1.0, help="COM_OF_LOSS_T, s")
    p.add_argument("--offboard-loss-action", choices=["hold", "land"], default="hold",
                   help="what offboard loss does (PX4 without RC: land)")
    p.add_argument("--garbage", action="store_true", help="send bad bytes 4 times a second")
    StandIn(p.parse_args()).run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
