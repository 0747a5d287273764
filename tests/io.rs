//! Traces and codecs as users rely on them: both encodings give the same samples, several
//! files merge in time order, foreign channels and damaged files are read as far as they
//! are valid, and what was skipped is reported.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use spiralwatch::io::payload::{self, Encoding, MessageKind};
use spiralwatch::io::trace::{TraceReader, TraceWriter};
use spiralwatch::io::{schema, warning};
use spiralwatch::monitor::event::{
    Direction, Event, EventDetails, EventKind, EventReason, Level, Measured, Predicted,
    SpiralDetails,
};
use spiralwatch::sample::{OilState, Sample, Vector1X};

const T0: i64 = 1_765_584_000_000_000_000;

fn vector(i: i64, probe: &str) -> Sample {
    Sample::Vector(Vector1X {
        stamp_ns: T0 + i * 1_000_000_000,
        machine: "tg1".into(),
        probe: probe.into(),
        speed_rpm: 3000.0,
        amplitude_um_pp: 40.0 + (i as f64) * 0.01,
        phase_lag_deg: (100.0 + i as f64 * 0.5) % 360.0,
    })
}

fn oil(i: i64) -> Sample {
    Sample::Oil(OilState {
        stamp_ns: T0 + i * 1_000_000_000 + 500_000_000,
        machine: "tg1".into(),
        bearing: "B8".into(),
        inlet_temperature_c: 45.0 + (i % 7) as f64 * 0.1,
        flow_l_min: if i % 2 == 0 { f64::NAN } else { 120.0 },
    })
}

/// A few minutes of two probes and oil state.
fn samples(n: i64) -> Vec<Sample> {
    let mut v = Vec::new();
    for i in 0..n {
        v.push(vector(i, "B8X"));
        v.push(vector(i, "B8Y"));
        if i % 10 == 0 {
            v.push(oil(i));
        }
    }
    v
}

fn write(path: &Path, enc: Encoding, s: &[Sample], chunk: u64) {
    let mut w = TraceWriter::with_chunk_size(path, enc, chunk).unwrap();
    for x in s {
        w.write(x).unwrap();
    }
    w.finish().unwrap();
}

fn read_all(paths: &[PathBuf]) -> (Vec<Sample>, Vec<String>, spiralwatch::io::trace::SkipReport) {
    let mut r = TraceReader::open(paths).unwrap();
    let mut ok = Vec::new();
    let mut bad = Vec::new();
    while let Some(item) = r.next_item() {
        match item {
            Ok(s) => ok.push(s),
            Err(e) => bad.push(e.to_string()),
        }
    }
    (ok, bad, r.report())
}

/// NaN != NaN: compare through the JSON form (NaN flow -> null).
fn same(a: &[Sample], b: &[Sample]) -> bool {
    serde_json::to_string(a).unwrap() == serde_json::to_string(b).unwrap()
}

#[test]
fn both_encodings_round_trip_to_the_same_samples() {
    let dir = tempfile::tempdir().unwrap();
    let input = samples(500);
    let mut got = Vec::new();
    for enc in [Encoding::Cdr, Encoding::Json] {
        let p = dir.path().join(format!("{enc:?}.mcap"));
        write(&p, enc, &input, 1 << 20);
        let (ok, bad, report) = read_all(std::slice::from_ref(&p));
        assert!(bad.is_empty(), "{bad:?}");
        assert!(report.is_clean(), "{report}");
        assert_eq!(report.samples(), input.len() as u64);
        got.push(ok);
    }
    assert!(same(&got[0], &input));
    assert!(same(&got[0], &got[1]));
}

#[test]
fn writer_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let input = samples(200);
    let a = dir.path().join("a.mcap");
    let b = dir.path().join("b.mcap");
    write(&a, Encoding::Cdr, &input, 4096);
    write(&b, Encoding::Cdr, &input, 4096);
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
}

