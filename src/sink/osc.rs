//! A small OSC 1.0 encoder that writes into reusable buffers.
//!
//! Every schema builds its messages once ([`Message::new`]: address, type tags and
//! argument slots laid out in their final byte form) and then only overwrites the
//! argument bytes in place each frame ([`Message::set_f32`], [`Message::set_i32`], ...).
//! [`Packets`] copies the messages of one frame into bundles (or plain datagrams) in one
//! reusable byte buffer, starting a new bundle whenever the next message would make the
//! datagram longer than [`MAX_DATAGRAM`] bytes. After the first frames have grown the
//! buffers to their working size nothing here allocates. (`rosc`'s encoder allocates a
//! `Vec` per message and per packet, which is why this exists; the tests decode
//! everything written here with `rosc::decoder`.)
//!
//! The binary format (OSC 1.0): a message is the address string, the type tag string
//! (`,` then one letter per argument), then the arguments; strings are NUL-terminated and
//! padded with NULs to a multiple of 4 bytes, numbers are big-endian. A bundle is the
//! string `#bundle`, an 8-byte NTP timetag, then each element as a big-endian `i32` size
//! followed by the element's bytes.

/// The largest UDP payload that crosses an Ethernet link without IP fragmentation:
/// 1500 bytes MTU − 20 bytes IPv4 header − 8 bytes UDP header.
pub const MAX_DATAGRAM: usize = 1472;

/// Bytes a bundle spends before its first element: `#bundle\0` and the timetag.
const BUNDLE_HEADER: usize = 16;

/// Seconds from the NTP epoch (1900-01-01) to the Unix epoch (1970-01-01).
const NTP_UNIX_OFFSET_S: u64 = 2_208_988_800;

/// An OSC timetag: NTP time, 32 bits of seconds since 1900 and 32 bits of fraction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timetag(pub u64);

impl Timetag {
    /// "Immediately" (the special value 1): for frames without a capture time.
    pub const IMMEDIATE: Timetag = Timetag(1);

    /// The timetag of a wall-clock instant given in microseconds since the Unix epoch.
    pub fn from_unix_us(unix_us: u64) -> Timetag {
        let seconds = unix_us / 1_000_000 + NTP_UNIX_OFFSET_S;
        let micros = unix_us % 1_000_000;
        let fraction = (micros << 32) / 1_000_000;
        Timetag((seconds << 32) | fraction)
    }

    /// Back to microseconds since the Unix epoch (`None` for times before 1970, such as
    /// [`Timetag::IMMEDIATE`]).
    pub fn to_unix_us(self) -> Option<u64> {
        let seconds = (self.0 >> 32).checked_sub(NTP_UNIX_OFFSET_S)?;
        let micros = ((self.0 & 0xffff_ffff) * 1_000_000 + (1 << 31)) >> 32;
        Some(seconds * 1_000_000 + micros)
    }
}

/// The value an argument slot starts with in [`Message::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arg<'a> {
    /// `i`: 32-bit integer.
    Int(i32),
    /// `f`: 32-bit float.
    Float(f32),
    /// `d`: 64-bit float.
    Double(f64),
    /// `s`: string (ASCII, no NUL).
    Str(&'a str),
}

impl Arg<'_> {
    fn tag(&self) -> u8 {
        match self {
            Arg::Int(_) => b'i',
            Arg::Float(_) => b'f',
            Arg::Double(_) => b'd',
            Arg::Str(_) => b's',
        }
    }
}

/// Why a message could not be built: a string that OSC cannot carry.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OscError {
    /// Addresses and string arguments must be non-empty ASCII without NUL bytes.
    #[error("OSC string {0:?} must be ASCII without NUL bytes (addresses also non-empty)")]
    BadString(String),
}

/// One argument slot: where its bytes start and what type it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Slot {
    offset: usize,
    tag: u8,
}

/// An OSC message in its encoded form, with argument slots that are overwritten in place.
///
/// Setters with a slot index that does not exist, or of another type, do nothing (the
/// schemas use fixed indices; a mistake shows in their tests, never as a panic).
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    bytes: Vec<u8>,
    slots: Vec<Slot>,
}

/// Appends `s` NUL-terminated and padded to a multiple of 4.
fn put_padded_str(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(s.as_bytes());
    let pad = 4 - s.len() % 4;
    out.extend_from_slice(&[0u8; 4][..pad]);
}

