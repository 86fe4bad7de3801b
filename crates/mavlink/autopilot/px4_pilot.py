#!/usr/bin/env python3
"""A pilot and observer for PX4 SITL tests, written with pymavlink only (no Scoutflow code).

It plays what a person with a ground station does beside Scoutflow in a PX4 SITL flight, and
writes down everything PX4 says, so that a test can judge the flight on PX4's own word and on
the simulator's truth, not on what Scoutflow believes:

- listens where PX4's GCS link sends (UDP 14550 on the local host) as a ground station
  (system 255, HEARTBEAT at 1 Hz), and records every mode, armed and landed-state change of
  the vehicle (system --sysid), its STATUSTEXT messages, its estimate (LOCAL_POSITION_NED,
  5 Hz) and SYS_STATUS's pre-arm flag;
- listens where PX4's SIH display link sends the simulator's truth (HIL_STATE_QUATERNION on
  UDP 19410 + instance) and records the true height above the ground it booted on (5 Hz);
- --takeoff H: once the pre-arm checks pass, sets MIS_TAKEOFF_ALT to H, arms, takes off with
  MAV_CMD_NAV_TAKEOFF and waits until the vehicle holds (AUTO.LOITER) in the air near H, as a
  pilot does before handing it to an offboard program;
- --ready-file F: writes F (one JSON object) when the vehicle is ready: pre-arm checks passed
  (and, with --takeoff, holding in the air), so that the test starts its launch then.

One JSON object per line in --record, flushed line by line. Runs for --duration seconds or
until SIGTERM.
"""

import argparse
import json
import math
import os
import signal
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

PREARM = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
AUTO, LOITER = 4, 3


