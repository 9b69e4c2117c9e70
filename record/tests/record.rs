//! Recording tests: a 10 s run at 1 kHz read back completely and equal, files cut anywhere
//! and a recorder killed with SIGKILL lose at most the open chunk, rotation keeps every cycle.

mod common;
#[path = "support/mcap_oracle.rs"]
mod oracle;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::{PERIOD_NS, T0_NS, fill, info};
use sea_protocol::motion::Motion;
use sea_protocol::shm::telemetry::TelemetryFrame;
use sea_record::{
    INFO_TOPIC, LOG_TOPIC, LogLevel, LogRecord, LogValue, ReadError, ReadSummary, Recorded,
    Recorder, RecorderConfig, Rotation, TELEMETRY_TOPIC, read_back, read_file,
};

// The recorder can be moved to its own thread (the daemon's recorder thread).
const _: fn() = || {
    fn send<T: Send>() {}
    send::<Recorder>();
};

/// A fresh directory for one test under cargo's per-target temporary directory.
fn test_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("sea-record")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes frames `range` of a synthetic run with `count` actuators.
fn write_frames(r: &mut Recorder, count: u32, range: std::ops::Range<u64>) {
    let mut f = TelemetryFrame::new(count);
    for seq in range {
        fill(&mut f, count, seq);
        r.write(&f).unwrap();
    }
}

/// Reads `bytes`, checking every frame against the synthetic one of its sequence number, and
/// that sequence numbers run contiguously from `first`. Returns the summary, the number of
/// frames and the info texts.
fn check(bytes: &[u8], count: u32, first: u64) -> (ReadSummary, u64, Vec<String>) {
    let mut expected = TelemetryFrame::new(count);
    let mut next = first;
    let mut infos = Vec::new();
    let summary = read_back(bytes, |m| match m {
        Recorded::Telemetry { log_time, frame } => {
            assert_eq!(frame.sequence, next, "contiguous sequence numbers");
            fill(&mut expected, count, next);
            // Exact equality: CDR carries the f64 bits unchanged.
            assert_eq!(frame, &expected, "frame {next} equals what was written");
            assert_eq!(log_time, frame.timestamp_ns, "log time = publish time");
            next += 1;
        }
        Recorded::Info { json, .. } => infos.push(json.to_owned()),
        Recorded::Log { .. } => {}
    })
    .unwrap();
    assert_eq!(summary.telemetry_messages, next - first);
    (summary, next - first, infos)
}

#[test]
fn ten_seconds_at_1khz_read_back_completely() {
    let dir = test_dir("ten_seconds");
    let path = dir.join("run.mcap");
    let count = 6;
    let mut daemon = info(count);
    let mut r = Recorder::create(RecorderConfig::new(&path), &daemon, T0_NS).unwrap();
    write_frames(&mut r, count, 0..5_000);
    // An owner changes mid-run: one more info message; an unchanged one adds none.
    daemon.owners[2] = 77;
    r.set_info(&daemon, T0_NS + 5_000 * PERIOD_NS).unwrap();
    r.set_info(&daemon, T0_NS + 5_000 * PERIOD_NS).unwrap();
    write_frames(&mut r, count, 5_000..10_000);
    let written = r.finish().unwrap();
    assert_eq!(written.frames, 10_000);
    assert_eq!(written.info_messages, 2);
    assert_eq!(written.files.as_slice(), std::slice::from_ref(&path));
    // 100 ms at 1 kHz: a chunk per 100 frames, plus the first one holding the info alone.
    assert_eq!(written.chunks, 101);

    let bytes = std::fs::read(&path).unwrap();
    let (summary, frames, infos) = check(&bytes, count, 0);
    assert_eq!(frames, 10_000, "every cycle of the 10 s present");
    assert_eq!(summary.tail_error, None, "a finished file reads to its end");
    assert_eq!(infos.len(), 2);
    assert!(
        infos[0].contains("\"name\":\"joint_5\"")
            && infos[0].contains("\"instance\":\"synthetic\"")
    );
    assert!(infos[1].contains("\"index\":2,\"name\":\"joint_2\",\"kind\":\"hydraulic_valve\",\"kind_raw\":3,\"owner_client_id\":77"));

    // The container: zstd chunks, ros2msg/CDR and jsonschema/JSON channels.
    let s = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert!(s.chunk_indexes.iter().all(|c| c.compression == "zstd"));
    assert_eq!(s.chunk_indexes.len(), 101);
    let stats = s.stats.expect("statistics");
    assert_eq!(stats.message_count, 10_002);
    let by_topic = |t: &str| s.channels.values().find(|c| c.topic == t).unwrap().clone();
    let tel = by_topic(TELEMETRY_TOPIC);
    assert_eq!(tel.message_encoding, "cdr");
    let schema = tel.schema.as_ref().unwrap();
    assert_eq!(
        (schema.name.as_str(), schema.encoding.as_str()),
        ("sea_msgs/msg/Telemetry", "ros2msg")
    );
    assert!(
        std::str::from_utf8(&schema.data)
            .unwrap()
            .contains("MSG: sea_msgs/ActuatorTelemetry\nfloat64 measured_force")
    );
    let inf = by_topic(INFO_TOPIC);
    assert_eq!(inf.message_encoding, "json");
    assert_eq!(inf.schema.as_ref().unwrap().encoding, "jsonschema");
    // The chunks are compressed: the file is well under the CDR bytes written (6 actuators:
    // 108 + 5 × 128 + 123 = 871 bytes a frame). Only 2:1 is asked for: half the f64 fields
    // here (controller values, velocities) have random-looking mantissas.
    let cdr_bytes = 10_000 * 871;
    assert!(
        bytes.len() < cdr_bytes / 2,
        "{} bytes on disk for {cdr_bytes} of CDR",
        bytes.len()
    );
}