#[test]
fn several_files_merge_in_stamp_order_and_jitter_is_reordered() {
    let dir = tempfile::tempdir().unwrap();
    let evens: Vec<Sample> = (0..300).step_by(2).map(|i| vector(i, "B8X")).collect();
    // Odd stamps with pairs swapped: jitter the reorder window must undo.
    let mut odds: Vec<Sample> = (1..300).step_by(2).map(|i| vector(i, "B9X")).collect();
    for pair in odds.chunks_mut(2) {
        pair.reverse();
    }
    let a = dir.path().join("a.mcap");
    let b = dir.path().join("b.mcap");
    write(&a, Encoding::Cdr, &evens, 2048);
    write(&b, Encoding::Json, &odds, 2048);
    let (ok, bad, report) = read_all(&[a, b]);
    assert!(bad.is_empty());
    assert_eq!(ok.len(), 300);
    let stamps: Vec<i64> = ok.iter().map(|s| s.stamp_ns()).collect();
    assert!(stamps.windows(2).all(|w| w[0] < w[1]), "not in time order");
    assert_eq!(report.files.iter().map(|f| f.late).sum::<u64>(), 0);
}

#[test]
fn files_read_ahead_give_the_items_and_reports_of_files_read_in_line() {
    // Four files overlapping in time, larger than the reorder window and the batches
    // the reading threads hand over: in-order data, jitter beyond the reorder window
    // (late samples), a file of broken samples and a truncated file.
    let dir = tempfile::tempdir().unwrap();
    let n = 9000;
    let a: Vec<Sample> = (0..n).map(|i| vector(3 * i, "B8X")).collect();
    let mut b: Vec<Sample> = (0..n).map(|i| vector(3 * i + 1, "B9X")).collect();
    // A block moved 6000 places on: later than the 4096 samples the window puts back.
    let block: Vec<Sample> = b.drain(100..140).collect();
    b.splice(6100..6100, block);
    let mut c: Vec<Sample> = (0..n).map(|i| vector(3 * i + 2, "B7X")).collect();
    for (k, s) in c.iter_mut().enumerate() {
        if k % 101 == 0
            && let Sample::Vector(v) = s
        {
            v.amplitude_um_pp = f64::NAN;
        }
    }
    let d: Vec<Sample> = (0..n).map(|i| vector(3 * i, "B6X")).collect();
    let paths: Vec<PathBuf> = ["a", "b", "c", "d"]
        .iter()
        .map(|f| dir.path().join(format!("{f}.mcap")))
        .collect();
    write(&paths[0], Encoding::Cdr, &a, 16 << 10);
    write(&paths[1], Encoding::Json, &b, 16 << 10);
    write(&paths[2], Encoding::Cdr, &c, 16 << 10);
    write(&paths[3], Encoding::Cdr, &d, 16 << 10);
    let bytes = std::fs::read(&paths[3]).unwrap();
    std::fs::write(&paths[3], &bytes[..bytes.len() * 2 / 3]).unwrap();

    let read = |ahead: bool| {
        let mut r = TraceReader::open(&paths).unwrap();
        r.set_read_ahead(ahead);
        let mut items = Vec::new();
        let mut bytes_seen = 0;
        while let Some(item) = r.next_item() {
            items.push(format!("{item:?}"));
            bytes_seen = bytes_seen.max(r.bytes_read());
        }
        assert_eq!(r.files_open(), 0, "every file closed at the end");
        (items, r.report(), r.bytes_read(), bytes_seen)
    };
    let (items_inline, report_inline, bytes_inline, _) = read(false);
    let (items_ahead, report_ahead, bytes_ahead, seen_ahead) = read(true);
    assert!(
        report_inline.files.iter().map(|f| f.late).sum::<u64>() > 0,
        "the test has late samples: {report_inline}"
    );
    assert!(
        !report_inline.files[3].complete,
        "the test has a truncated file: {report_inline}"
    );
    assert!(
        items_inline.iter().any(|i| i.starts_with("Err")),
        "and rejections"
    );
    assert_eq!(items_ahead.len(), items_inline.len());
    assert!(
        items_ahead == items_inline,
        "read ahead, the items or their order differ"
    );
    assert_eq!(report_ahead, report_inline);
    assert_eq!(bytes_ahead, bytes_inline);
    assert!(seen_ahead > 0 && seen_ahead <= bytes_ahead);
}

/// Walks the top-level records: (opcode, offset of the record, length of its body).
fn records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((op, at, len));
        at += 9 + len;
    }
    out
}

