//! Issue 13 finding 7 at the writer: a disk that fills up under the recorder, simulated by a
//! sink with room for N bytes (ENOSPC after), for every N from nothing to more than the file
//! needs and at every chunk boundary.

#[path = "../../tests/common/mod.rs"]
mod common;
#[path = "../../tests/support/mcap_oracle.rs"]
mod oracle;

use std::io;
use std::path::Path;
use std::sync::{Arc, Mutex};

use common::{PERIOD_NS, T0_NS, fill, info};
use sea_protocol::shm::telemetry::TelemetryFrame;

use super::{Opener, RecordError, Recorder, RecorderConfig};
use crate::spool::{FileLeft, Sink, TRAILER_LEN};
use crate::{Recorded, read_back};

/// ENOSPC (No space left on device).
const ENOSPC: i32 = 28;
const ACTUATORS: u32 = 3;
const FRAMES: u64 = 1_000;
const CHUNK_FRAMES: u32 = 50;

struct Disk {
    bytes: Vec<u8>,
    /// Room for this many bytes (`usize::MAX`: unlimited).
    capacity: usize,
    /// Copy-on-write: an overwrite needs free space too (as new data does).
    cow: bool,
    /// write_at calls, and those that failed.
    writes: u64,
    failed_writes: u64,
}

/// A file on a disk with room for `capacity` bytes: a write gets as far as the room goes
/// (a short write), the next one fails with ENOSPC, as pwrite(2) on a full file system.
#[derive(Clone)]
struct FullDisk(Arc<Mutex<Disk>>);

impl FullDisk {
    fn new(capacity: usize, cow: bool) -> Self {
        Self(Arc::new(Mutex::new(Disk {
            bytes: Vec::new(),
            capacity,
            cow,
            writes: 0,
            failed_writes: 0,
        })))
    }

    fn opener(&self) -> Opener {
        let disk = self.clone();
        Box::new(move |_: &Path| Ok(Box::new(disk.clone()) as Box<dyn Sink>))
    }

    fn bytes(&self) -> Vec<u8> {
        self.0.lock().unwrap().bytes.clone()
    }

    fn writes(&self) -> (u64, u64) {
        let d = self.0.lock().unwrap();
        (d.writes, d.failed_writes)
    }
}

impl Sink for FullDisk {
    fn write_at(&mut self, buf: &[u8], offset: u64) -> io::Result<usize> {
        let mut d = self.0.lock().unwrap();
        d.writes += 1;
        let at = offset as usize;
        let room = if d.cow {
            d.capacity.saturating_sub(d.bytes.len())
        } else {
            d.capacity.saturating_sub(at)
        };
        let n = buf.len().min(room);
        if n == 0 && !buf.is_empty() {
            d.failed_writes += 1;
            return Err(io::Error::from_raw_os_error(ENOSPC));
        }
        if d.bytes.len() < at + n {
            d.bytes.resize(at + n, 0);
        }
        d.bytes[at..at + n].copy_from_slice(&buf[..n]);
        Ok(n)
    }

    fn set_len(&mut self, len: u64) -> io::Result<()> {
        let mut d = self.0.lock().unwrap();
        if len as usize > d.capacity {
            return Err(io::Error::from_raw_os_error(ENOSPC));
        }
        d.bytes.resize(len as usize, 0);
        Ok(())
    }
}

/// Chunks of [`CHUNK_FRAMES`] frames, or (`by_time`) of 37 ms of frames: the chunk then
/// ends at the write of the frame after it, which is lost with it.
fn config(by_time: bool) -> RecorderConfig {
    let mut c = RecorderConfig::new("full-disk.mcap");
    if by_time {
        c.flush_interval_ns = 37 * PERIOD_NS;
    } else {
        c.flush_frames = CHUNK_FRAMES;
    }
    c
}

/// Reads `bytes` with sea-record's reader: every frame equal to what was written (so
/// intact), sequence numbers contiguous from 0. Returns the frame count and whether the
/// read reached a footer.
fn read(bytes: &[u8]) -> (u64, bool) {
    let mut expected = TelemetryFrame::new(ACTUATORS);
    let mut next = 0;
    let summary = read_back(bytes, |m| {
        if let Recorded::Telemetry { frame, .. } = m {
            fill(&mut expected, ACTUATORS, next);
            assert_eq!(frame, &expected, "frame {next} intact and in order");
            next += 1;
        }
    })
    .expect("a readable MCAP file");
    (next, summary.tail_error.is_none())
}

/// How one recording onto a full disk ended.
struct Outcome {
    /// Frames handed to the recorder (the stop included).
    handed: u64,
    error: RecordError,
    bytes: Vec<u8>,
}

