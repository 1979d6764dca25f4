//! The performer's controls on the control port and the keyboard: calibrate, recentre and
//! mirror ([`PerformerCommand`]), carried out through [`PerformerControls`] (no queue:
//! each is a flag or a counter the process thread reads before the next frame).
//!
//! OSC (the control port's, beside `/moodcast/emotion` ...):
//! - `/moodcast/calibrate [s pose]` — calibrate every body in view over the next second,
//!   the performer standing straight (`stand`, the default) or in a T-pose (`tpose`);
//! - `/moodcast/recentre` (or `/moodcast/recenter`) — the origin under the performer;
//! - `/moodcast/mirror i` — 1 mirrored, 0 not (bools, floats and `"true"` too);
//! - `/VMC/Ext/Set/Calib/Exec i mode` — VMC's calibration request (any mode: normal, MR
//!   hand, MR floor) is a calibration; `/VMC/Ext/Set/Calib/Ready` is taken and ignored.
//!
//! Keys: `c` calibrate (standing), `t` calibrate (T-pose), `r` recentre, `m` mirror on/off.

use super::Malformed;
use crate::post::calibration::{CalibrationPose, PerformerCommand, PerformerControls};
use crate::settings::echo_text as shorten;
use rosc::{OscMessage, OscType};

/// The addresses of the performer's controls (for the "expected" of an unknown address).
pub const ADDRESSES: &str = "/moodcast/calibrate, /moodcast/recentre, /moodcast/mirror";

/// A 0/1 switch as the control port takes them (`/moodcast/bypass`, `/moodcast/mirror`).
pub fn switch_of(args: &[OscType]) -> Option<bool> {
    match args {
        [OscType::Int(i @ (0 | 1))] => Some(*i == 1),
        [OscType::Long(i @ (0 | 1))] => Some(*i == 1),
        [OscType::Bool(b)] => Some(*b),
        [OscType::Float(f)] if *f == 0.0 || *f == 1.0 => Some(*f == 1.0),
        [OscType::Double(f)] if *f == 0.0 || *f == 1.0 => Some(*f == 1.0),
        [OscType::String(s)] => match s.trim().to_ascii_lowercase().as_str() {
            "1" | "true" => Some(true),
            "0" | "false" => Some(false),
            _ => None,
        },
        _ => None,
    }
}

/// The performer's command of one OSC message: `None` when its address is not one of
/// theirs, `Some(Ok(None))` for a message taken without a command (VMC's `Calib/Ready`).
pub fn command_of(message: &OscMessage) -> Option<Result<Option<PerformerCommand>, Malformed>> {
    let wrong = |expected: &'static str| Malformed::Arguments {
        addr: message.addr.clone(),
        found: shorten(&format!("{:?}", message.args)),
        expected,
    };
    Some(match message.addr.as_str() {
        "/moodcast/calibrate" => match message.args.as_slice() {
            [] => Ok(Some(PerformerCommand::Calibrate(CalibrationPose::Stand))),
            [OscType::String(s)] => CalibrationPose::from_name(s)
                .map(|p| Some(PerformerCommand::Calibrate(p)))
                .ok_or_else(|| wrong("nothing, or one string: stand or tpose")),
            _ => Err(wrong("nothing, or one string: stand or tpose")),
        },
        "/moodcast/recentre" | "/moodcast/recenter" => match message.args.as_slice() {
            [] => Ok(Some(PerformerCommand::Recentre)),
            _ => Err(wrong("no arguments")),
        },
        "/moodcast/mirror" => switch_of(&message.args)
            .map(|on| Some(PerformerCommand::Mirror(on)))
            .ok_or_else(|| wrong("one of 0, 1, true, false (1 = mirrored)")),
        "/VMC/Ext/Set/Calib/Exec" => match message.args.as_slice() {
            [] | [OscType::Int(_)] => Ok(Some(PerformerCommand::Calibrate(CalibrationPose::TPose))),
            _ => Err(wrong("one int (the calibration mode)")),
        },
        "/VMC/Ext/Set/Calib/Ready" => Ok(None),
        _ => return None,
    })
}

/// What a key does (`c`, `t`, `r`, `m`), given whether mirroring is on now.
pub fn key_command(key: u8, controls: &PerformerControls) -> Option<PerformerCommand> {
    match key {
        b'c' | b'C' => Some(PerformerCommand::Calibrate(CalibrationPose::Stand)),
        b't' | b'T' => Some(PerformerCommand::Calibrate(CalibrationPose::TPose)),
        b'r' | b'R' => Some(PerformerCommand::Recentre),
        b'm' | b'M' => Some(PerformerCommand::Mirror(!controls.mirrored())),
        _ => None,
    }
}

/// The keys' help, appended to the style keys'.
pub const KEY_HELP: &str = "c calibrate, t calibrate (T-pose), r recentre, m mirror";

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(addr: &str, args: Vec<OscType>) -> OscMessage {
        OscMessage {
            addr: addr.into(),
            args,
        }
    }

    #[test]
    fn the_performer_addresses_and_keys() {
        use PerformerCommand as P;
        let cases = [
            (
                msg("/moodcast/calibrate", vec![]),
                P::Calibrate(CalibrationPose::Stand),
            ),
            (
                msg("/moodcast/calibrate", vec![OscType::String("TPose".into())]),
                P::Calibrate(CalibrationPose::TPose),
            ),
            (msg("/moodcast/recenter", vec![]), P::Recentre),
            (
                msg("/moodcast/mirror", vec![OscType::Int(1)]),
                P::Mirror(true),
            ),
            (
                msg("/VMC/Ext/Set/Calib/Exec", vec![OscType::Int(0)]),
                P::Calibrate(CalibrationPose::TPose),
            ),
        ];
        for (m, want) in cases {
            assert_eq!(command_of(&m), Some(Ok(Some(want))), "{}", m.addr);
        }
        assert_eq!(
            command_of(&msg("/VMC/Ext/Set/Calib/Ready", vec![])),
            Some(Ok(None))
        );
        assert_eq!(command_of(&msg("/moodcast/emotion", vec![])), None);
        let e = command_of(&msg(
            "/moodcast/calibrate",
            vec![OscType::String("sit".into())],
        ))
        .unwrap()
        .unwrap_err();
        assert!(e.to_string().contains("stand or tpose"), "{e}");
        let e = command_of(&msg("/moodcast/mirror", vec![OscType::Int(2)]))
            .unwrap()
            .unwrap_err();
        assert!(e.to_string().contains("/moodcast/mirror"), "{e}");
        let controls = PerformerControls::new(false);
        assert_eq!(key_command(b'm', &controls), Some(P::Mirror(true)));
        controls.apply(P::Mirror(true));
        assert_eq!(key_command(b'm', &controls), Some(P::Mirror(false)));
        assert_eq!(key_command(b'r', &controls), Some(P::Recentre));
        assert_eq!(key_command(b'x', &controls), None);
    }
}