#[test]
fn truncated_trace_is_read_up_to_the_cut_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let input = samples(3000);
    for enc in [Encoding::Cdr, Encoding::Json] {
        let full = dir.path().join("full.mcap");
        write(&full, enc, &input, 16 * 1024);
        let bytes = std::fs::read(&full).unwrap();
        let chunks: Vec<_> = records(&bytes)
            .into_iter()
            .filter(|r| r.0 == 0x06)
            .collect();
        assert!(chunks.len() > 4, "test needs several chunks");
        // Cut in the middle of the 4th chunk: the first three are whole. (A 16 KiB
        // chunk is one zstd block, so nothing of the cut chunk itself can be decoded.)
        let (_, off, len) = chunks[3];
        let cut = off + 9 + len / 2;
        let p = dir.path().join("cut.mcap");
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let (ok, bad, report) = read_all(std::slice::from_ref(&p));
        assert!(bad.is_empty(), "{bad:?}");
        let f = &report.files[0];
        assert!(!f.complete);
        assert!(report.to_string().contains("truncated"), "{report}");
        // Everything returned is a prefix of the input, and it covers the whole chunks.
        assert!(same(&ok, &input[..ok.len()]), "{enc:?}");
        // All of the three whole chunks came through (chunk header: start, end time).
        let (_, off3, _) = chunks[2];
        let end3 = u64::from_le_bytes(bytes[off3 + 17..off3 + 25].try_into().unwrap()) as i64;
        let before = input.iter().filter(|s| s.stamp_ns() < end3).count();
        assert!(ok.len() >= before, "{} < {before}: {report}", ok.len());
        assert!(ok.len() < input.len());
        // Cutting anywhere (every 331st byte) never panics and never invents samples.
        for cut in (8..bytes.len()).step_by(331) {
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let (ok, _, _) = read_all(std::slice::from_ref(&p));
            assert!(same(&ok, &input[..ok.len()]), "cut at {cut}");
        }
    }
}