/// Records [`FRAMES`] frames onto `disk`, then finishes; checks that the error comes from
/// the very call whose write failed, and that nothing is written after it.
fn record_onto(disk: &FullDisk, config: RecorderConfig) -> Option<Outcome> {
    let mut r =
        match Recorder::create_with(config, &info(ACTUATORS), T0_NS - PERIOD_NS, disk.opener()) {
            Ok(r) => r,
            Err(error) => {
                assert_eq!(disk.writes().1, 1, "create: failed on its one write");
                return Some(Outcome {
                    handed: 0,
                    error,
                    bytes: disk.bytes(),
                });
            }
        };
    let mut f = TelemetryFrame::new(ACTUATORS);
    let mut stop = None;
    for seq in 0..FRAMES {
        fill(&mut f, ACTUATORS, seq);
        let (_, failed_before) = disk.writes();
        let res = r.write(&f);
        let failed = disk.writes().1 > failed_before;
        assert_eq!(
            res.is_err(),
            failed,
            "frame {seq}: a call reports an error exactly when its write failed: {res:?}"
        );
        if let Err(e) = res {
            stop = Some((seq + 1, e));
            break;
        }
    }
    let (handed, error) = match stop {
        Some((handed, error)) => {
            let writes = disk.writes();
            // Stopped: later calls fail and write nothing.
            assert!(r.write(&f).is_err(), "a write after the stop fails");
            assert!(r.finish().is_err(), "finish after the stop fails");
            assert_eq!(disk.writes(), writes, "nothing written after the stop");
            (handed, error)
        }
        None => {
            let (_, failed_before) = disk.writes();
            let res = r.finish();
            assert_eq!(res.is_err(), disk.writes().1 > failed_before, "{res:?}");
            (FRAMES, res.err()?)
        }
    };
    Some(Outcome {
        handed,
        error,
        bytes: disk.bytes(),
    })
}

#[test]
fn finding_7_a_full_disk_stops_the_recording_at_once_and_leaves_a_readable_file() {
    full_disk_sweep(false, u64::from(CHUNK_FRAMES));
    full_disk_sweep(true, 37);
}

