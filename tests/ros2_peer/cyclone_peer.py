"""An independent ROS 2-style DDS peer for tests/ros2.rs: Eclipse Cyclone DDS (PyPI
`cyclonedds`), with the ROS 2 DDS type and topic names of spiral_msgs and
diagnostic_msgs. It publishes Vector1X samples on rt/spiral/vector1x (XCDR1, as every
ROS 2 publisher writes), receives SpiralWarning on rt/spiral/warnings (with its typed
diagnosis: SpiralCandidate[] ranking, identification, SpiralAdvice, changes) and
DiagnosticArray on rt/diagnostics, and writes what it received as JSON lines.

Usage: cyclone_peer.py DOMAIN SAMPLES.jsonl OUT.jsonl WANT_WARNINGS WANT_DIAG_LEVEL TIMEOUT_S [MODE]

SAMPLES.jsonl: one Vector1X per line in the JSON form of INTERFACES.md (NaN allowed,
as Python's json reads it). The peer waits for the daemon's reader, publishes every
sample (reliable, keep all), waits for their acknowledgement, then reads until it has
WANT_WARNINGS warnings and a DiagnosticArray whose first status has level
WANT_DIAG_LEVEL (0..3), or TIMEOUT_S passes (exit 1). WANT_DIAG_LEVEL -1: publish
only, exit once acknowledged.

MODE "wrong-layout": instead of the samples, publishes 3 messages of a type that calls
itself spiral_msgs/msg/Vector1X but is laid out as std_msgs/String (one string), on
rt/spiral/vector1x: the wrong type in the only form that reaches a reader of ours. (A
writer of another type *name*, e.g. std_msgs::msg::dds_::String_, is never matched
with our reader by DDS, RustDDS and Cyclone alike, so nothing of it arrives.)
Runs inside the test's private network namespace: only loopback exists there.
"""

import json
import math
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Qos, Policy
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, byte, float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Vector1X(IdlStruct, typename="spiral_msgs::msg::dds_::Vector1X_"):
    stamp: Time
    machine: str
    probe: str
    speed_rpm: float64
    amplitude_um_pp: float64
    phase_lag_deg: float64


@dataclass
class WrongLayout(IdlStruct, typename="spiral_msgs::msg::dds_::Vector1X_"):
    data: str


@dataclass
class SpiralPrediction(IdlStruct, typename="spiral_msgs::msg::dds_::SpiralPrediction_"):
    hot_spot: str
    alpha_per_s: float64
    spiral_period_s: float64
    direction: str
    speed_rpm: float64
    oil_inlet_temperature_c: float64


@dataclass
class SpiralCandidate(IdlStruct, typename="spiral_msgs::msg::dds_::SpiralCandidate_"):
    hot_spot: str
    match_score: float64
    shape_correlation: float64
    eigenvalue_distance: float64


@dataclass
class SpiralAdvice(IdlStruct, typename="spiral_msgs::msg::dds_::SpiralAdvice_"):
    hot_spot: str
    oil_bearing: str
    oil_inlet_temperature_c: float64
    oil: str
    speed_rpm: float64
    speed: str
    from_oil_inlet_temperature_c: float64
    from_speed_rpm: float64


@dataclass
class SpiralWarning(IdlStruct, typename="spiral_msgs::msg::dds_::SpiralWarning_"):
    stamp: Time
    machine: str
    level: str
    previous_level: str
    kind: str
    probes: sequence[str]
    has_measured: bool
    growth_rate_per_s: float64
    growth_rate_ci95: array[float64, 2]
    spiral_period_s: float64
    direction: str
    amplitude_um_pp: float64
    fit_window_s: float64
    samples: uint32
    predicted: sequence[SpiralPrediction]
    time_to_danger_s: float64
    reason: str
    best_candidate: str
    ranking: sequence[SpiralCandidate]
    has_identified: bool
    identified_hot_spot: str
    identified_p: float64
    identified_q_per_s: float64
    threshold_p_over_q: float64
    stability_margin: float64
    has_advice: bool
    advice: SpiralAdvice
    changes: sequence[str]
    message: str
    event_json: str


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: byte
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: sequence[DiagnosticStatus]


def num(x):
    """A float64 field as JSON: NaN (the message's "none") as null, like the event."""
    return None if math.isnan(x) else x