/// A recorder killed mid-chunk: the complete zstd blocks of the unfinished chunk are
/// recovered, not only the chunks before it.
#[test]
fn messages_of_an_unfinished_chunk_are_salvaged() {
    let dir = tempfile::tempdir().unwrap();
    let input = samples(8000);
    let full = dir.path().join("one_chunk.mcap");
    write(&full, Encoding::Cdr, &input, 8 << 20);
    let bytes = std::fs::read(&full).unwrap();
    let chunks: Vec<_> = records(&bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .collect();
    assert_eq!(chunks.len(), 1);
    let (_, off, len) = chunks[0];
    let p = dir.path().join("cut.mcap");
    std::fs::write(&p, &bytes[..off + 9 + len * 3 / 4]).unwrap();
    let (ok, bad, report) = read_all(std::slice::from_ref(&p));
    assert!(bad.is_empty());
    let f = &report.files[0];
    assert!(f.salvaged_messages > 0, "{report}");
    assert_eq!(ok.len() as u64, f.salvaged_messages);
    assert!(same(&ok, &input[..ok.len()]));
    assert!(
        report.to_string().contains("messages recovered"),
        "{report}"
    );
}

#[test]
fn corrupted_chunk_is_skipped_and_the_rest_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let input = samples(3000);
    let full = dir.path().join("full.mcap");
    write(&full, Encoding::Cdr, &input, 16 * 1024);
    let mut bytes = std::fs::read(&full).unwrap();
    let chunks: Vec<_> = records(&bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .collect();
    let (_, off, len) = chunks[2];
    bytes[off + 9 + len - 20] ^= 0x5a; // inside the compressed data of chunk 3
    let p = dir.path().join("bad.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let (ok, _, report) = read_all(std::slice::from_ref(&p));
    let f = &report.files[0];
    assert_eq!(f.chunks_skipped, 1, "{report}");
    assert!(report.to_string().contains("damaged chunk"), "{report}");
    // Samples after the damaged chunk are still there.
    let last_in = input.last().unwrap().stamp_ns();
    assert_eq!(ok.last().unwrap().stamp_ns(), last_in);
    assert!(ok.len() < input.len() && ok.len() > input.len() / 2);
    // Never anything that was not written.
    let all: std::collections::HashSet<String> = input
        .iter()
        .map(|s| serde_json::to_string(s).unwrap())
        .collect();
    assert!(
        ok.iter()
            .all(|s| all.contains(&serde_json::to_string(s).unwrap()))
    );

    // Not MCAP at all: one clear sentence.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"timestamp,machine\n").unwrap();
    let e = TraceReader::open(std::slice::from_ref(&junk))
        .err()
        .unwrap();
    assert!(e.to_string().contains("is not an MCAP file"), "{e}");
    assert!(e.bad_input);
}

/// A file as other tools write them: extra channels, no QoS metadata, a schema that does
/// not match ours, a JSON key that contradicts its payload, malformed payloads.
#[test]
fn foreign_channels_are_skipped_with_reasons_and_bad_messages_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("foreign.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(file)
        .unwrap();
    let none = BTreeMap::new();
    let vs = w
        .add_schema(
            "spiral_msgs/msg/Vector1X",
            "ros2msg",
            schema::ros2msg_schema(MessageKind::Vector1X).as_bytes(),
        )
        .unwrap();
    let good = w.add_channel(vs, "/spiral/vector1x", "cdr", &none).unwrap();
    let tf = w
        .add_schema(
            "tf2_msgs/msg/TFMessage",
            "ros2msg",
            b"geometry_msgs/TransformStamped[] transforms\n",
        )
        .unwrap();
    let tfc = w.add_channel(tf, "/tf", "cdr", &none).unwrap();
    let old = w
        .add_schema(
            "spiral_msgs/msg/Vector1X",
            "ros2msg",
            b"builtin_interfaces/Time stamp\nstring machine\nstring probe\nfloat64 amplitude_um_pp\nfloat64 phase_lag_deg\n",
        )
        .unwrap();
    let oldc = w
        .add_channel(old, "/old/spiral/vector1x", "cdr", &none)
        .unwrap();
    let js = w
        .add_channel(0, "spiral/tg1/vector1x/B8X", "json", &none)
        .unwrap();
    let mut seq = 0;
    let mut put = |w: &mut mcap::Writer<_>, ch, t: i64, data: &[u8]| {
        seq += 1;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: t as u64,
                publish_time: t as u64,
            },
            data,
        )
        .unwrap();
    };
    for i in 0..10 {
        let s = vector(i, "B8X");
        put(
            &mut w,
            good,
            s.stamp_ns(),
            &payload::encode(&s, Encoding::Cdr),
        );
        put(&mut w, tfc, s.stamp_ns(), &[0, 1, 0, 0, 0, 0, 0, 0]);
        put(
            &mut w,
            oldc,
            s.stamp_ns(),
            &payload::encode(&s, Encoding::Cdr),
        );
    }
    // JSON: one good, one contradicting its key, one not JSON, one NaN-free but negative.
    put(
        &mut w,
        js,
        T0 + 20,
        &payload::encode(&vector(20, "B8X"), Encoding::Json),
    );
    put(
        &mut w,
        js,
        T0 + 21,
        &payload::encode(&vector(21, "B9X"), Encoding::Json),
    );
    put(&mut w, js, T0 + 22, b"{\"stamp_ns\": 17, oops");
    let mut neg = vector(23, "B8X");
    if let Sample::Vector(v) = &mut neg {
        v.amplitude_um_pp = -5.0;
    }
    put(&mut w, js, T0 + 23, &payload::encode(&neg, Encoding::Json));
    // A CDR message cut short.
    put(
        &mut w,
        good,
        T0 + 30_000_000_000,
        &payload::encode(&vector(30, "B8X"), Encoding::Cdr)[..30],
    );
    w.finish().unwrap();
    drop(w);

    let (ok, bad, report) = read_all(std::slice::from_ref(&p));
    assert_eq!(ok.len(), 11, "{report}");
    assert_eq!(bad.len(), 4, "{bad:#?}");
    let text = report.to_string();
    assert!(
        text.contains("/tf skipped (type tf2_msgs/msg/TFMessage is not a spiralwatch input)"),
        "{text}"
    );
    assert!(
        text.contains(
            "/old/spiral/vector1x skipped (its spiral_msgs/msg/Vector1X definition has fields"
        ),
        "{text}"
    );
    assert!(
        bad.iter()
            .any(|b| b.contains("names tg1/B9X but its key names tg1/B8X")),
        "{bad:?}"
    );
    assert!(
        bad.iter().any(|b| b.contains("is not valid JSON")),
        "{bad:?}"
    );
    assert!(
        bad.iter()
            .any(|b| b.contains("amplitude_um_pp is -5 um pp")),
        "{bad:?}"
    );
    assert!(bad.iter().any(|b| b.contains("is cut off")), "{bad:?}");
    assert_eq!(report.rejected(), 4);
}