#[test]
fn a_file_cut_anywhere_reads_up_to_its_last_complete_chunk() {
    let dir = test_dir("cut");
    let path = dir.join("cut.mcap");
    let count = 3;
    let mut config = RecorderConfig::new(&path);
    config.flush_frames = 50;
    // The info one period before frame 0, so its chunk's end time is not a frame's.
    let mut r = Recorder::create(config, &info(count), T0_NS - PERIOD_NS).unwrap();
    write_frames(&mut r, count, 0..1_000);
    r.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let s = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut ends: Vec<(u64, u64)> = s
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset + c.chunk_length, c.message_end_time))
        .collect();
    ends.sort();
    let data_end = ends.last().unwrap().0 as usize;
    let mut last = 0;
    // Cuts every 997 bytes through the data section, and at every chunk end.
    let cuts = (8..data_end)
        .step_by(997)
        .chain(ends.iter().map(|e| e.0 as usize));
    for cut in cuts {
        let (summary, frames, _) = check(&bytes[..cut], count, 0);
        // Frames in chunks that end at or before the cut (the last frame of such a chunk
        // was published at its message_end_time).
        let whole = ends
            .iter()
            .filter(|e| e.0 as usize <= cut && e.1 >= T0_NS)
            .map(|e| (e.1 - T0_NS) / PERIOD_NS + 1)
            .max()
            .unwrap_or(0);
        assert_eq!(
            frames, whole,
            "cut at {cut}: exactly the frames of the complete chunks"
        );
        assert!(
            summary.tail_error.is_some(),
            "cut at {cut}: the damage is reported"
        );
        last = frames;
    }
    assert_eq!(last, 1_000, "the last cut (the data end) holds everything");
    assert!(matches!(
        read_back(b"not an mcap file", |_| {}),
        Err(ReadError::NotMcap)
    ));
    assert!(matches!(
        read_back(&bytes[..4], |_| {}),
        Err(ReadError::NotMcap)
    ));
}