def main():
    domain = int(sys.argv[1])
    samples = [json.loads(line) for line in open(sys.argv[2]) if line.strip()]
    out_path = sys.argv[3]
    want_warnings = int(sys.argv[4])
    want_level = int(sys.argv[5])
    deadline = time.monotonic() + float(sys.argv[6])
    mode = sys.argv[7] if len(sys.argv) > 7 else "good"
    if mode not in ("good", "wrong-layout"):
        print(f"cyclone peer: unknown mode {mode!r}", file=sys.stderr)
        sys.exit(2)

    # Reliable, volatile; XCDR1 as ROS 2 writes it; deep history so nothing is lost.
    wqos = Qos(
        Policy.Reliability.Reliable(duration(seconds=10)),
        Policy.Durability.Volatile,
        Policy.History.KeepAll,
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
    rqos = Qos(
        Policy.Reliability.Reliable(duration(seconds=10)),
        Policy.Durability.Volatile,
        Policy.History.KeepAll,
    )
    dp = DomainParticipant(domain)
    if mode == "wrong-layout":
        wt = DataWriter(dp, Topic(dp, "rt/spiral/vector1x", WrongLayout), qos=wqos)
        while not wt.get_matched_subscriptions():
            if time.monotonic() > deadline:
                print("cyclone peer: no reader matched the wrong layout", file=sys.stderr)
                sys.exit(1)
            time.sleep(0.05)
        for i in range(3):
            wt.write(WrongLayout(data=f"not a Vector1X {i}"))
        if not wt.wait_for_acks(duration(seconds=30)):
            print("cyclone peer: wrong-layout messages not acknowledged", file=sys.stderr)
            sys.exit(1)
        return
    writer = DataWriter(dp, Topic(dp, "rt/spiral/vector1x", Vector1X), qos=wqos)
    warnings = DataReader(dp, Topic(dp, "rt/spiral/warnings", SpiralWarning), qos=rqos)
    diags = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray), qos=rqos)

    while not writer.get_matched_subscriptions() or not warnings.get_matched_publications():
        if time.monotonic() > deadline:
            print("cyclone peer: the daemon's endpoints were not discovered", file=sys.stderr)
            sys.exit(1)
        time.sleep(0.05)
    for s in samples:
        ns = int(s["stamp_ns"])
        writer.write(Vector1X(
            stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
            machine=s["machine"], probe=s["probe"], speed_rpm=float(s["speed_rpm"]),
            amplitude_um_pp=float(s["amplitude_um_pp"]), phase_lag_deg=float(s["phase_lag_deg"])))
    if not writer.wait_for_acks(duration(seconds=60)):
        print("cyclone peer: samples not acknowledged", file=sys.stderr)
        sys.exit(1)
    if want_level < 0:
        return

    got_w, got_d = [], []
    done = False
    while time.monotonic() < deadline and not done:
        for w in warnings.take(N=100):
            if isinstance(w, SpiralWarning):
                got_w.append({
                    "machine": w.machine, "level": w.level, "previous_level": w.previous_level,
                    "kind": w.kind, "stamp_ns": w.stamp.sec * 1_000_000_000 + w.stamp.nanosec,
                    "has_measured": w.has_measured, "probes": list(w.probes),
                    "reason": w.reason, "best_candidate": w.best_candidate,
                    "ranking": [{"hot_spot": r.hot_spot, "match_score": num(r.match_score),
                                 "shape_correlation": num(r.shape_correlation),
                                 "eigenvalue_distance": num(r.eigenvalue_distance)}
                                for r in w.ranking],
                    "has_identified": w.has_identified,
                    "identified": {"hot_spot": w.identified_hot_spot, "p": num(w.identified_p),
                                   "q_per_s": num(w.identified_q_per_s),
                                   "threshold_p_over_q": num(w.threshold_p_over_q),
                                   "margin": num(w.stability_margin)},
                    "has_advice": w.has_advice,
                    "advice": {"hot_spot": w.advice.hot_spot,
                               "oil_bearing": w.advice.oil_bearing or None,
                               "oil_inlet_temperature_c": num(w.advice.oil_inlet_temperature_c),
                               "oil": w.advice.oil,
                               "speed_rpm": num(w.advice.speed_rpm),
                               "speed": w.advice.speed,
                               "from_oil_inlet_temperature_c":
                                   num(w.advice.from_oil_inlet_temperature_c),
                               "from_speed_rpm": num(w.advice.from_speed_rpm)},
                    "changes": list(w.changes),
                    "event": json.loads(w.event_json)})
        for d in diags.take(N=100):
            if isinstance(d, DiagnosticArray):
                got_d.append([{"level": int(s.level), "name": s.name, "hardware_id": s.hardware_id,
                               "message": s.message,
                               "values": {kv.key: kv.value for kv in s.values}} for s in d.status])
        done = (len(got_w) >= want_warnings and got_d and got_d[-1]
                and got_d[-1][0]["level"] == want_level)
        time.sleep(0.05)
    with open(out_path, "w") as f:
        for w in got_w:
            f.write(json.dumps({"warning": w}) + "\n")
        for d in got_d:
            f.write(json.dumps({"diagnostics": d}) + "\n")
    if not done:
        print(f"cyclone peer: got {len(got_w)} warnings and {len(got_d)} diagnostics, "
              f"last level {got_d[-1][0]['level'] if got_d and got_d[-1] else None}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