/// Length of `s` once NUL-terminated and padded.
fn padded_len(len: usize) -> usize {
    (len / 4 + 1) * 4
}

fn check_str(s: &str, allow_empty: bool) -> Result<(), OscError> {
    if (!allow_empty && s.is_empty()) || !s.is_ascii() || s.bytes().any(|b| b == 0) {
        return Err(OscError::BadString(s.to_string()));
    }
    Ok(())
}

impl Message {
    /// Lays out a message with `address` and one slot per argument, filled with the
    /// arguments' values. The address should start with `/` (OSC 1.0); NI mate's joint
    /// addresses do not, so this is not enforced.
    pub fn new(address: &str, args: &[Arg<'_>]) -> Result<Message, OscError> {
        check_str(address, false)?;
        let mut bytes = Vec::with_capacity(64 + 8 * args.len());
        put_padded_str(&mut bytes, address);
        bytes.push(b',');
        bytes.extend(args.iter().map(Arg::tag));
        let tags_len = 1 + args.len();
        bytes.extend_from_slice(&[0u8; 4][..4 - tags_len % 4]);
        let mut slots = Vec::with_capacity(args.len());
        for a in args {
            slots.push(Slot {
                offset: bytes.len(),
                tag: a.tag(),
            });
            match *a {
                Arg::Int(v) => bytes.extend_from_slice(&v.to_be_bytes()),
                Arg::Float(v) => bytes.extend_from_slice(&v.to_be_bytes()),
                Arg::Double(v) => bytes.extend_from_slice(&v.to_be_bytes()),
                Arg::Str(s) => {
                    check_str(s, true)?;
                    put_padded_str(&mut bytes, s);
                }
            }
        }
        Ok(Message { bytes, slots })
    }

    /// The encoded message.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// Encoded length in bytes (a multiple of 4).
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Always false: a message has at least an address.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    fn slot(&self, index: usize, tag: u8) -> Option<usize> {
        self.slots
            .get(index)
            .filter(|s| s.tag == tag)
            .map(|s| s.offset)
    }

    /// Overwrites float argument `index`.
    pub fn set_f32(&mut self, index: usize, v: f32) {
        if let Some(o) = self.slot(index, b'f') {
            self.bytes[o..o + 4].copy_from_slice(&v.to_be_bytes());
        }
    }

    /// Overwrites floats `first..first + values.len()` (e.g. a position and a quaternion).
    pub fn set_f32s(&mut self, first: usize, values: &[f32]) {
        for (k, v) in values.iter().enumerate() {
            self.set_f32(first + k, *v);
        }
    }

    /// Overwrites integer argument `index`.
    pub fn set_i32(&mut self, index: usize, v: i32) {
        if let Some(o) = self.slot(index, b'i') {
            self.bytes[o..o + 4].copy_from_slice(&v.to_be_bytes());
        }
    }

    /// Overwrites double argument `index`.
    pub fn set_f64(&mut self, index: usize, v: f64) {
        if let Some(o) = self.slot(index, b'd') {
            self.bytes[o..o + 8].copy_from_slice(&v.to_be_bytes());
        }
    }

    /// Replaces string argument `index`. When the padded length stays the same this is in
    /// place; otherwise the bytes after it move (and the buffer may grow once). A string
    /// OSC cannot carry (non-ASCII, NUL) is refused and the old value stays.
    pub fn set_str(&mut self, index: usize, s: &str) -> Result<(), OscError> {
        check_str(s, true)?;
        let Some(offset) = self.slot(index, b's') else {
            return Ok(());
        };
        let old_len = self.bytes[offset..]
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(0);
        let (old_padded, new_padded) = (padded_len(old_len), padded_len(s.len()));
        let tail_start = offset + old_padded;
        if new_padded != old_padded {
            let old_total = self.bytes.len();
            let new_total = old_total - old_padded + new_padded;
            if new_padded > old_padded {
                self.bytes.resize(new_total, 0);
                self.bytes
                    .copy_within(tail_start..old_total, offset + new_padded);
            } else {
                self.bytes
                    .copy_within(tail_start..old_total, offset + new_padded);
                self.bytes.truncate(new_total);
            }
            for slot in &mut self.slots[index + 1..] {
                slot.offset = slot.offset + new_padded - old_padded;
            }
        }
        self.bytes[offset..offset + new_padded].fill(0);
        self.bytes[offset..offset + s.len()].copy_from_slice(s.as_bytes());
        Ok(())
    }
}

/// How a frame's messages are packed into datagrams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Packing {
    /// OSC bundles with the frame's timetag, as many messages per datagram as fit.
    Bundles,
    /// One plain message per datagram (for receivers that do not parse bundles, such as
    /// NI mate's Blender add-on).
    Messages,
}

