//! Round-trip latency of the runtime, through the real node code, next to a Unix domain socket
//! in the same run.
//!
//! The world node ([`WorldNode`]) and the autopilot node ([`AutopilotNode`]) fly missions in
//! lock step on two threads, talking only through iceoryx2 (the same code as `aps launch`'s
//! processes: the transport is shared memory either way). The world times each tick from the
//! state estimate handed to the transport to the motor command answering it; the autopilot
//! times its own work on the tick (estimate taken → motor command handed over). The
//! difference is what the exchange itself cost — two publishes, two wake-ups, the receives —
//! and is the figure compared with a Unix domain socket carrying the same two messages
//! (a blocking echo, also event-driven). A bare iceoryx2 exchange without node code is shown
//! too.
//!
//! ```sh
//! cargo run --release --example ipc_latency                  # ≥ 100 000 mission ticks
//! cargo run --release --example ipc_latency -- --ticks 20000 --spin-us 0   # no spin
//! ```
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use aps::autopilot::Autopilot;
use aps::core::clock::MonotonicClock;
use aps::core::flowers::{FieldBounds, FlowerMap};
use aps::core::model::State;
use aps::core::vehicle::{Vehicle, VehicleParams};
use aps::runtime::autopilot_node::{AutopilotNode, NodeEnd};
use aps::runtime::bus::{Bus, BusConfig};
use aps::runtime::msg::{ESTIMATES, EstimateMsg, Header, MOTORS, MotorMsg};
use aps::runtime::world_node::{Failsafe, WorldNode};
use aps::sim::mission::{MissionSettings, NoObserver, SimSide};
use clap::Parser;

#[derive(Parser)]
struct Args {
    /// At least this many mission ticks (round trips) are measured.
    #[arg(long, default_value_t = 100_000)]
    ticks: usize,
    /// Flowers per mission (missions are flown until enough ticks are measured).
    #[arg(long, default_value_t = 20)]
    flowers: usize,
    /// The nodes' spin before they sleep on an event (µs); 0: sleep at once.
    #[arg(long, default_value_t = 100)]
    spin_us: u64,
}

struct Stats {
    median: f64,
    p99: f64,
    max: f64,
    n: usize,
}

fn stats(mut v: Vec<f64>) -> Stats {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((p * v.len() as f64) as usize).min(v.len() - 1)];
    Stats {
        median: q(0.5),
        p99: q(0.99),
        max: v[v.len() - 1],
        n: v.len(),
    }
}

fn row(name: &str, s: &Stats) {
    println!(
        "{name:<44} median {:8.2} µs   p99 {:8.2} µs   max {:9.2} µs   (n = {})",
        s.median, s.p99, s.max, s.n
    );
}

/// A log-scale histogram of `v` (µs), one line per power-of-two bucket.
fn histogram(name: &str, v: &[f64]) {
    println!("\n{name} (µs):");
    let mut buckets = [0usize; 24];
    for &x in v {
        let b = if x < 1.0 {
            0
        } else {
            (x.log2() as usize + 1).min(23)
        };
        buckets[b] += 1;
    }
    let most = buckets.iter().copied().max().unwrap_or(1).max(1);
    for (b, &c) in buckets.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let lo = if b == 0 { 0.0 } else { 2f64.powi(b as i32 - 1) };
        let hi = 2f64.powi(b as i32);
        let bar = "#".repeat((c * 50).div_ceil(most));
        println!("  {lo:>8.0} – {hi:<8.0} {c:>8}  {bar}");
    }
}

/// One mission flown by the two nodes; returns (round trip, autopilot compute) per tick, µs.
fn mission(cfg: &BusConfig, seed: u64, flowers: usize, spin: Duration) -> Vec<(f64, f64)> {
    let field = FieldBounds::new(20.0, 6.0);
    let map = FlowerMap::uniform(flowers, field, 0.2, seed).unwrap();
    let mut s = MissionSettings {
        seed,
        field: Some(field),
        record_timings: false,
        ..MissionSettings::default()
    };
    s.autopilot.perception = false.into();
    let id = 0x1a7e_0000 + seed;
    let vehicle = Vehicle::new(VehicleParams::paper()).unwrap();
    let period = s.autopilot.pilot.tracker.period();
    let (mut sim, area, x0) = SimSide::new(&vehicle, &map, &s, period).unwrap();
    let known = map.flowers().to_vec();
    let (acfg, asettings, detector) = (cfg.clone(), s.autopilot.clone(), s.detector);
    let avehicle = vehicle.clone();
    let pilot = std::thread::spawn(move || {
        let bus = Bus::new(id, "autopilot", &acfg).unwrap();
        let mut node = AutopilotNode::new(&bus).unwrap();
        node.set_spin(spin);
        node.time_ticks(1 << 20);
        let mut autopilot =
            Autopilot::new(&avehicle, asettings, &detector, area, &known, &x0).unwrap();
        let end = node
            .run(
                &mut autopilot,
                &MonotonicClock::new(),
                &AtomicBool::new(false),
                Duration::from_secs(20),
                Duration::from_millis(50),
            )
            .unwrap();
        assert_eq!(end, NodeEnd::Done);
        node.tick_times().unwrap().clone()
    });
    let bus = Bus::new(id, "world", cfg).unwrap();
    let mut world = WorldNode::new(bus, Failsafe::default()).unwrap();
    world.set_spin(spin);
    world.time_round_trips(1 << 20);
    world
        .run(
            &mut sim,
            &AtomicBool::new(false),
            Duration::from_secs(10),
            Duration::from_secs(20),
            &mut NoObserver,
        )
        .unwrap();
    let compute = pilot.join().unwrap();
    let mut by_seq = std::collections::HashMap::new();
    for (seq, d) in compute.iter() {
        by_seq.insert(seq, d.as_secs_f64() * 1e6);
    }
    world
        .round_trips()
        .unwrap()
        .iter()
        .filter_map(|(seq, rt)| by_seq.get(&seq).map(|&c| (rt.as_secs_f64() * 1e6, c)))
        .collect()
}