#[test]
fn each_actuator_s_motion_and_units_are_recorded_as_the_independent_reader_reads_them() {
    let dir = test_dir("units");
    let path = dir.join("units.mcap");
    let count = 3;
    let mut daemon = info(count);
    daemon.actuator_motions[0] = Motion::Linear.raw();
    daemon.actuator_motions[1] = Motion::Rotary.raw();
    // A code this recorder does not know: no units claimed.
    daemon.actuator_motions[2] = 9;
    let mut r = Recorder::create(RecorderConfig::new(&path), &daemon, T0_NS).unwrap();
    write_frames(&mut r, count, 0..20);
    // The motions change mid-run (a restarted daemon's new robot file): a new info message,
    // and the last one is what the reader reports.
    daemon.actuator_motions[0] = Motion::Rotary.raw();
    r.set_info(&daemon, T0_NS + 20 * PERIOD_NS).unwrap();
    write_frames(&mut r, count, 20..40);
    assert_eq!(r.finish().unwrap().info_messages, 2);
    assert_eq!(
        oracle::units(&path),
        [
            "0 joint_0 rotary effort=N·m displacement=rad velocity=rad/s stiffness=N·m/rad",
            "1 joint_1 rotary effort=N·m displacement=rad velocity=rad/s stiffness=N·m/rad",
            "2 joint_2 unknown effort=- displacement=- velocity=- stiffness=-",
        ]
    );
    let (_, frames, infos) = check(&std::fs::read(&path).unwrap(), count, 0);
    assert_eq!((frames, infos.len()), (40, 2));
    assert!(
        infos[0].contains(
            "\"index\":0,\"name\":\"joint_0\",\"kind\":\"em_torque\",\"kind_raw\":1,\
             \"owner_client_id\":0,\"owner_pid\":0,\"motion\":\"linear\",\"motion_raw\":1,\
             \"units\":{\"effort_name\":\"force\",\"effort\":\"N\",\"displacement\":\"m\""
        ),
        "{}",
        infos[0]
    );
}

#[test]
fn an_idle_recorder_flushes_its_chunk_once_due() {
    let dir = test_dir("idle");
    let path = dir.join("idle.mcap");
    let mut r = Recorder::create(RecorderConfig::new(&path), &info(2), T0_NS).unwrap();
    write_frames(&mut r, 2, 0..10);
    let last = T0_NS + 9 * PERIOD_NS;
    // The copy of the file at this moment is what a crash would leave: the info only.
    let (_, frames, infos) = check(&std::fs::read(&path).unwrap(), 2, 0);
    assert_eq!((frames, infos.len()), (0, 1));
    // The chunk's first frame is at T0: due 100 ms later, not before.
    assert!(!r.flush_if_due(T0_NS + 99_999_999).unwrap());
    assert!(r.flush_if_due(last + 100 * PERIOD_NS).unwrap());
    assert!(
        !r.flush_if_due(last + 200 * PERIOD_NS).unwrap(),
        "nothing left to flush"
    );
    let bytes = std::fs::read(&path).unwrap();
    let (summary, frames, _) = check(&bytes, 2, 0);
    assert_eq!(frames, 10, "the flushed chunk is on disk before finish");
    // Between chunks the file is a complete MCAP file (DataEnd, footer), without summary.
    assert_eq!(summary.tail_error, None, "the file reads to its footer");
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_none(),
        "no summary yet"
    );
    drop(r);
    let bytes = std::fs::read(&path).unwrap();
    let (summary, frames, _) = check(&bytes, 2, 0);
    assert_eq!(
        (frames, summary.tail_error),
        (10, None),
        "drop finishes the file"
    );
    let s = mcap::Summary::read(&bytes).unwrap();
    assert_eq!(
        s.and_then(|s| s.stats).map(|s| s.message_count),
        Some(11),
        "drop wrote the summary section"
    );
}

const CHILD_ENV: &str = "SEA_RECORD_CHILD_OUT";
const CHILD_FLUSH_FRAMES: u32 = 100;

/// Run by `a_killed_recorder_loses_at_most_its_last_chunk` in a child process: records
/// until killed, printing the frames on disk after every chunk.
#[test]
#[ignore = "helper process of a_killed_recorder_loses_at_most_its_last_chunk"]
fn child_records_until_killed() {
    let Some(out) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let mut config = RecorderConfig::new(PathBuf::from(out));
    config.flush_frames = CHILD_FLUSH_FRAMES;
    config.flush_interval_ns = u64::MAX;
    let count = 12;
    let mut r = Recorder::create(config, &info(count), T0_NS).unwrap();
    let mut f = TelemetryFrame::new(count);
    let mut chunks = r.summary().chunks;
    // Until killed: if the parent dies instead, its end of the pipe closes and the next
    // println! panics, ending this process.
    for seq in 0.. {
        fill(&mut f, count, seq);
        r.write(&f).unwrap();
        if r.summary().chunks != chunks {
            chunks = r.summary().chunks;
            println!("flushed {}", seq + 1);
        }
    }
}

