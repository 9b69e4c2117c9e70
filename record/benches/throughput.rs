//! Recorder throughput: frames per second written (CDR encode + zstd chunks + file), bytes
//! per frame on disk and the compression ratio, for 12 and 64 actuators; and the longest
//! single `write` (the one that finishes and compresses a chunk). Prints numbers; no
//! pass/fail.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::{T0_NS, fill, info};
use sea_protocol::shm::telemetry::TelemetryFrame;
use sea_record::cdr::{MAX_MESSAGE_LEN, encode_telemetry, message_len};
use sea_record::{Recorder, RecorderConfig};

fn main() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("sea-record-bench");
    std::fs::create_dir_all(&dir).unwrap();
    let frames: u64 = 20_000;
    println!(
        "sea-record throughput ({frames} synthetic 1 kHz frames; default config: chunk per 100 ms = 100 frames)"
    );
    // (actuators, zstd level; 0 = zstd's default 3)
    for (count, level) in [(12u32, 0u32), (64, 0), (12, 1), (64, 1)] {
        // Pre-generate so only the recorder is timed.
        let mut pool = vec![TelemetryFrame::new(count); 1_000];
        for (i, f) in pool.iter_mut().enumerate() {
            fill(f, count, i as u64);
        }
        let mut buf = Vec::with_capacity(MAX_MESSAGE_LEN);
        let t = Instant::now();
        for seq in 0..frames {
            encode_telemetry(&pool[(seq % 1_000) as usize], &mut buf);
        }
        let encode_ns = t.elapsed().as_nanos() as f64 / frames as f64;

        let path = dir.join(format!("bench-{count}.mcap"));
        let mut config = RecorderConfig::new(&path);
        config.zstd_level = level;
        let mut r = Recorder::create(config, &info(count), T0_NS).unwrap();
        let mut worst = 0u128;
        let mut each = Vec::with_capacity(frames as usize);
        let t = Instant::now();
        for seq in 0..frames {
            // A copy with this frame's sequence and time, so chunks close every 100 frames.
            let mut f = pool[(seq % 1_000) as usize];
            f.sequence = seq;
            f.timestamp_ns = T0_NS + seq * common::PERIOD_NS;
            let w = Instant::now();
            r.write(&f).unwrap();
            let d = w.elapsed().as_nanos();
            worst = worst.max(d);
            each.push(d);
        }
        r.finish().unwrap();
        let secs = t.elapsed().as_secs_f64();
        each.sort_unstable();
        let p99 = each[each.len() * 99 / 100];
        let file = std::fs::metadata(&path).unwrap().len();
        let cdr = message_len(count as usize) as u64 * frames;
        println!(
            "{count:2} actuators, zstd {}: {:9.0} frames/s written ({:5.1}× a 1 kHz loop); encode alone {encode_ns:6.0} ns/frame; \
             write p99 {:6.1} µs, max {:6.1} µs (chunk finish); CDR {} B/frame, on disk {:6.1} B/frame, compression {:4.1}:1",
            if level == 0 { 3 } else { level },
            frames as f64 / secs,
            frames as f64 / secs / 1_000.0,
            p99 as f64 / 1e3,
            worst as f64 / 1e3,
            message_len(count as usize),
            file as f64 / frames as f64,
            cdr as f64 / file as f64,
        );
        let _ = std::fs::remove_file(&path);
    }
}
