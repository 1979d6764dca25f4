//! A receiver killed and restarted mid-stream: the stream goes on without slowing, the
//! refused sends are counted, and delivery resumes once the receiver is back on its port.

mod osc_support;

use moodcast::sink::{self, SinkConfig};
use moodcast::skeleton::Skeleton;
use osc_support::decode_rosc;
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Receives until `stop` is set; returns the seq of every `/moodcast/frame` received.
fn receive(rx: UdpSocket, stop: Arc<AtomicBool>) -> Vec<i64> {
    rx.set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let mut buf = [0u8; 2048];
    let mut seqs = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        if let Ok(n) = rx.recv(&mut buf) {
            for m in decode_rosc(std::iter::once(&buf[..n])) {
                if let ("/moodcast/frame", Some(osc_support::Val::I(seq))) =
                    (m.addr.as_str(), m.args.first())
                {
                    seqs.push(*seq);
                }
            }
        }
    }
    seqs
}

/// Binds `port` again (a restarted receiver), retrying briefly.
fn rebind(port: u16) -> UdpSocket {
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        match UdpSocket::bind(("127.0.0.1", port)) {
            Ok(s) => return s,
            Err(e) if Instant::now() < end => {
                eprintln!("rebinding {port}: {e}; retrying");
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("cannot rebind {port}: {e}"),
        }
    }
}

#[test]
fn a_receiver_that_goes_away_and_comes_back_gets_the_stream_again() {
    let sk = Skeleton::kinect_v2();
    let frames = osc_support::frames(30, 1);
    let first = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = first.local_addr().unwrap().port();
    let mut sink =
        sink::build(&SinkConfig::parse_flag(&format!("127.0.0.1:{port},moodcast")).unwrap())
            .unwrap();

    // The sender streams at 200 frames/s on its own thread, whatever the receiver does.
    let running = Arc::new(AtomicBool::new(true));
    let sent = Arc::new(AtomicU64::new(0));
    let sender = {
        let (running, sent) = (running.clone(), sent.clone());
        std::thread::spawn(move || {
            let mut slowest = Duration::ZERO;
            let mut k = 0u64;
            while running.load(Ordering::Relaxed) {
                let mut f = frames[(k % 30) as usize].clone();
                f.seq = k;
                f.time_us = k as i64 * 5_000;
                let t = Instant::now();
                sink.send(&f, &sk);
                slowest = slowest.max(t.elapsed());
                k += 1;
                sent.store(k, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(5));
            }
            (sink.stats(), slowest)
        })
    };

    // Phase 1: the receiver is up.
    let stop = Arc::new(AtomicBool::new(false));
    let rx1 = {
        let stop = stop.clone();
        std::thread::spawn(move || receive(first, stop))
    };
    std::thread::sleep(Duration::from_millis(300));
    stop.store(true, Ordering::Relaxed);
    let before = rx1.join().unwrap(); // the socket is closed here: the receiver is gone

    // Phase 2: nobody listens for a while.
    let gone_at = sent.load(Ordering::Relaxed);
    std::thread::sleep(Duration::from_millis(300));
    let back_at = sent.load(Ordering::Relaxed);

    // Phase 3: the receiver is back on the same port.
    let stop = Arc::new(AtomicBool::new(false));
    let again = rebind(port);
    let rx2 = {
        let stop = stop.clone();
        std::thread::spawn(move || receive(again, stop))
    };
    std::thread::sleep(Duration::from_millis(300));
    running.store(false, Ordering::Relaxed);
    let (stats, slowest) = sender.join().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    stop.store(true, Ordering::Relaxed);
    let after = rx2.join().unwrap();

    eprintln!(
        "{stats:?}; slowest send {slowest:?}; {} received before, {} after",
        before.len(),
        after.len()
    );
    assert!(
        before.len() >= 20,
        "delivery before the receiver went away: {}",
        before.len()
    );
    assert!(
        back_at - gone_at >= 20,
        "the stream went on while nobody listened: {} frames",
        back_at - gone_at
    );
    assert!(
        stats.send_errors > 0,
        "refused sends are counted: {stats:?}"
    );
    assert!(after.len() >= 20, "delivery resumed: {}", after.len());
    assert!(
        after.iter().all(|&s| s as u64 >= back_at),
        "only new frames after the restart"
    );
    assert!(
        slowest < Duration::from_millis(50),
        "a send never blocks: slowest {slowest:?}"
    );
    assert_eq!(stats.frames, sent.load(Ordering::Relaxed));
}