/// The datagrams of one frame, in one reusable buffer.
#[derive(Debug, Clone)]
pub struct Packets {
    buf: Vec<u8>,
    /// End offset in `buf` of each finished datagram.
    ends: Vec<usize>,
    /// Start of the datagram being filled, when one is open.
    open: Option<usize>,
    packing: Packing,
    timetag: Timetag,
    max_datagram: usize,
    oversized: u64,
}

impl Packets {
    /// Empty packets with room for a typical frame (no allocation until a frame needs more).
    pub fn new(packing: Packing) -> Packets {
        Packets::with_limit(packing, MAX_DATAGRAM)
    }

    /// Like [`Packets::new`] with another datagram size limit (bytes, at least 64).
    pub fn with_limit(packing: Packing, max_datagram: usize) -> Packets {
        Packets {
            buf: Vec::with_capacity(16 * 1024),
            ends: Vec::with_capacity(64),
            open: None,
            packing,
            timetag: Timetag::IMMEDIATE,
            max_datagram: max_datagram.max(64),
            oversized: 0,
        }
    }

    /// Starts a new frame: forgets the previous datagrams, keeps the buffers.
    pub fn begin(&mut self, timetag: Timetag) {
        self.buf.clear();
        self.ends.clear();
        self.open = None;
        self.timetag = timetag;
    }

    fn close(&mut self) {
        if self.open.take().is_some() {
            self.ends.push(self.buf.len());
        }
    }

    /// Appends one message to the frame, starting a new datagram when it would not fit.
    /// A message too large for any datagram is still sent alone and counted in
    /// [`Packets::oversized`].
    pub fn push(&mut self, message: &Message) {
        let bytes = message.as_bytes();
        match self.packing {
            Packing::Messages => {
                if bytes.len() > self.max_datagram {
                    self.oversized += 1;
                }
                self.buf.extend_from_slice(bytes);
                self.ends.push(self.buf.len());
            }
            Packing::Bundles => {
                if let Some(start) = self.open
                    && self.buf.len() - start + 4 + bytes.len() > self.max_datagram
                {
                    self.close();
                }
                if self.open.is_none() {
                    self.open = Some(self.buf.len());
                    self.buf.extend_from_slice(b"#bundle\0");
                    self.buf.extend_from_slice(&self.timetag.0.to_be_bytes());
                }
                if BUNDLE_HEADER + 4 + bytes.len() > self.max_datagram {
                    self.oversized += 1;
                }
                self.buf
                    .extend_from_slice(&(bytes.len() as i32).to_be_bytes());
                self.buf.extend_from_slice(bytes);
            }
        }
    }

    /// Ends the frame (closes the open bundle).
    pub fn finish(&mut self) {
        self.close();
    }

    /// Number of finished datagrams.
    pub fn len(&self) -> usize {
        self.ends.len()
    }

