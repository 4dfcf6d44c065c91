//! Round-trip latency of the runtime's transport against a Unix domain socket, in the same run:
//! a "world" thread sends a state estimate and sleeps until the motor command for it arrives;
//! an "autopilot" thread sleeps until the estimate arrives and answers at once (no control
//! computation: this measures the exchange). Both sides wait event-driven, as the nodes do.
//!
//! ```sh
//! cargo run --release --example ipc_latency            # 100 000 round trips each
//! cargo run --release --example ipc_latency -- 20000
//! APS_SPIN_US=50 cargo run --release --example ipc_latency   # spin up to 50 µs before sleeping
//! ```
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

use aps::core::ipc::bus::{Bus, BusConfig};
use aps::core::ipc::{ESTIMATES, EstimateMsg, Header, MOTORS, MotorMsg};
use aps::core::model::State;

fn stats(name: &str, mut v: Vec<f64>) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((p * v.len() as f64) as usize).min(v.len() - 1)];
    println!(
        "{name:<28} median {:7.2} µs   p99 {:7.2} µs   max {:8.2} µs   ({} round trips)",
        q(0.5),
        q(0.99),
        v[v.len() - 1],
        v.len()
    );
}

/// Spin on `try` for up to `spin` before the caller sleeps on the event (0: sleep at once).
fn spin_for<T>(spin: Duration, mut try_once: impl FnMut() -> Option<T>) -> Option<T> {
    let t0 = Instant::now();
    loop {
        if let Some(v) = try_once() {
            return Some(v);
        }
        if t0.elapsed() >= spin {
            return None;
        }
        std::hint::spin_loop();
    }
}

fn main() {
    let spin = Duration::from_micros(
        std::env::var("APS_SPIN_US")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0),
    );
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let dir = tempfile::tempdir().unwrap();
    let cfg = BusConfig {
        prefix: format!("apslat_{}_", std::process::id()),
        root: Some(dir.path().to_path_buf()),
    };
    let mission = 42;
    let acfg = cfg.clone();
    let ready = std::sync::Arc::new(std::sync::Barrier::new(2));
    let r2 = ready.clone();
    let pilot = std::thread::spawn(move || {
        let bus = Bus::new(mission, "autopilot", &acfg).unwrap();
        let estimates = bus.receiver::<EstimateMsg>(ESTIMATES).unwrap();
        let motors = bus.sender::<MotorMsg>(MOTORS).unwrap();
        r2.wait();
        let mut answered = 0;
        while answered < n + 100 {
            let first = spin_for(spin, || estimates.try_recv().unwrap());
            for e in first
                .into_iter()
                .chain(std::iter::from_fn(|| estimates.try_recv().unwrap()))
            {
                motors
                    .send(MotorMsg {
                        header: e.header,
                        ..MotorMsg::default()
                    })
                    .unwrap();
                answered += 1;
            }
            if answered < n + 100 {
                estimates.wait(Duration::from_millis(100)).unwrap();
            }
        }
    });
    let bus = Bus::new(mission, "world", &cfg).unwrap();
    let estimates = bus.sender::<EstimateMsg>(ESTIMATES).unwrap();
    let motors = bus.receiver::<MotorMsg>(MOTORS).unwrap();
    ready.wait();
    std::thread::sleep(Duration::from_millis(50));
    let x = State::zeros();
    let mut ipc = Vec::with_capacity(n);
    for seq in 0..(n + 100) as u64 {
        let t0 = Instant::now();
        estimates
            .send(EstimateMsg::new(
                Header {
                    mission,
                    seq,
                    time: 0.0,
                },
                &x,
            ))
            .unwrap();
        'wait: loop {
            let first = spin_for(spin, || motors.try_recv().unwrap());
            for m in first
                .into_iter()
                .chain(std::iter::from_fn(|| motors.try_recv().unwrap()))
            {
                if m.header.seq == seq {
                    break 'wait;
                }
            }
            motors.wait(Duration::from_millis(100)).unwrap();
        }
        if seq >= 100 {
            ipc.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    pilot.join().unwrap();

    // The same exchange over a Unix domain socket pair (blocking reads: also event-driven).
    let (mut a, mut b) = UnixStream::pair().unwrap();
    let size = std::mem::size_of::<EstimateMsg>();
    let reply = std::mem::size_of::<MotorMsg>();
    let echo = std::thread::spawn(move || {
        let mut buf = vec![0u8; size];
        let out = vec![0u8; reply];
        for _ in 0..(n + 100) {
            b.read_exact(&mut buf).unwrap();
            b.write_all(&out).unwrap();
        }
    });
    let msg = vec![1u8; size];
    let mut back = vec![0u8; reply];
    let mut uds = Vec::with_capacity(n);
    for i in 0..(n + 100) {
        let t0 = Instant::now();
        a.write_all(&msg).unwrap();
        a.read_exact(&mut back).unwrap();
        if i >= 100 {
            uds.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    echo.join().unwrap();
    stats(&format!("iceoryx2 (spin {spin:?}, then event)"), ipc);
    stats("Unix domain socket", uds);
    // iceoryx2 keeps one small management segment per prefix in /dev/shm.
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&cfg.prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}