class Pilot:
    def __init__(self, args):
        self.args = args
        self.m = mavutil.mavlink
        self.gcs = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{args.gcs_port}", source_system=255, source_component=190, dialect="common"
        )
        self.truth = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{args.truth_port}", source_system=255, source_component=191, dialect="common"
        )
        self.record = open(args.record, "w", encoding="utf-8")
        self.t0 = time.monotonic()
        self.mode = None  # (main, sub, armed)
        self.landed = None
        self.prearm_ok = False
        self.ground_alt = None  # the true height above sea level on the ground, m
        self.h = None  # the true height above it, m
        self.z_est = None
        self.last = {"est": -1.0, "truth": -1.0, "heartbeat": -1.0}
        self.acks = {}
        self.ready_written = False
        self.stop = False

    def now(self):
        return time.monotonic() - self.t0

    def log(self, event, **fields):
        line = {"t": round(self.now(), 3), "event": event}
        line.update(fields)
        self.record.write(json.dumps(line).replace("NaN", "null") + "\n")
        self.record.flush()

    def from_vehicle(self, msg):
        return msg.get_srcSystem() == self.args.sysid and msg.get_srcComponent() == 1

    def poll(self):
        t = self.now()
        if t - self.last["heartbeat"] >= 1.0:
            self.last["heartbeat"] = t
            self.gcs.mav.heartbeat_send(self.m.MAV_TYPE_GCS, self.m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        while True:
            msg = self.truth.recv_match(blocking=False)
            if msg is None:
                break
            if msg.get_type() == "HIL_STATE_QUATERNION":
                alt = msg.alt / 1000.0
                if self.ground_alt is None and self.landed == self.m.MAV_LANDED_STATE_ON_GROUND:
                    self.ground_alt = alt
                    self.log("ground", alt_amsl_m=alt)
                if self.ground_alt is not None:
                    self.h = alt - self.ground_alt
                    if t - self.last["truth"] >= 0.2:
                        self.last["truth"] = t
                        self.log("truth", h_m=round(self.h, 4), lat=msg.lat, lon=msg.lon)
        while True:
            msg = self.gcs.recv_match(blocking=False)
            if msg is None:
                break
            if not self.from_vehicle(msg):
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                main = (msg.custom_mode >> 16) & 0xFF
                sub = (msg.custom_mode >> 24) & 0xFF
                armed = bool(msg.base_mode & self.m.MAV_MODE_FLAG_SAFETY_ARMED)
                if (main, sub, armed) != self.mode:
                    self.mode = (main, sub, armed)
                    self.log("mode", main=main, sub=sub, armed=armed)
            elif kind == "EXTENDED_SYS_STATE":
                if msg.landed_state != self.landed:
                    self.landed = msg.landed_state
                    self.log("landed", state=msg.landed_state)
            elif kind == "SYS_STATUS":
                ok = bool(msg.onboard_control_sensors_health & PREARM)
                if ok != self.prearm_ok:
                    self.prearm_ok = ok
                    self.log("prearm", ok=ok)
            elif kind == "LOCAL_POSITION_NED":
                self.z_est = -msg.z
                if t - self.last["est"] >= 0.2:
                    self.last["est"] = t
                    self.log("est", x=msg.x, y=msg.y, h_m=round(-msg.z, 4), vz=msg.vz)
            elif kind == "STATUSTEXT":
                self.log("text", severity=msg.severity, text=msg.text)
            elif kind == "COMMAND_ACK":
                self.acks[msg.command] = msg.result
                self.log("ack", command=msg.command, result=msg.result)

    def wait(self, what, cond, timeout):
        end = self.now() + timeout
        while self.now() < end and not self.stop:
            self.poll()
            if cond():
                return True
            time.sleep(0.01)
        if not self.stop:
            self.log("timeout", what=what)
        return False

    def command(self, cmd, params, timeout=1.0, attempts=5):
        for _ in range(attempts):
            self.acks.pop(cmd, None)
            self.gcs.mav.command_long_send(self.args.sysid, 1, cmd, 0, *params)
            self.log("command", command=cmd, params=params)
            if self.wait(f"ack {cmd}", lambda: cmd in self.acks, timeout):
                return self.acks[cmd]
        return None

    def set_param(self, name, value):
        self.gcs.mav.param_set_send(self.args.sysid, 1, name.encode(), value, self.m.MAV_PARAM_TYPE_REAL32)
        self.log("param_set", name=name, value=value)

    def ready(self, **fields):
        with open(self.args.ready_file + ".tmp", "w", encoding="utf-8") as f:
            json.dump({"t": self.now(), **fields}, f)
        os.replace(self.args.ready_file + ".tmp", self.args.ready_file)
        self.ready_written = True
        self.log("ready", **fields)

    def take_off(self, height):
        m = self.m
        if not self.wait("pre-arm checks", lambda: self.prearm_ok and self.ground_alt is not None, 90):
            return False
        self.set_param("MIS_TAKEOFF_ALT", height)
        self.wait("param", lambda: False, 0.5)
        for _ in range(20):
            result = self.command(m.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0])
            if result == m.MAV_RESULT_ACCEPTED:
                break
            self.wait("arming retry", lambda: False, 2.0)
        else:
            return False
        nan = float("nan")
        if self.command(m.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, nan, nan, nan, nan]) != m.MAV_RESULT_ACCEPTED:
            return False

        def holding():
            return (
                self.mode == (AUTO, LOITER, True)
                and self.landed == m.MAV_LANDED_STATE_IN_AIR
                and self.h is not None
                and abs(self.h - height) < 0.25
            )

        if not self.wait("take-off", holding, 40):
            return False
        # Settled: a second in Hold near the height.
        self.wait("settle", lambda: False, 1.0)
        return holding()

    def run(self):
        args = self.args
        if args.takeoff is not None:
            ok = self.take_off(args.takeoff)
            if ok:
                self.ready(h_m=self.h, est_h_m=self.z_est, mode=list(self.mode))
            else:
                self.log("failed", what="take-off")
                return
        elif self.wait("pre-arm checks", lambda: self.prearm_ok and self.ground_alt is not None, 90):
            self.ready(h_m=self.h, est_h_m=self.z_est, mode=list(self.mode or ()))
        else:
            self.log("failed", what="pre-arm checks")
            return
        end = args.duration
        while self.now() < end and not self.stop:
            self.poll()
            time.sleep(0.005)
        self.log("end")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--instance", type=int, default=0, help="PX4 SITL instance (-i): its system id is instance + 1")
    p.add_argument("--gcs-port", type=int, default=14550, help="where PX4's GCS link sends")
    p.add_argument("--truth-port", type=int, help="where SIH's display link sends (19410 + instance)")
    p.add_argument("--record", required=True)
    p.add_argument("--ready-file", required=True)
    p.add_argument("--takeoff", type=float, help="take off to this height (m) and hold there first")
    p.add_argument("--duration", type=float, default=300.0)
    args = p.parse_args()
    args.sysid = args.instance + 1
    if args.truth_port is None:
        args.truth_port = 19410 + args.instance
    pilot = Pilot(args)

    def on_term(*_):
        pilot.stop = True

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, on_term)
    pilot.run()
    return 0 if pilot.ready_written else 1


if __name__ == "__main__":
    sys.exit(main())
