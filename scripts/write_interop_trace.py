#!/usr/bin/env python3
"""Writes replay/interop_mcap_ros2.mcap with the Python `mcap-ros2-support` library.

The trace proves that spiralwatch reads ROS 2 traces written by other tools: schemas and
CDR produced by mcap_ros2's own serializer, no `offered_qos_profiles`, an unrelated extra
topic, and messages stamped independently of their log time.

Content: machine "tg1" at 3000 rpm, probes B8X and B8Y every 10 s for 4 h, and the oil
state of bearing B8 every minute. The 1X vectors follow an increasing spiral turning
against rotation (PHYSICS.md §6, lead convention X = A exp(-i phi)):
    X(t) = X0 + B exp(s t),  s = alpha + i(nu - Omega),
    alpha = 1/(3 h) = 9.26e-5 1/s, period 2 pi / |Im s| = 2 h, Im s < 0,
with 0.4 um of Gaussian noise per component (seeded: the file is reproducible).

Usage: pip install mcap mcap-ros2-support && python3 scripts/write_interop_trace.py [OUT]
"""

import cmath
import math
import random
import sys
from pathlib import Path

from mcap_ros2.writer import Writer

ROOT = Path(__file__).resolve().parent.parent
MSG = ROOT / "config" / "ros2" / "spiral_msgs" / "msg"
T0_NS = 1_765_584_000_000_000_000  # 2025-12-13T00:00:00Z
ALPHA = 1.0 / (3 * 3600.0)
OMEGA_S = -2 * math.pi / 7200.0  # Im s, rad/s; negative: phase lag grows (against rotation)
PROBES = {
    # X0, B (um pp, complex, lead convention)
    "B8X": (cmath.rect(30.0, math.radians(-40.0)), cmath.rect(12.0, math.radians(-100.0))),
    "B8Y": (cmath.rect(26.0, math.radians(-130.0)), cmath.rect(10.0, math.radians(-190.0))),
}
TIME_DEF = "int32 sec\nuint32 nanosec\n"
SEP = "=" * 80 + "\n"


def msgdef(name: str) -> str:
    """The .msg text with its dependency appended, as rosbag2 stores it."""
    return (MSG / f"{name}.msg").read_text() + SEP + "MSG: builtin_interfaces/Time\n" + TIME_DEF


def stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "replay" / "interop_mcap_ros2.mcap"
    rng = random.Random(20251213)
    with open(out, "wb") as f:
        w = Writer(f)
        vec = w.register_msgdef("spiral_msgs/msg/Vector1X", msgdef("Vector1X"))
        oil = w.register_msgdef("spiral_msgs/msg/OilState", msgdef("OilState"))
        text = w.register_msgdef("std_msgs/msg/String", "string data\n")
        for k in range(4 * 360 + 1):
            t = 10.0 * k
            ns = T0_NS + int(t * 1e9)
            for probe, (x0, b) in PROBES.items():
                x = x0 + b * cmath.exp(complex(ALPHA, OMEGA_S) * t)
                x += complex(rng.gauss(0, 0.4), rng.gauss(0, 0.4))
                msg = {
                    "stamp": stamp(ns),
                    "machine": "tg1",
                    "probe": probe,
                    "speed_rpm": 3000.0 + rng.gauss(0, 0.5),
                    "amplitude_um_pp": abs(x),
                    "phase_lag_deg": -math.degrees(cmath.phase(x)),  # any real; wrapped on input
                }
                # Log time a little after the stamp, as a recorder downstream would see it.
                w.write_message("/spiral/vector1x", vec, msg, log_time=ns + 3_000_000)
            if k % 6 == 0:
                w.write_message(
                    "/spiral/oil_state",
                    oil,
                    {"stamp": stamp(ns), "machine": "tg1", "bearing": "B8",
                     "inlet_temperature_c": 45.0, "flow_l_min": float("nan")},
                    log_time=ns + 3_000_000,
                )
            if k % 360 == 0:
                w.write_message("/operator_notes", text, {"data": f"hour {k // 360}"}, log_time=ns)
        w.finish()
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