    /// True when the frame produced no datagram.
    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    /// The finished datagrams, in order.
    pub fn iter(&self) -> impl Iterator<Item = &[u8]> + '_ {
        let starts = std::iter::once(0).chain(self.ends.iter().copied());
        starts
            .zip(self.ends.iter().copied())
            .map(|(a, b)| &self.buf[a..b])
    }

    /// Total bytes of the finished datagrams.
    pub fn total_bytes(&self) -> usize {
        self.ends.last().copied().unwrap_or(0)
    }

    /// Messages so far that did not fit in a datagram of the size limit on their own.
    pub fn oversized(&self) -> u64 {
        self.oversized
    }

    /// The size limit, bytes.
    pub fn max_datagram(&self) -> usize {
        self.max_datagram
    }

    /// How messages are packed.
    pub fn packing(&self) -> Packing {
        self.packing
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rosc::{OscPacket, OscType};

    fn decode(bytes: &[u8]) -> OscPacket {
        rosc::decoder::decode_udp(bytes).expect("rosc decodes it").1
    }

    #[test]
    fn a_message_decodes_with_rosc_after_in_place_updates() {
        let mut m = Message::new(
            "/joint",
            &[
                Arg::Str("l_hand"),
                Arg::Int(1),
                Arg::Float(0.0),
                Arg::Double(0.0),
            ],
        )
        .unwrap();
        assert_eq!(m.len() % 4, 0);
        m.set_i32(1, 7);
        m.set_f32(2, 1.25);
        m.set_f64(3, -2.5e9);
        // Wrong type or index: ignored.
        m.set_f32(1, 9.0);
        m.set_i32(17, 3);
        let OscPacket::Message(msg) = decode(m.as_bytes()) else {
            panic!("expected a message")
        };
        assert_eq!(msg.addr, "/joint");
        assert_eq!(
            msg.args,
            vec![
                OscType::String("l_hand".into()),
                OscType::Int(7),
                OscType::Float(1.25),
                OscType::Double(-2.5e9)
            ]
        );
    }

    #[test]
    fn strings_change_length_and_later_slots_follow() {
        let mut m = Message::new("/s", &[Arg::Str("abc"), Arg::Float(1.0), Arg::Str("x")]).unwrap();
        for s in ["", "abcd", "a much longer emotion name", "sad", "abc"] {
            m.set_str(0, s).unwrap();
            m.set_f32(1, s.len() as f32);
            let OscPacket::Message(msg) = decode(m.as_bytes()) else {
                panic!()
            };
            assert_eq!(
                msg.args,
                vec![
                    OscType::String(s.into()),
                    OscType::Float(s.len() as f32),
                    OscType::String("x".into())
                ],
                "{s:?}"
            );
        }
        assert!(m.set_str(0, "caf\u{e9}").is_err());
        assert!(Message::new("", &[]).is_err());
        assert!(Message::new("/a\0b", &[]).is_err());
    }

    #[test]
    fn timetags_are_ntp_and_round_trip() {
        // 2001-09-09T01:46:40Z = 1e9 s after the Unix epoch.
        let t = Timetag::from_unix_us(1_000_000_000_500_000);
        assert_eq!(t.0 >> 32, 1_000_000_000 + 2_208_988_800);
        assert_eq!(t.0 & 0xffff_ffff, 1 << 31);
        assert_eq!(t.to_unix_us(), Some(1_000_000_000_500_000));
        for us in [0u64, 1, 999_999, 1_700_000_000_123_456] {
            assert_eq!(Timetag::from_unix_us(us).to_unix_us(), Some(us));
        }
        assert_eq!(Timetag::IMMEDIATE.to_unix_us(), None);
    }

    #[test]
    fn bundles_split_at_the_limit_and_keep_every_message_in_order() {
        let mut p = Packets::new(Packing::Bundles);
        let tag = Timetag::from_unix_us(1_700_000_000_000_000);
        let mut m = Message::new(
            "/moodcast/joint",
            &[Arg::Int(0), Arg::Str("ShoulderRight"), Arg::Float(0.0)],
        )
        .unwrap();
        for round in 0..2 {
            p.begin(tag);
            for i in 0..100 {
                m.set_i32(0, i + round);
                p.push(&m);
            }
            p.finish();
            assert!(p.len() > 1);
            let mut next = round;
            for d in p.iter() {
                assert!(d.len() <= MAX_DATAGRAM, "{}", d.len());
                let OscPacket::Bundle(b) = decode(d) else {
                    panic!("expected a bundle")
                };
                assert_eq!(
                    b.timetag,
                    rosc::OscTime::from(((tag.0 >> 32) as u32, tag.0 as u32))
                );
                for c in b.content {
                    let OscPacket::Message(msg) = c else { panic!() };
                    assert_eq!(msg.args[0], OscType::Int(next));
                    next += 1;
                }
            }
            assert_eq!(next, 100 + round);
        }
        assert_eq!(p.oversized(), 0);
    }

    #[test]
    fn plain_packing_sends_one_message_per_datagram() {
        let mut p = Packets::new(Packing::Messages);
        let m = Message::new("Head", &[Arg::Float(1.0), Arg::Float(2.0), Arg::Float(3.0)]).unwrap();
        p.begin(Timetag::IMMEDIATE);
        p.push(&m);
        p.push(&m);
        p.finish();
        assert_eq!(p.len(), 2);
        assert!(p.iter().all(|d| d == m.as_bytes()));
        assert_eq!(p.total_bytes(), 2 * m.len());
    }

    /// An argument for the property test (owned, so proptest can make it).
    #[derive(Debug, Clone)]
    enum AnyArg {
        I(i32),
        F(f32),
        D(f64),
        S(String),
    }

    fn any_arg() -> impl proptest::strategy::Strategy<Value = AnyArg> {
        use proptest::prelude::*;
        prop_oneof![
            any::<i32>().prop_map(AnyArg::I),
            (-1e6f32..1e6).prop_map(AnyArg::F),
            (-1e12f64..1e12).prop_map(AnyArg::D),
            "[a-zA-Z0-9_/ -]{0,20}".prop_map(AnyArg::S),
        ]
    }

    proptest::proptest! {
        /// Any message, with any values set in place afterwards, decodes with rosc to
        /// exactly those values; any number of them splits into bundles under the limit.
        #[test]
        fn in_place_messages_decode_as_set(
            address in "/[a-zA-Z0-9_/]{0,30}",
            initial in proptest::collection::vec(any_arg(), 0..12),
            updates in proptest::collection::vec(any_arg(), 0..12),
            copies in 1usize..60,
        ) {
            let args: Vec<Arg<'_>> = initial
                .iter()
                .map(|a| match a {
                    AnyArg::I(v) => Arg::Int(*v),
                    AnyArg::F(v) => Arg::Float(*v),
                    AnyArg::D(v) => Arg::Double(*v),
                    AnyArg::S(v) => Arg::Str(v),
                })
                .collect();
            let mut m = Message::new(&address, &args).unwrap();
            let mut want: Vec<OscType> = initial
                .iter()
                .map(|a| match a {
                    AnyArg::I(v) => OscType::Int(*v),
                    AnyArg::F(v) => OscType::Float(*v),
                    AnyArg::D(v) => OscType::Double(*v),
                    AnyArg::S(v) => OscType::String(v.clone()),
                })
                .collect();
            for (k, u) in updates.iter().enumerate().take(want.len()) {
                match (u, &want[k]) {
                    (AnyArg::I(v), OscType::Int(_)) => { m.set_i32(k, *v); want[k] = OscType::Int(*v); }
                    (AnyArg::F(v), OscType::Float(_)) => { m.set_f32(k, *v); want[k] = OscType::Float(*v); }
                    (AnyArg::D(v), OscType::Double(_)) => { m.set_f64(k, *v); want[k] = OscType::Double(*v); }
                    (AnyArg::S(v), OscType::String(_)) => { m.set_str(k, v).unwrap(); want[k] = OscType::String(v.clone()); }
                    _ => {}
                }
            }
            proptest::prop_assert_eq!(m.len() % 4, 0);
            let OscPacket::Message(msg) = decode(m.as_bytes()) else { panic!("a message") };
            proptest::prop_assert_eq!(&msg.addr, &address);
            proptest::prop_assert_eq!(&msg.args, &want);
            let mut p = Packets::new(Packing::Bundles);
            p.begin(Timetag::from_unix_us(1_700_000_000_000_000));
            for _ in 0..copies {
                p.push(&m);
            }
            p.finish();
            let mut seen = 0;
            for d in p.iter() {
                proptest::prop_assert!(d.len() <= MAX_DATAGRAM);
                let OscPacket::Bundle(b) = decode(d) else { panic!("a bundle") };
                seen += b.content.len();
            }
            proptest::prop_assert_eq!(seen, copies);
        }
    }

    #[test]
    fn a_message_larger_than_the_limit_is_counted() {
        let mut p = Packets::with_limit(Packing::Bundles, 64);
        let big = Message::new("/big", &[Arg::Str(&"x".repeat(80))]).unwrap();
        p.begin(Timetag::IMMEDIATE);
        p.push(&big);
        p.finish();
        assert_eq!(p.len(), 1);
        assert_eq!(p.oversized(), 1);
    }
}
