//! Fuzzing (issue 11 item 7, issue 24) with proptest: the JSON and CDR payload decoders,
//! the decoders of both ROS 2 backends (a DDS reader's sample as RustDDS hands it over;
//! an rmw_zenoh sample's key, attachment and payload; the DiagnosticArray and
//! SpiralWarning messages), the MCAP reader, the daemon config loader, the state file
//! decoder and the journal's record reader get arbitrary bytes and mutations of a seed corpus taken from `replay/` (the
//! samples of every trace there, as JSON and CDR payloads; the traces themselves; the
//! shipped configs; a state file and a journal of a Monitor fed a replay/ trace). The property is the one a
//! hostile peer or a damaged file tests: no panic, no hang, and what is accepted is
//! within the documented bounds.
//!
//! The cases per target are bounded for CI (`SPIRALWATCH_FUZZ_CASES`, default 64); a
//! long run is `SPIRALWATCH_FUZZ_CASES=20000 cargo test --test fuzz` (README "Limits and
//! failure behaviour" gives its figures). cargo-fuzz/libFuzzer is not used: it needs the
//! nightly toolchain and a sanitizer build of every dependency (zenoh included), which
//! this project's CI machine cannot afford.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use proptest::prelude::*;
use spiralwatch::daemon::{DaemonConfig, Overrides};
use spiralwatch::io::payload::{self, Encoding, MessageKind};
use spiralwatch::io::trace::TraceReader;

fn cases() -> u32 {
    std::env::var("SPIRALWATCH_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64)
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn traces() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("replay"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    v.sort();
    v
}

/// Payload seeds: the first samples of every trace in replay/, encoded both ways, with
/// their kind.
fn payload_seeds() -> &'static [(MessageKind, Encoding, Vec<u8>)] {
    static SEEDS: OnceLock<Vec<(MessageKind, Encoding, Vec<u8>)>> = OnceLock::new();
    SEEDS.get_or_init(|| {
        let mut out = Vec::new();
        for t in traces() {
            let r = TraceReader::open(&[t]).unwrap();
            for s in r.flatten().take(40) {
                let kind = match s {
                    spiralwatch::sample::Sample::Vector(_) => MessageKind::Vector1X,
                    spiralwatch::sample::Sample::Oil(_) => MessageKind::OilState,
                };
                for enc in [Encoding::Json, Encoding::Cdr] {
                    out.push((kind, enc, payload::encode(&s, enc)));
                }
            }
        }
        assert!(out.len() > 100, "seed corpus of {} payloads", out.len());
        out
    })
}

/// The start of every trace (first 64 KiB: header, schemas, channels and the first
/// chunk or part of it) as MCAP seeds; small enough to read thousands of times.
fn trace_seeds() -> &'static [Vec<u8>] {
    static SEEDS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    SEEDS.get_or_init(|| {
        traces()
            .iter()
            .map(|p| {
                let b = std::fs::read(p).unwrap();
                b[..b.len().min(64 * 1024)].to_vec()
            })
            .collect()
    })
}

fn config_seeds() -> Vec<String> {
    let mut v = Vec::new();
    for f in ["config/spiralwatch.toml", "config/demo.toml"] {
        v.push(std::fs::read_to_string(root().join(f)).unwrap());
    }
    let machine = std::fs::read_to_string(root().join("config/machines/tg9.toml")).unwrap();
    v.push("allow_no_machines = true\n[[machines]]\ninline = { machine = \"m\", rotation = \"h_to_v\", speed_class_rpm = 3000, probes = [{ id = \"P\", bearing = \"B1\", angle_deg = 45 }] }\n".to_string());
    v.push(machine);
    v
}

/// A mutation of `seed`: byte flips, a cut, a splice of random bytes.
fn mutate(
    seed: &[u8],
    flips: &[(usize, u8)],
    cut: Option<usize>,
    insert: &(usize, Vec<u8>),
) -> Vec<u8> {
    let mut b = seed.to_vec();
    for &(at, x) in flips {
        if !b.is_empty() {
            let i = at % b.len();
            b[i] ^= x;
        }
    }
    if let Some(c) = cut
        && !b.is_empty()
    {
        b.truncate(c % (b.len() + 1));
    }
    let at = if b.is_empty() {
        0
    } else {
        insert.0 % (b.len() + 1)
    };
    b.splice(at..at, insert.1.iter().copied());
    b
}