fn event() -> Event {
    Event {
        stamp_ns: T0 + 3_600_000_000_000,
        machine: "tg1".into(),
        level: Level::Warning,
        previous_level: Level::Watch,
        kind: EventKind::Spiral,
        probes: vec!["B8X".into(), "B8Y".into()],
        measured: Some(Measured {
            growth_rate_per_s: 1.2e-4,
            growth_rate_ci95: [0.8e-4, 1.6e-4],
            spiral_period_s: Some(5400.0),
            direction: Some(Direction::AgainstRotation),
            amplitude_um_pp: 95.0,
            fit_window_s: 3600.0,
            samples: 3600,
        }),
        predicted: vec![Predicted {
            hot_spot: "B8-journal".into(),
            alpha_per_s: 1.0e-4,
            spiral_period_s: 5000.0,
            direction: Direction::AgainstRotation,
            speed_rpm: 3000.0,
            oil_inlet_temperature_c: None,
        }],
        time_to_danger_s: Some(7200.0),
        message: "Increasing spiral on B8X, B8Y.".into(),
        annunciation: None,
        details: EventDetails {
            reason: EventReason::Level,
            spiral: Some(SpiralDetails {
                condition: Level::Warning,
                best_candidate: Some("B8-journal".into()),
                ..SpiralDetails::default()
            }),
            vector_change: None,
        },
    }
}

#[test]
fn events_are_recorded_in_both_encodings_and_replay_ignores_them() {
    let dir = tempfile::tempdir().unwrap();
    let e = event();
    let cdr = warning::encode_event(&e, Encoding::Cdr);
    assert_eq!(warning::decode_event_cdr(&cdr).unwrap(), e);
    for enc in [Encoding::Cdr, Encoding::Json] {
        let p = dir.path().join("rec.mcap");
        let mut w = TraceWriter::create(&p, enc).unwrap();
        w.write(&vector(0, "B8X")).unwrap();
        w.write_event(&e).unwrap();
        w.finish().unwrap();
        let (ok, bad, report) = read_all(std::slice::from_ref(&p));
        assert_eq!((ok.len(), bad.len()), (1, 0));
        let skipped = &report.files[0].skipped_channels;
        assert_eq!(skipped.len(), 1);
        assert_eq!(skipped[0].messages, 1);
        assert!(skipped[0].reason.contains("monitor output"));
    }
}

/// Our hand-written CDR agrees with an independent serde CDR implementation.
#[test]
fn cdr_agrees_with_the_cdr_encoding_crate() {
    #[derive(serde::Serialize)]
    struct Time {
        sec: i32,
        nanosec: u32,
    }
    #[derive(serde::Serialize)]
    struct V {
        stamp: Time,
        machine: String,
        probe: String,
        speed_rpm: f64,
        amplitude_um_pp: f64,
        phase_lag_deg: f64,
    }
    for (machine, probe) in [("tg1", "B8X"), ("unit-12", "B1Y"), ("a", "bc")] {
        let v = V {
            stamp: Time {
                sec: 1_765_584_000,
                nanosec: 250_000_000,
            },
            machine: machine.into(),
            probe: probe.into(),
            speed_rpm: 2999.5,
            amplitude_um_pp: 61.25,
            phase_lag_deg: 200.0,
        };
        let mut le = vec![0u8, 1, 0, 0];
        le.extend(cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&v).unwrap());
        let ours = Sample::Vector(Vector1X {
            stamp_ns: 1_765_584_000_250_000_000,
            machine: machine.into(),
            probe: probe.into(),
            speed_rpm: 2999.5,
            amplitude_um_pp: 61.25,
            phase_lag_deg: 200.0,
        });
        assert_eq!(payload::encode(&ours, Encoding::Cdr), le);
        let mut be = vec![0u8, 0, 0, 0];
        be.extend(cdr_encoding::to_vec::<_, byteorder::BigEndian>(&v).unwrap());
        assert_eq!(
            payload::decode(MessageKind::Vector1X, Encoding::Cdr, &be).unwrap(),
            vec![ours]
        );
    }
}

