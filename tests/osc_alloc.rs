//! Messages are built once and updated in place: after a warm-up, encoding and sending a
//! frame allocates nothing, in every schema (a counting global allocator watches).

mod alloc_support;
mod osc_support;

use alloc_support::allocations_during;
use moodcast::sink::{self, SinkConfig};
use moodcast::skeleton::Skeleton;
use std::net::UdpSocket;

#[test]
fn steady_state_sending_allocates_nothing_in_any_schema() {
    let sk = Skeleton::kinect_v2();
    let frames = osc_support::frames(300, 3);
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = rx.local_addr().unwrap().port();
    // Drain the receiver so that sends never fail (a failure logs a warning).
    rx.set_nonblocking(true).unwrap();
    for flag in [
        "moodcast",
        "osceleton,osceleton.confidence=true",
        "vmc",
        "vrchat,vrchat.avatar_height_m=1.6",
        "nimate,nimate.orientation=true,nimate.user_suffix=true,bodies=all",
        "moodcast,coordinates=unity,bodies=4,max_rate_hz=12",
    ] {
        let mut s =
            sink::build(&SinkConfig::parse_flag(&format!("127.0.0.1:{port},{flag}")).unwrap())
                .unwrap();
        let mut buf = [0u8; 2048];
        for f in &frames[..100] {
            s.send(f, &sk);
            while rx.recv(&mut buf).is_ok() {}
        }
        let mut n = 0;
        for f in &frames[100..] {
            n += allocations_during(|| s.send(f, &sk));
            while rx.recv(&mut buf).is_ok() {}
        }
        assert_eq!(n, 0, "{flag}: {n} allocations in 200 frames");
        assert_eq!(s.stats().send_errors, 0, "{flag}");
    }
}