/// The count in a child's "flushed N" line (libtest may print its own text before it on the
/// same line).
fn flushed_count(line: &str) -> Option<u64> {
    let i = line.find("flushed ")?;
    Some(line[i + 8..].trim().parse().unwrap())
}

#[test]
fn a_killed_recorder_loses_at_most_its_last_chunk() {
    let dir = test_dir("killed");
    let path = dir.join("killed.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "child_records_until_killed",
            "--nocapture",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut flushed = Vec::new();
    while flushed.len() < 20 {
        let line = lines.next().expect("the child reports chunks").unwrap();
        if let Some(n) = flushed_count(&line) {
            flushed.push(n);
        }
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(!status.success(), "killed, not finished");
    // Reports the child made before dying, still in the pipe.
    for line in lines {
        if let Some(n) = flushed_count(&line.unwrap()) {
            flushed.push(n);
        }
    }
    let reported = *flushed.last().unwrap();
    let (summary, frames, infos) = check(&std::fs::read(&path).unwrap(), 12, 0);
    assert_eq!(infos.len(), 1);
    // Every chunk reported flushed survived, and only whole chunks did: what was lost is the
    // open chunk (fewer than CHILD_FLUSH_FRAMES frames), plus at most the one chunk finished
    // between the child's last report and the kill if that did not reach the file whole.
    assert!(
        frames >= reported,
        "{frames} frames read, {reported} reported on disk"
    );
    assert_eq!(
        frames % CHILD_FLUSH_FRAMES as u64,
        0,
        "whole chunks only: {frames}"
    );
    assert!(
        frames <= reported + CHILD_FLUSH_FRAMES as u64,
        "{frames} read, {reported} reported"
    );
    assert!(
        summary.tail_error.is_some() || frames == reported,
        "no end: {summary:?}"
    );
    eprintln!("killed after {reported} frames reported on disk; {frames} read back");
}

#[test]
fn rotation_by_time_and_by_size_keeps_every_cycle() {
    let dir = test_dir("rotation");
    let count = 4;
    for (name, rotation) in [
        (
            "time",
            Rotation {
                max_bytes: None,
                max_duration_ns: Some(1_000_000_000),
            },
        ),
        (
            "size",
            Rotation {
                max_bytes: Some(64 * 1024),
                max_duration_ns: None,
            },
        ),
    ] {
        let mut config = RecorderConfig::new(dir.join(format!("{name}.mcap")));
        config.rotation = rotation;
        let mut r = Recorder::create(config, &info(count), T0_NS).unwrap();
        write_frames(&mut r, count, 0..3_500);
        let written = r.finish().unwrap();
        assert_eq!(written.files[0], dir.join(format!("{name}-0000.mcap")));
        assert_eq!(written.files[1], dir.join(format!("{name}-0001.mcap")));
        if name == "time" {
            assert_eq!(written.files.len(), 4, "3.5 s in 1 s files");
        } else {
            assert!(
                written.files.len() >= 3,
                "{} files of ≤ 64 KiB",
                written.files.len()
            );
        }
        let mut next = 0;
        for file in &written.files {
            let bytes = std::fs::read(file).unwrap();
            let (summary, frames, infos) = check(&bytes, count, next);
            assert!(
                frames > 0 && summary.tail_error.is_none(),
                "{}",
                file.display()
            );
            assert_eq!(infos.len(), 1, "each file starts with the info");
            if name == "time" {
                assert!(frames <= 1_000, "a 1 s file holds at most 1 000 frames");
            } else {
                // The size is checked at chunk ends: one chunk may overshoot (100 frames,
                // 61 500 bytes of CDR before compression), plus the summary section.
                assert!(bytes.len() < 64 * 1024 + 62_000, "{} bytes", bytes.len());
            }
            next += frames;
        }
        assert_eq!(next, 3_500, "{name}: every cycle in exactly one file");
        let again = read_file(&written.files[0], |_| {}).unwrap();
        assert_eq!((again.info_messages, again.tail_error), (1, None));
    }
}

#[test]
fn a_recorder_thread_writes_every_pushed_frame() {
    let dir = test_dir("thread");
    let path = dir.join("thread.mcap");
    let count = 5;
    let mut daemon = info(count);
    let r = Recorder::create(RecorderConfig::new(&path), &daemon, T0_NS).unwrap();
    // More buffers than frames: none can be dropped, however slow the thread is.
    let mut t = sea_record::RecorderThread::spawn(r, 2_048).unwrap();
    let mut f = TelemetryFrame::new(count);
    for seq in 0..2_000 {
        fill(&mut f, count, seq);
        assert!(t.push(&f), "frame {seq} queued");
        if seq == 1_000 {
            daemon.owners[0] = 9;
            assert!(t.set_info(&daemon, f.timestamp_ns));
        }
    }
    assert_eq!(t.dropped(), 0);
    let written = t.finish().unwrap();
    assert_eq!((written.frames, written.info_messages), (2_000, 2));
    let (summary, frames, infos) = check(&std::fs::read(&path).unwrap(), count, 0);
    assert_eq!((frames, infos.len(), summary.tail_error), (2_000, 2, None));
}

#[test]
fn a_recorder_thread_flushes_while_no_frame_comes() {
    let dir = test_dir("thread_idle");
    let path = dir.join("idle.mcap");
    let r = Recorder::create(RecorderConfig::new(&path), &info(2), T0_NS).unwrap();
    let mut t = sea_record::RecorderThread::spawn(r, 16).unwrap();
    let mut f = TelemetryFrame::new(2);
    for seq in 0..10 {
        fill(&mut f, 2, seq);
        assert!(t.push(&f));
    }
    // Nothing more comes: the thread finishes the chunk about 100 ms after frame 0's time
    // (by its own clock). Poll the file for it; the deadline is generous (loaded machine).
    let start = std::time::Instant::now();
    loop {
        let (_, frames, _) = check(&std::fs::read(&path).unwrap(), 2, 0);
        if frames == 10 {
            break;
        }
        assert!(
            start.elapsed().as_secs() < 30,
            "the idle chunk never reached the file"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert_eq!(t.finish().unwrap().frames, 10);
}

#[test]
fn log_lines_are_recorded_as_foxglove_log_and_read_back_by_both_readers() {
    let dir = test_dir("log");
    let path = dir.join("log.mcap");
    let count = 2;
    let r = Recorder::create(RecorderConfig::new(&path), &info(count), T0_NS).unwrap();
    let mut t = sea_record::RecorderThread::spawn(r, 2_048).unwrap();
    let logs = t.log_sender();
    // Log lines from another thread, as the daemon's log drain sends them, while frames come.
    let writer = std::thread::spawn(move || {
        (0..20u64)
            .map(|i| {
                let record = LogRecord {
                    timestamp_ns: T0_NS + i * 50 * PERIOD_NS + 7,
                    level: if i % 2 == 0 {
                        LogLevel::Warning
                    } else {
                        LogLevel::Info
                    },
                    name: "sead".into(),
                    message: format!("event {i}: \"quoted\" and \\ and \u{1}"),
                    file: "daemon/src/log.rs".into(),
                    line: 40 + i as u32,
                    fields: vec![
                        ("actuator".into(), LogValue::Text(format!("a{i}"))),
                        ("node".into(), LogValue::Uint(i)),
                    ],
                };
                assert!(logs.send(record.clone()), "log line {i} queued");
                record
            })
            .collect::<Vec<_>>()
    });
    let mut f = TelemetryFrame::new(count);
    for seq in 0..1_000 {
        fill(&mut f, count, seq);
        assert!(t.push(&f));
    }
    let sent = writer.join().unwrap();
    let written = t.finish().unwrap();
    assert_eq!((written.frames, written.log_messages), (1_000, 20));

    // Ours: every line once, as sent.
    let mut ours = Vec::new();
    let summary = read_file(&path, |m| {
        if let Recorded::Log { log_time, json } = m {
            ours.push((log_time, json.to_owned()));
        }
    })
    .unwrap();
    assert_eq!(summary.log_messages, 20);
    // The independent reader: the channel is foxglove.Log in JSON, each message complete.
    let theirs = oracle::logs(&path);
    assert_eq!(theirs.len(), 20, "{theirs:?}");
    for ((record, (log_time, json)), python) in sent.iter().zip(&ours).zip(&theirs) {
        assert_eq!(*log_time, record.timestamp_ns);
        for text in [json.as_str(), python.as_str()] {
            let v: serde_json::Value = serde_json::from_str(text).unwrap();
            assert_eq!(v["message"], record.message.as_str(), "{text}");
            assert_eq!(v["level"], record.level as u8, "{text}");
            assert_eq!(v["line"], record.line, "{text}");
            assert_eq!(v["name"], "sead");
            assert_eq!(
                v["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
                    + v["timestamp"]["nsec"].as_u64().unwrap(),
                record.timestamp_ns
            );
            let i = u64::from(record.line - 40);
            assert_eq!(v["fields"]["actuator"], format!("a{i}"));
            // A number stays a number.
            assert_eq!(v["fields"]["node"], i);
        }
    }
    assert_eq!(LOG_TOPIC, "/sea/log");
}

/// A log line with `message` at `timestamp_ns` and nothing else.
fn plain_line(timestamp_ns: u64, message: &str) -> LogRecord {
    LogRecord {
        timestamp_ns,
        level: LogLevel::Warning,
        name: "sead".into(),
        message: message.into(),
        file: String::new(),
        line: 0,
        fields: Vec::new(),
    }
}

#[test]
fn a_log_sender_kept_elsewhere_does_not_keep_the_recorder_alive() {
    let dir = test_dir("log_sender_alive");
    let path = dir.join("alive.mcap");
    let r = Recorder::create(RecorderConfig::new(&path), &info(1), T0_NS).unwrap();
    let t = sea_record::RecorderThread::spawn(r, 8).unwrap();
    // As sead's logging holds one while the recording runs.
    let logs = t.log_sender();
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = done_tx.send(t.finish().map(|s| s.files.len()));
    });
    // A bound, not a pacing: finish() returns in milliseconds; before the fix it never did.
    let finished = done_rx
        .recv_timeout(std::time::Duration::from_secs(20))
        .expect("finish() returned although a log sender is still held");
    assert_eq!(finished.unwrap(), 1);
    assert!(
        !logs.send(plain_line(T0_NS, "after the end")),
        "a line after the recording ended is refused, not queued forever"
    );
    // Dropped rather than finished (sead's start-up failing after the recording began).
    let r = Recorder::create(RecorderConfig::new(&path), &info(1), T0_NS).unwrap();
    let t = sea_record::RecorderThread::spawn(r, 8).unwrap();
    let _held = t.log_sender();
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        drop(t);
        let _ = done_tx.send(());
    });
    done_rx
        .recv_timeout(std::time::Duration::from_secs(20))
        .expect("dropping the recorder returned although a log sender is still held");
}

#[test]
fn log_lines_never_take_the_frames_places() {
    let dir = test_dir("log_flood");
    let path = dir.join("flood.mcap");
    let count = 1;
    let r = Recorder::create(RecorderConfig::new(&path), &info(count), T0_NS).unwrap();
    let mut t = sea_record::RecorderThread::spawn(r, 8).unwrap();
    let logs = t.log_sender();
    // A burst of log lines, more than their queue holds: some are refused...
    let accepted = (0..2_000u64)
        .filter(|i| logs.send(plain_line(T0_NS + i, &format!("line {i}"))))
        .count();
    assert!(accepted < 2_000, "the log queue is bounded");
    // ...and every frame buffer still takes a frame at once.
    let mut f = TelemetryFrame::new(count);
    for seq in 0..8 {
        fill(&mut f, count, seq);
        assert!(t.push(&f), "frame {seq} queued despite the log burst");
    }
    let written = t.finish().unwrap();
    assert_eq!(written.frames, 8);
    assert_eq!(written.log_messages, accepted as u64);
}