#[test]
fn csv_log_bad_rows_are_reported_by_line_and_the_rest_converted() {
    use spiralwatch::io::csv_log;
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("log.csv");
    std::fs::write(
        &csv,
        "timestamp,machine,probe,speed_rpm,amplitude_um_pp,phase_lag_deg,note\n\
         2025-12-13T00:00:00Z,tg1,B8X,3000,48.2,131.5,ok\n\
         1765584001.5,tg1,B8X,3000,48.3,132,ok\n\
         1765584002,tg1,B8X,3000,-4,132,negative\n\
         yesterday,tg1,B8X,3000,48,132,bad time\n\
         1765584003,tg1,,3000,48,132,empty probe\n\
         1765584004,tg1,B8X,3000,abc,132,not a number\n\
         1765584005,tg1,B8X\n\
         1765584006,tg1,B8Y,3000,49,-20,ok\n",
    )
    .unwrap();
    let out = dir.path().join("log.mcap");
    let sum = csv_log::import(&csv, &out, Encoding::Json).unwrap();
    assert_eq!((sum.rows, sum.written, sum.skipped), (8, 3, 5));
    let lines: Vec<u64> = sum.bad_rows.iter().map(|b| b.line).collect();
    assert_eq!(lines, vec![4, 5, 6, 7, 8]);
    assert!(sum.bad_rows[0].reason.contains("amplitude_um_pp is -4"));
    assert!(sum.bad_rows[1].reason.contains("\"yesterday\""));
    let (ok, bad, _) = read_all(&[out]);
    assert!(bad.is_empty());
    assert_eq!(ok.len(), 3);
    let Sample::Vector(last) = &ok[2] else {
        panic!()
    };
    assert_eq!((last.probe.as_str(), last.phase_lag_deg), ("B8Y", 340.0));
    assert_eq!(ok[1].stamp_ns(), 1_765_584_001_500_000_000);

    std::fs::write(&csv, "time,machine\n1,tg1\n").unwrap();
    let e = csv_log::import(&csv, &dir.path().join("x.mcap"), Encoding::Cdr)
        .err()
        .unwrap();
    assert!(e.to_string().contains("has no column \"timestamp\""), "{e}");
}

/// The trace written by Python's mcap-ros2-support (scripts/write_interop_trace.py).
#[test]
fn trace_written_by_mcap_ros2_support_is_read() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("replay/interop_mcap_ros2.mcap");
    let (ok, bad, report) = read_all(&[p]);
    assert!(bad.is_empty(), "{bad:?}");
    let vectors = ok.iter().filter(|s| matches!(s, Sample::Vector(_))).count();
    let oils = ok.len() - vectors;
    assert_eq!((vectors, oils), (2 * 1441, 241), "{report}");
    let f = &report.files[0];
    assert_eq!(f.skipped_channels.len(), 1, "{report}");
    assert_eq!(f.skipped_channels[0].topic, "/operator_notes");
    assert_eq!(f.skipped_channels[0].messages, 5);
    // Sample time is the stamp, not the log time (3 ms later).
    assert_eq!(ok[0].stamp_ns(), T0);
    let Sample::Oil(o) = ok.iter().find(|s| matches!(s, Sample::Oil(_))).unwrap() else {
        unreachable!()
    };
    assert!(o.flow_l_min.is_nan());
}

mod fuzz {
    //! Decoders never panic or hang on hostile input (SPEC.md reliability targets).
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        #[test]
        fn payload_decoders_take_any_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            for kind in [MessageKind::Vector1X, MessageKind::OilState] {
                for enc in [Encoding::Json, Encoding::Cdr] {
                    let _ = payload::decode(kind, enc, &bytes);
                }
            }
        }

        #[test]
        fn json_decoder_takes_mutated_messages(
            pos in 0usize..120, byte in any::<u8>(), cut in 0usize..130
        ) {
            let mut b = payload::encode(&vector(3, "B8X"), Encoding::Json);
            let p = pos % b.len();
            b[p] = byte;
            b.truncate(cut.min(b.len()));
            let _ = payload::decode(MessageKind::Vector1X, Encoding::Json, &b);
            let mut c = payload::encode(&vector(3, "B8X"), Encoding::Cdr);
            let p = pos % c.len();
            c[p] = byte;
            let _ = payload::decode(MessageKind::Vector1X, Encoding::Cdr, &c);
        }
    }

    #[test]
    fn trace_reader_survives_random_damage() {
        let dir = tempfile::tempdir().unwrap();
        let input = samples(600);
        let full = dir.path().join("full.mcap");
        write(&full, Encoding::Json, &input, 4096);
        let bytes = std::fs::read(&full).unwrap();
        let p = dir.path().join("bad.mcap");
        let mut state = 0x2545f4914f6cdd1du64;
        for _ in 0..200 {
            let mut b = bytes.clone();
            for _ in 0..4 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let i = 8 + (state as usize) % (b.len() - 8);
                b[i] = (state >> 32) as u8;
            }
            std::fs::write(&p, &b).unwrap();
            let (ok, _, _) = read_all(std::slice::from_ref(&p));
            assert!(ok.len() <= input.len() + 1);
        }
    }
}