/// The bare exchange: estimate → motor command with no work in between, `n` times (µs).
fn bare(cfg: &BusConfig, n: usize, spin: Duration) -> Vec<f64> {
    let id = 0x1a7e_ffff;
    let acfg = cfg.clone();
    let ready = std::sync::Arc::new(std::sync::Barrier::new(2));
    let r2 = ready.clone();
    let pilot = std::thread::spawn(move || {
        let bus = Bus::new(id, "autopilot", &acfg).unwrap();
        let estimates = bus.receiver::<EstimateMsg>(ESTIMATES).unwrap();
        let motors = bus.sender::<MotorMsg>(MOTORS).unwrap();
        r2.wait();
        let mut answered = 0;
        while answered < n {
            while let Some(e) = estimates.try_recv().unwrap() {
                let m = MotorMsg {
                    header: e.header,
                    ..MotorMsg::default()
                };
                motors.send(m).unwrap();
                answered += 1;
            }
            if answered < n && !estimates.spin(spin).unwrap() {
                estimates.wait(Duration::from_millis(100)).unwrap();
            }
        }
    });
    let bus = Bus::new(id, "world", cfg).unwrap();
    let estimates = bus.sender::<EstimateMsg>(ESTIMATES).unwrap();
    let motors = bus.receiver::<MotorMsg>(MOTORS).unwrap();
    ready.wait();
    let x = State::zeros();
    let mut out = Vec::with_capacity(n);
    for seq in 0..n as u64 {
        let h = Header {
            mission: id,
            seq,
            time: 0.0,
        };
        let t0 = Instant::now();
        estimates.send(EstimateMsg::new(h, &x)).unwrap();
        'wait: loop {
            while let Some(m) = motors.try_recv().unwrap() {
                if m.header.seq == seq {
                    break 'wait;
                }
            }
            if !motors.spin(spin).unwrap() {
                motors.wait(Duration::from_millis(100)).unwrap();
            }
        }
        out.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    pilot.join().unwrap();
    out
}

/// The same two messages over a Unix domain socket pair (blocking reads), `n` times (µs).
fn uds(n: usize) -> Vec<f64> {
    let (mut a, mut b) = UnixStream::pair().unwrap();
    let size = std::mem::size_of::<EstimateMsg>();
    let reply = std::mem::size_of::<MotorMsg>();
    let echo = std::thread::spawn(move || {
        let mut buf = vec![0u8; size];
        let out = vec![0u8; reply];
        for _ in 0..n {
            b.read_exact(&mut buf).unwrap();
            b.write_all(&out).unwrap();
        }
    });
    let msg = vec![1u8; size];
    let mut back = vec![0u8; reply];
    let mut v = Vec::with_capacity(n);
    for _ in 0..n {
        let t0 = Instant::now();
        a.write_all(&msg).unwrap();
        a.read_exact(&mut back).unwrap();
        v.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    echo.join().unwrap();
    v
}

fn main() {
    let args = Args::parse();
    let spin = Duration::from_micros(args.spin_us);
    let dir = tempfile::tempdir().unwrap();
    let cfg = BusConfig {
        prefix: format!("apslat_{}_", std::process::id()),
        root: Some(dir.path().to_path_buf()),
    };
    let t0 = Instant::now();
    let mut ticks: Vec<(f64, f64)> = Vec::with_capacity(args.ticks + 100_000);
    let mut missions = 0u64;
    while ticks.len() < args.ticks {
        let got = mission(&cfg, missions, args.flowers, spin);
        missions += 1;
        eprintln!(
            "mission {missions}: {} ticks ({} of {} measured, {:.0} s)",
            got.len(),
            ticks.len() + got.len(),
            args.ticks,
            t0.elapsed().as_secs_f64()
        );
        ticks.extend(got);
    }
    let n = ticks.len();
    let bare = bare(&cfg, n, spin);
    let uds = uds(n);
    let transport: Vec<f64> = ticks.iter().map(|(rt, c)| (rt - c).max(0.0)).collect();
    println!(
        "\nestimate → motor command round trips, lock step, spin {} µs, {missions} missions of {} flowers",
        args.spin_us, args.flowers
    );
    row(
        "nodes: round trip (incl. autopilot work)",
        &stats(ticks.iter().map(|t| t.0).collect()),
    );
    row(
        "nodes: autopilot work on the tick",
        &stats(ticks.iter().map(|t| t.1).collect()),
    );
    let t = stats(transport.clone());
    row("nodes: exchange (round trip − work)", &t);
    row("bare iceoryx2 exchange (no node code)", &stats(bare));
    let u = stats(uds);
    row("Unix domain socket, same messages", &u);
    println!(
        "exchange through the nodes: {:.1}× below the socket (median)",
        u.median / t.median
    );
    histogram("nodes: exchange", &transport);
    // iceoryx2 keeps one small management segment per prefix in /dev/shm.
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&cfg.prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}