/// The recording of [`config`]`(by_time)` (`per_chunk` frames a chunk) on disks of every
/// size up to more than it needs.
fn full_disk_sweep(by_time: bool, per_chunk: u64) {
    // The file on a disk with room enough, and where its chunks end.
    let roomy = FullDisk::new(usize::MAX, false);
    assert!(
        record_onto(&roomy, config(by_time)).is_none(),
        "no error with room enough"
    );
    let whole = roomy.bytes();
    let (frames, footer) = read(&whole);
    assert_eq!((frames, footer), (FRAMES, true));
    let s = mcap::Summary::read(&whole)
        .unwrap()
        .expect("a summary section");
    let chunk_ends: Vec<usize> = s
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset + c.chunk_length + c.message_index_length) as usize)
        .collect();
    assert_eq!(chunk_ends.len(), 1 + FRAMES.div_ceil(per_chunk) as usize);

    // Every 2999th capacity, and around each chunk end (it and its trailer fitting exactly,
    // or by one byte too few or too many).
    let mut capacities: Vec<usize> = (0..whole.len() + 100).step_by(2999).collect();
    for &end in &chunk_ends {
        for c in [
            end - 1,
            end,
            end + TRAILER_LEN - 1,
            end + TRAILER_LEN,
            end + TRAILER_LEN + 1,
        ] {
            capacities.push(c);
        }
    }
    capacities.push(whole.len() - 1);
    let dir = std::env::temp_dir().join(format!(
        "sea-record-finding7-{}-{by_time}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let mut for_python = Vec::new();
    let (mut closed, mut truncated, mut empty) = (0, 0, 0);
    for cow in [false, true] {
        for &capacity in &capacities {
            let disk = FullDisk::new(capacity, cow);
            let what = format!(
                "{} a chunk, capacity {capacity}{}",
                if by_time { "37 ms" } else { "50 frames" },
                if cow { " (copy-on-write)" } else { "" }
            );
            let Some(out) = record_onto(&disk, config(by_time)) else {
                assert!(
                    capacity >= whole.len(),
                    "{what}: no error, yet less room than the file"
                );
                continue;
            };
            let RecordError::Stopped {
                source,
                frames,
                lost,
                left,
                ..
            } = &out.error
            else {
                panic!("{what}: {:?}", out.error);
            };
            assert_eq!(
                source.raw_os_error(),
                Some(ENOSPC),
                "{what}: the cause named"
            );
            assert!(
                out.error.to_string().contains("No space left on device"),
                "{what}"
            );
            assert_eq!(
                frames + lost,
                out.handed,
                "{what}: every frame accounted for"
            );
            assert!(
                *lost <= per_chunk + u64::from(by_time),
                "{what}: at most one chunk lost"
            );
            assert!(out.bytes.len() <= capacity, "{what}");
            if let FileLeft::Empty = left {
                assert!(out.bytes.is_empty(), "{what}");
                assert_eq!(*frames, 0);
                empty += 1;
                continue;
            }
            let (read_frames, footer) = read(&out.bytes);
            assert_eq!(
                read_frames, *frames,
                "{what}: the frames reported are the frames read"
            );
            // The file ends exactly after a complete chunk, with or without the trailer.
            let data_end = match left {
                FileLeft::Closed => {
                    closed += 1;
                    assert!(footer, "{what}: closed with a footer");
                    // The trailer goes over bytes the file holds: room on an overwriting disk,
                    // none on a full copy-on-write one.
                    assert!(!cow, "{what}: closed although the disk is full");
                    out.bytes.len() - TRAILER_LEN
                }
                FileLeft::Truncated => {
                    truncated += 1;
                    assert!(cow, "{what}: the trailer always fits over the lost chunk");
                    assert!(!footer, "{what}: no footer");
                    out.bytes.len()
                }
                other => panic!("{what}: {other:?}"),
            };
            assert!(
                chunk_ends.contains(&data_end),
                "{what}: the data ends at {data_end}, after a complete chunk"
            );
            assert_eq!(
                &out.bytes[..data_end],
                &whole[..data_end],
                "{what}: a prefix"
            );
            if matches!(left, FileLeft::Closed) && (*lost > 0 || *frames == FRAMES) {
                for_python.push((out.bytes.clone(), *frames));
            }
        }
    }
    eprintln!(
        "{per_chunk} frames a chunk: {} capacities × 2: {closed} closed, {truncated} \
         truncated, {empty} empty",
        capacities.len()
    );
    assert!(
        closed > 0 && truncated > 0 && empty > 0,
        "every ending seen"
    );

    // The independent reader: a file that lost its open chunk and one that lost only its
    // summary section.
    let cut = for_python
        .iter()
        .find(|(_, frames)| *frames > 0 && *frames < FRAMES)
        .expect("a recording stopped midway");
    let summary_lost = for_python
        .iter()
        .find(|(_, frames)| *frames == FRAMES)
        .expect("a recording that lost only its summary section");
    for (i, (bytes, frames)) in [cut, summary_lost].into_iter().enumerate() {
        let path = dir.join(format!("stopped-{i}.mcap"));
        std::fs::write(&path, bytes).unwrap();
        let python = oracle::read(&path, false);
        let expected: Vec<u64> = (0..*frames).collect();
        assert_eq!(python.sequences, expected, "{}", python.output);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn finding_7_a_recorder_thread_reports_a_full_disk_once_and_stops_taking_frames() {
    let disk = FullDisk::new(20_000, false);
    let r = Recorder::create_with(config(false), &info(ACTUATORS), T0_NS, disk.opener()).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let mut t = crate::RecorderThread::spawn_with_report(r, 64, move |e| {
        tx.send(e.to_string()).unwrap();
    })
    .unwrap();
    let mut f = TelemetryFrame::new(ACTUATORS);
    let mut seq = 0;
    // Push until the thread says it stopped; a frame pushed is written before the next poll,
    // so the disk fills after a few hundred (bounded: the disk holds far fewer than this).
    while !t.stopped() {
        assert!(seq < 1_000_000, "the recording never stopped");
        fill(&mut f, ACTUATORS, seq);
        if t.push(&f) {
            seq += 1;
        } else {
            std::thread::yield_now();
        }
    }
    let report = rx.recv().expect("the report came");
    assert!(
        report.contains("full-disk.mcap") && report.contains("No space left on device"),
        "{report}"
    );
    let dropped = t.dropped();
    let writes = disk.writes();
    for _ in 0..100 {
        assert!(!t.push(&f), "no frame taken after the stop");
    }
    assert_eq!(
        t.dropped(),
        dropped,
        "refused after the stop, not counted as dropped"
    );
    let Err(RecordError::Stopped { frames, .. }) = t.finish() else {
        panic!("finish returns the error");
    };
    assert_eq!(disk.writes(), writes, "nothing written after the stop");
    assert!(rx.try_recv().is_err(), "reported once");
    assert_eq!(
        read(&disk.bytes()),
        (frames, true),
        "the frames reported are in the file"
    );
    assert!(
        report.contains(&format!("with {frames} frames on disk")),
        "{report}"
    );
}