/// Byte flips, an optional truncation point and an insertion.
type Mutation = (Vec<(usize, u8)>, Option<usize>, (usize, Vec<u8>));

fn mutation() -> impl Strategy<Value = Mutation> {
    (
        prop::collection::vec((any::<usize>(), 1u8..), 0..8),
        prop::option::weighted(0.3, any::<usize>()),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 0..16)),
    )
}

/// State-file and journal seeds: a real Monitor's state after the first 2000 samples of
/// the first trace in replay/, as a state file; and those samples as journal records.
fn state_seeds() -> &'static (Vec<u8>, Vec<u8>) {
    use spiralwatch::daemon::{journal, state_format};
    static SEEDS: OnceLock<(Vec<u8>, Vec<u8>)> = OnceLock::new();
    SEEDS.get_or_init(|| {
        let cfg = DaemonConfig::embedded(&Overrides::default()).unwrap();
        let preds = spiralwatch::config::load_predictors(&cfg).unwrap();
        let mut mon = spiralwatch::monitor::Monitor::new(cfg.monitor.clone(), preds);
        let samples: Vec<_> = TraceReader::open(&traces()[..1])
            .unwrap()
            .flatten()
            .take(2000)
            .collect();
        let mut ev = Vec::new();
        for s in &samples {
            mon.ingest(s, &mut ev);
        }
        let file = state_format::encode(&state_format::Body {
            written_unix_ns: 1_765_584_000_000_000_000,
            journal: Some(journal::JournalMark { id: 9, seq: 4 }),
            monitor: mon.snapshot(),
        })
        .unwrap();
        let mut records = Vec::new();
        for c in samples.chunks(300) {
            records.extend(journal::encode_record(c));
        }
        (file, records)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    /// The state file decoder on mutated state files and random bytes: every mutation
    /// that changes a byte is refused with a clause (the CRC-32 catches what the header
    /// does not), never a panic; what is accepted restores into a Monitor.
    #[test]
    fn the_state_file_decoder_takes_any_bytes(
        (flips, cut, ins) in mutation(),
        noise in prop::collection::vec(any::<u8>(), 0..512),
    ) {
        use spiralwatch::daemon::state_format;
        let (seed, _) = state_seeds();
        let bytes = mutate(seed, &flips, cut, &ins);
        match state_format::decode(&bytes) {
            Ok(body) => {
                // Accepted only when unchanged (or changed back by a second flip).
                prop_assert_eq!(&bytes, seed);
                let cfg = DaemonConfig::embedded(&Overrides::default()).unwrap();
                let preds = spiralwatch::config::load_predictors(&cfg).unwrap();
                prop_assert!(spiralwatch::monitor::Monitor::restore(cfg.monitor.clone(), preds, body.monitor).is_ok());
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        prop_assert!(state_format::decode(&noise).is_err());
    }

    /// The journal's record reader on mutated records: it hands back whole, checked
    /// batches and stops at the first damaged one, never a panic.
    #[test]
    fn the_journal_reader_takes_any_bytes((flips, cut, ins) in mutation()) {
        use spiralwatch::daemon::journal;
        let (_, seed) = state_seeds();
        let bytes = mutate(seed, &flips, cut, &ins);
        let mut r = bytes.as_slice();
        let mut n = 0usize;
        while let Ok(Some(batch)) = journal::read_record(&mut r) {
            prop_assert!(batch.len() <= journal::RECORD_SAMPLES);
            n += batch.len();
        }
        prop_assert!(n <= 2000 + 16);
    }

    /// The JSON and CDR decoders on mutated seeds and on plain random bytes: Ok with
    /// valid samples or Err with a category, never a panic.
    #[test]
    fn payload_decoders_take_any_bytes(
        pick in any::<usize>(),
        (flips, cut, ins) in mutation(),
        noise in prop::collection::vec(any::<u8>(), 0..256),
    ) {
        let seeds = payload_seeds();
        let (kind, enc, seed) = &seeds[pick % seeds.len()];
        for bytes in [mutate(seed, &flips, cut, &ins), noise.clone()] {
            for e in [*enc, Encoding::Json, Encoding::Cdr] {
                match payload::decode(*kind, e, &bytes) {
                    Ok(samples) => {
                        for s in samples {
                            prop_assert!(s.machine().len() <= payload::MAX_ID_BYTES);
                        }
                    }
                    Err(err) => {
                        prop_assert!(!err.kind.as_str().is_empty());
                        prop_assert!(one_sentence(&err.to_string()), "{}", err);
                    }
                }
            }
        }
    }

    /// The MCAP reader on mutated trace starts: it opens or refuses the file with a
    /// sentence, and reading ends (every item accounted for in the report).
    #[test]
    fn the_mcap_reader_takes_any_file((flips, cut, ins) in mutation(), pick in any::<usize>()) {
        let seeds = trace_seeds();
        let bytes = mutate(&seeds[pick % seeds.len()], &flips, cut, &ins);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.mcap");
        std::fs::write(&p, &bytes).unwrap();
        match TraceReader::open(&[p]) {
            Ok(mut r) => {
                let (mut ok, mut bad) = (0u64, 0u64);
                while let Some(item) = r.next_item() {
                    match item {
                        Ok(_) => ok += 1,
                        Err(_) => bad += 1,
                    }
                }
                let rep = r.report();
                prop_assert_eq!(rep.samples(), ok);
                prop_assert_eq!(rep.rejected(), bad);
            }
            Err(e) => prop_assert!(e.to_string().starts_with("trace ")),
        }
    }

    /// The daemon config loader on mutated configs: refused with one sentence, or
    /// accepted with every period, queue and size inside its bounds (so nothing the
    /// checker accepts can panic at start).
    #[test]
    fn the_config_loader_takes_any_text((flips, cut, ins) in mutation(), pick in any::<usize>()) {
        let seeds = config_seeds();
        let seed = &seeds[pick % seeds.len()];
        let bytes = mutate(seed.as_bytes(), &flips, cut, &ins);
        let text = String::from_utf8_lossy(&bytes);
        let base = root().join("config");
        match DaemonConfig::parse(&text, "fuzz.toml", &base, &Overrides::default()) {
            Ok(c) => {
                use spiralwatch::config as dc;
                let inside = |v: f64, (lo, hi): (f64, f64)| v.is_finite() && v >= lo && v <= hi;
                prop_assert!(inside(c.tick_period_s, dc::TICK_PERIOD_S));
                prop_assert!(inside(c.status_period_s, dc::STATUS_PERIOD_S));
                prop_assert!(inside(c.snapshot_period_s, dc::SNAPSHOT_PERIOD_S));
                prop_assert!((1..=dc::OUTPUT_QUEUE.1 as usize).contains(&c.output_queue));
                prop_assert!(c.max_payload_bytes as u64 <= dc::MAX_PAYLOAD_BYTES.1);
                if let Some(r) = &c.recorder {
                    prop_assert!(inside(r.rotate_s, dc::ROTATE_S));
                    prop_assert!(r.queue as u64 <= dc::RECORDER_QUEUE.1);
                }
                prop_assert!(!c.monitor.machines.is_empty() || c.allow_no_machines);
                // What start builds from them does not panic.
                let _ = std::time::Duration::from_secs_f64(c.tick_period_s);
                let _ = std::time::Duration::from_secs_f64(c.snapshot_period_s);
            }
            Err(e) => {
                prop_assert!(e.to_string().contains(".toml"), "{}", e);
                prop_assert!(!e.to_string().trim_end().contains('\n'), "{}", e);
            }
        }
    }
}

/// A rejection's sentence: one clause, not empty, on one line.
fn one_sentence(detail: &str) -> bool {
    !detail.trim().is_empty() && !detail.contains('\n')
}

/// The CDR seeds (the Vector1X and OilState messages of replay/, with their kind).
fn cdr_seeds() -> Vec<(MessageKind, &'static [u8])> {
    payload_seeds()
        .iter()
        .filter(|(_, e, _)| *e == Encoding::Cdr)
        .map(|(k, _, b)| (*k, b.as_slice()))
        .collect()
}

/// Output message seeds: a DiagnosticArray and the SpiralWarning of a data_quality
/// event (what the daemon writes and any ROS 2 peer may read back).
fn output_seeds() -> &'static (Vec<u8>, Vec<u8>) {
    use spiralwatch::daemon::ros2::msgs::{DiagnosticArray, DiagnosticStatus};
    static SEEDS: OnceLock<(Vec<u8>, Vec<u8>)> = OnceLock::new();
    SEEDS.get_or_init(|| {
        let diag = DiagnosticArray {
            stamp_ns: 1_765_584_000_123_456_789,
            frame_id: String::new(),
            status: vec![DiagnosticStatus {
                level: 1,
                name: "spiralwatch: tg1".into(),
                message: "watch".into(),
                hardware_id: "tg1".into(),
                values: vec![
                    ("level".into(), "watch".into()),
                    ("trend".into(), "noise".into()),
                ],
            }],
        }
        .encode();
        let cfg = DaemonConfig::embedded(&Overrides::default()).unwrap();
        let preds = spiralwatch::config::load_predictors(&cfg).unwrap();
        let mut mon = spiralwatch::monitor::Monitor::new(cfg.monitor.clone(), preds);
        let mut ev = Vec::new();
        let machine = cfg.monitor.machines[0].machine.clone();
        mon.reject(
            1_765_584_000_000_000_000,
            Some(&machine),
            Some("B8X"),
            spiralwatch::monitor::RejectReason::Malformed,
            "not a message",
            &mut ev,
        );
        let warning = spiralwatch::io::warning::encode_event(&ev[0], Encoding::Cdr);
        (diag, warning)
    })
}

/// Every sample a decoder hands over is within the documented bounds.
fn valid(samples: &[spiralwatch::sample::Sample]) -> bool {
    samples
        .iter()
        .all(|s| s.machine().len() <= payload::MAX_ID_BYTES && !s.machine().is_empty())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    /// The DDS backend's decoders as a reader runs them: RustDDS hands the sample body
    /// without its 4-byte encapsulation header and the representation it announced; the
    /// [`RawDecoder`] copies it (or refuses to, over the limit) and `decode_sample`
    /// makes the samples or a typed rejection with one sentence. Never a panic; an
    /// unchanged message still decodes to the samples it carries.
    #[test]
    fn the_dds_decoders_take_any_sample(
        pick in any::<usize>(),
        rep in any::<usize>(),
        (flips, cut, ins) in mutation(),
        small in 0usize..96,
        noise in prop::collection::vec(any::<u8>(), 0..256),
    ) {
        use ros2_client::dds::rustdds::no_key::Decode;
        use spiralwatch::daemon::ros2::dds::{ACCEPTED, RawDecoder, decode_sample};
        use spiralwatch::daemon::transport::Inbound;
        let seeds = cdr_seeds();
        let (kind, seed) = seeds[pick % seeds.len()];
        let body = &seed[4..];
        let run = |bytes: &[u8], max: usize, enc| {
            let o = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
            let d = RawDecoder { max, oversized: Some(o.clone()) };
            let Ok(raw) = d.decode_bytes(bytes, enc);
            decode_sample(kind, raw, o.load(std::sync::atomic::Ordering::Relaxed), max)
        };
        // Unchanged, as the seed's own representation (CDR little endian).
        match run(body, 1 << 20, ACCEPTED[0]) {
            Inbound::Samples(v) => {
                // Compared as text: an OilState may carry NaN for an unmeasured flow.
                prop_assert_eq!(format!("{v:?}"), format!("{:?}", payload::decode(kind, Encoding::Cdr, seed).unwrap()));
            }
            other => prop_assert!(false, "a valid message refused: {:?}", other),
        }
        let mutated = mutate(body, &flips, cut, &ins);
        for bytes in [mutated.as_slice(), noise.as_slice()] {
            for max in [1usize << 20, small] {
                let enc = ACCEPTED[rep % ACCEPTED.len()];
                match run(bytes, max, enc) {
                    Inbound::Samples(v) => {
                        prop_assert!(bytes.len() + 4 <= max);
                        prop_assert!(valid(&v), "{:?}", v);
                    }
                    Inbound::Rejected(r) => {
                        prop_assert!(one_sentence(&r.detail), "{:?}", r);
                        if bytes.len() + 4 > max {
                            prop_assert_eq!(r.reason, spiralwatch::monitor::RejectReason::TooLarge);
                        }
                    }
                    other => prop_assert!(false, "not a sample: {:?}", other),
                }
            }
        }
    }

    /// The rmw_zenoh backend's intake of one sample: its key, its 33-byte attachment and
    /// its payload, each mutated (and random attachments). Never a panic: the samples,
    /// or a typed rejection with one sentence; an unchanged sample still decodes, and the
    /// loss counter only counts jumps of a well-formed attachment.
    #[test]
    fn the_rmw_zenoh_intake_takes_any_key_attachment_and_payload(
        pick in any::<usize>(),
        (flips, cut, ins) in mutation(),
        (kflips, kcut, kins) in mutation(),
        (aflips, acut, ains) in mutation(),
        sn in any::<i64>(),
        noise in prop::collection::vec(any::<u8>(), 0..64),
    ) {
        use spiralwatch::daemon::ros2::msgs;
        use spiralwatch::daemon::ros2::rmw_zenoh::{Attachment, RmwIntake, data_key};
        use spiralwatch::daemon::transport::{Inbound, ShellCounters};
        let seeds = cdr_seeds();
        let (kind, seed) = seeds[pick % seeds.len()];
        let key = data_key(0, "/", &msgs::input_topic(kind));
        let att = Attachment { sequence_number: 1, source_timestamp_ns: 0, gid: [5; 16] }.encode();
        let c = ShellCounters::default();
        let mut intake = RmwIntake::new(kind, "/", 1 << 20);
        match intake.take(&key, seed, Some(&att), &c) {
            Inbound::Samples(v) => {
                // Compared as text: an OilState may carry NaN for an unmeasured flow.
                prop_assert_eq!(format!("{v:?}"), format!("{:?}", payload::decode(kind, Encoding::Cdr, seed).unwrap()));
            }
            other => prop_assert!(false, "a valid sample refused: {:?}", other),
        }
        let lost = |c: &ShellCounters| c.inputs_lost.load(std::sync::atomic::Ordering::Relaxed);
        let mkey = String::from_utf8_lossy(&mutate(key.as_bytes(), &kflips, kcut, &kins)).into_owned();
        let matt = mutate(&att, &aflips, acut, &ains);
        let mpay = mutate(seed, &flips, cut, &ins);
        let sn_att = Attachment { sequence_number: sn, source_timestamp_ns: sn, gid: [6; 16] }.encode();
        for (k, a, p) in [
            (key.as_str(), Some(matt.as_slice()), seed),
            (key.as_str(), Some(noise.as_slice()), seed),
            (key.as_str(), Some(&att[..]), mpay.as_slice()),
            (key.as_str(), None, noise.as_slice()),
            (mkey.as_str(), Some(&att[..]), seed),
            (mkey.as_str(), Some(sn_att.as_slice()), mpay.as_slice()),
        ] {
            let before = lost(&c);
            match intake.take(k, p, a, &c) {
                Inbound::Samples(v) => prop_assert!(valid(&v), "{:?}", v),
                Inbound::Rejected(r) => prop_assert!(one_sentence(&r.detail), "{:?}", r),
                other => prop_assert!(false, "not a sample: {:?}", other),
            }
            if a.is_none_or(|a| Attachment::decode(a).is_err()) {
                prop_assert_eq!(lost(&c), before, "counted without an attachment");
            }
        }
    }

    /// The decoders of the output messages a ROS 2 peer reads back (DiagnosticArray,
    /// SpiralWarning) on mutations of real ones and random bytes: a typed error naming
    /// the field, never a panic; the unchanged messages decode.
    #[test]
    fn the_output_message_decoders_take_any_bytes(
        (flips, cut, ins) in mutation(),
        noise in prop::collection::vec(any::<u8>(), 0..256),
    ) {
        use spiralwatch::daemon::ros2::msgs::DiagnosticArray;
        use spiralwatch::io::warning::decode_event_cdr;
        let (diag, warning) = output_seeds();
        prop_assert!(DiagnosticArray::decode(diag).is_ok());
        prop_assert!(decode_event_cdr(warning).is_ok());
        for bytes in [mutate(diag, &flips, cut, &ins), mutate(warning, &flips, cut, &ins), noise] {
            if let Err(e) = DiagnosticArray::decode(&bytes) {
                prop_assert!(one_sentence(&e.to_string()), "{}", e);
            }
            if let Err(e) = decode_event_cdr(&bytes) {
                prop_assert!(one_sentence(&e.to_string()), "{}", e);
            }
        }
    }
}
