#!/usr/bin/env python3
"""A PX4-like autopilot stand-in, written with pymavlink only (no Scoutflow code).

It sends to a MAVLink 2 link listening on UDP (`udpin:` on the other side), like PX4 SITL's
offboard port, and behaves as much like PX4 as Scoutflow's backend needs:

- HEARTBEAT at 1 Hz: MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, the armed flag and PX4's custom
  mode (main mode in byte 2, sub mode in byte 3) reflecting the requests it accepted;
- COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM and MAV_CMD_DO_SET_MODE (custom main/sub mode)
  answered with COMMAND_ACK; OFFBOARD (and arming in it) is TEMPORARILY_REJECTED unless
  setpoints are already streaming (two in the last second, the last within 0.5 s), as PX4 does;
- a kinematic vehicle: in OFFBOARD and armed it flies the last SET_POSITION_TARGET_LOCAL_NED
  velocity (MAV_FRAME_BODY_NED: rotated by its heading; MAV_FRAME_LOCAL_NED: as given) and
  integrates the yaw rate; in any other mode it holds still; without a setpoint for
  --offboard-loss seconds in OFFBOARD it switches to AUTO.LOITER by itself (PX4's
  COM_OF_LOSS_T);
- LOCAL_POSITION_NED and ATTITUDE at --rate Hz;
- with --garbage, bad bytes now and then: random datagrams, a truncated frame, a frame with a
  broken checksum, and a well-formed HEARTBEAT whose MAV_TYPE does not exist.

Every setpoint, command, mode change and ground-side heartbeat is recorded as one JSON object
per line in --record (flushed line by line). Runs for --duration seconds or until SIGTERM.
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

MAIN_POSCTL, MAIN_AUTO, MAIN_OFFBOARD = 3, 4, 6
AUTO_LOITER = 3
FRAME_LOCAL_NED, FRAME_BODY_NED = 1, 8
MASK_POS = 0x7
MASK_VEL = 0x38
MASK_YAW_RATE = 0x800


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
        self.main, self.sub = MAIN_POSCTL, 0
        self.armed = args.armed
        self.n, self.e, self.d = args.north, args.east, args.down
        self.yaw = wrap(args.yaw)
        self.vn = self.ve = self.vd = self.yaw_rate = 0.0
        self.setpoint = None  # (frame, mask, vx, vy, vz, yaw_rate)
        self.setpoint_times = []
        self.counts = {"setpoints": 0, "commands": 0, "gcs_heartbeats": 0, "garbage": 0, "other": 0}
        self.rng = random.Random(7)

    def now(self):
        return time.monotonic() - self.t0

    def log(self, event, **fields):
        if self.record:
            line = {"t": round(self.now(), 4), "event": event}
            line.update(fields)
            self.record.write(json.dumps(line) + "\n")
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
                vx=msg.vx,
                vy=msg.vy,
                vz=msg.vz,
                yaw_rate=msg.yaw_rate,
                target=[msg.target_system, msg.target_component],
                src=src,
                v2=v2,
            )
            if self.for_us(msg):
                t = self.now()
                self.setpoint_times = [s for s in self.setpoint_times if t - s <= 1.0] + [t]
                self.setpoint = (msg.coordinate_frame, msg.type_mask, msg.vx, msg.vy, msg.vz, msg.yaw_rate)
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

    def command(self, msg):
        m = self.m
        if msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = msg.param1 >= 0.5
            if arm and self.main == MAIN_OFFBOARD and not self.signal_ok():
                return m.MAV_RESULT_TEMPORARILY_REJECTED
            if arm != self.armed:
                self.armed = arm
                self.log("mode", main=self.main, sub=self.sub, armed=self.armed, cause="command")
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
            if (main, sub) in ((MAIN_AUTO, AUTO_LOITER), (MAIN_POSCTL, 0)):
                self.set_mode(main, sub, "command")
                return m.MAV_RESULT_ACCEPTED
            return m.MAV_RESULT_DENIED
        return m.MAV_RESULT_UNSUPPORTED

    def step(self, dt):
        self.vn = self.ve = self.vd = self.yaw_rate = 0.0
        if self.main == MAIN_OFFBOARD and self.armed and self.setpoint is not None:
            frame, mask, vx, vy, vz, yaw_rate = self.setpoint
            if mask & MASK_VEL == 0:
                if frame == FRAME_BODY_NED:
                    c, s = math.cos(self.yaw), math.sin(self.yaw)
                    self.vn, self.ve = c * vx - s * vy, s * vx + c * vy
                elif frame == FRAME_LOCAL_NED:
                    self.vn, self.ve = vx, vy
                self.vd = vz
            if mask & MASK_YAW_RATE == 0:
                self.yaw_rate = yaw_rate
        self.n += self.vn * dt
        self.e += self.ve * dt
        self.d += self.vd * dt
        self.yaw = wrap(self.yaw + self.yaw_rate * dt)

    def send_state(self):
        ms = int(self.now() * 1000) & 0xFFFFFFFF
        self.mav.local_position_ned_send(ms, self.n, self.e, self.d, self.vn, self.ve, self.vd)
        self.mav.attitude_send(ms, 0.0, 0.0, self.yaw, 0.0, 0.0, self.yaw_rate)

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
        next_state = next_hb = next_garbage = 0.0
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
                self.set_mode(MAIN_AUTO, AUTO_LOITER, "offboard_lost")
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
    p.add_argument("--down", type=float, default=-1.5, help="start position down, m")
    p.add_argument("--yaw", type=float, default=0.0, help="start heading, rad clockwise from north")
    p.add_argument("--armed", action="store_true", help="start armed")
    p.add_argument("--offboard-loss", type=float, default=1.0, help="COM_OF_LOSS_T, s")
    p.add_argument("--garbage", action="store_true", help="send bad bytes 4 times a second")
    StandIn(p.parse_args()).run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
