//! The performer's controls on the control port and the keyboard: calibrate, recentre and
//! mirror ([`PerformerCommand`]), carried out through [`PerformerControls`] (no queue:
//! each is a flag or a counter the process thread reads before the next frame).
//!
//! OSC (the control port's, beside `/moodcast/emotion` ...):
//! - `/moodcast/calibrate [s pose]` — calibrate every body in view over the next second,
//!   the performer standing straight (`stand`, the default) or in a T-pose (`tpose`);
//! - `/moodcast/recentre` (or `/moodcast/recenter`) — the origin under the performer;
//! - `/moodcast/mirror i` — 1 mirrored, 0 not (bools, floats and `"true"` too);
//! - `/moodcast/smoothing f` — the smoothing knob for every target, 0 (off) to 1 (the
//!   heaviest), mapped onto the One Euro filter's minimum cutoff and beta
//!   ([`crate::post::smoothing::knob_params`]); `/moodcast/smoothing/min_cutoff f` (Hz,
//!   > 0) and `/moodcast/smoothing/beta f` (>= 0) set those directly;
//! - `/VMC/Ext/Set/Calib/Exec i mode` — VMC's calibration request (any mode: normal, MR
//!   hand, MR floor) is a calibration; `/VMC/Ext/Set/Calib/Ready` is taken and ignored.
//!
//! Keys: `c` calibrate (standing), `t` calibrate (T-pose), `r` recentre, `m` mirror on/off,
//! `[` / `]` smoothing −/+ 0.1.

use super::malformed::Malformed;
use crate::post::calibration::{CalibrationPose, PerformerCommand, PerformerControls};
use crate::settings::echo_text as shorten;
use rosc::{OscMessage, OscType};

/// The addresses of the performer's controls (for the "expected" of an unknown address).
pub use super::malformed::PERFORMER_ADDRESSES as ADDRESSES;

/// The keys' smoothing step.
pub const SMOOTHING_STEP: f64 = 0.1;

/// One number in `range` (ints and doubles too), or `None`.
fn number_in(args: &[OscType], ok: impl Fn(f64) -> bool) -> Option<f64> {
    let [arg] = args else { return None };
    crate::capture::osc_in::number(arg).filter(|v| v.is_finite() && ok(*v))
}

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
        "/moodcast/smoothing" => number_in(&message.args, |v| (0.0..=1.0).contains(&v))
            .map(|k| Some(PerformerCommand::Smoothing(k)))
            .ok_or_else(|| wrong("one number, 0 (off) to 1 (the heaviest)")),
        "/moodcast/smoothing/min_cutoff" => number_in(&message.args, |v| v > 0.0 && v <= 100.0)
            .map(|hz| Some(PerformerCommand::SmoothingCutoff(hz)))
            .ok_or_else(|| wrong("one frequency, Hz (0 < f <= 100)")),
        "/moodcast/smoothing/beta" => number_in(&message.args, |v| (0.0..=100.0).contains(&v))
            .map(|b| Some(PerformerCommand::SmoothingBeta(b)))
            .ok_or_else(|| wrong("one number, 0..100")),
        "/VMC/Ext/Set/Calib/Exec" => match message.args.as_slice() {
            [] | [OscType::Int(_)] => Ok(Some(PerformerCommand::Calibrate(CalibrationPose::TPose))),
            _ => Err(wrong("one int (the calibration mode)")),
        },
        "/VMC/Ext/Set/Calib/Ready" => Ok(None),
        _ => return None,
    })
}

/// What a key does (`c`, `t`, `r`, `m`, `[`, `]`), given whether mirroring is on now and
/// the smoothing knob in effect.
pub fn key_command(key: u8, controls: &PerformerControls) -> Option<PerformerCommand> {
    let knob = controls.smoothing_knob();
    match key {
        b'[' => Some(PerformerCommand::Smoothing(
            ((knob - SMOOTHING_STEP) * 10.0).round().max(0.0) / 10.0,
        )),
        b']' => Some(PerformerCommand::Smoothing(
            ((knob + SMOOTHING_STEP) * 10.0).round().min(10.0) / 10.0,
        )),
        b'c' | b'C' => Some(PerformerCommand::Calibrate(CalibrationPose::Stand)),
        b't' | b'T' => Some(PerformerCommand::Calibrate(CalibrationPose::TPose)),
        b'r' | b'R' => Some(PerformerCommand::Recentre),
        b'm' | b'M' => Some(PerformerCommand::Mirror(!controls.mirrored())),
        _ => None,
    }
}

/// The keys' help, appended to the style keys'.
pub const KEY_HELP: &str = "c calibrate, t calibrate (T-pose), r recentre, m mirror, [/] smoothing";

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
        assert_eq!(key_command(b']', &controls), Some(P::Smoothing(0.1)));
        assert_eq!(key_command(b'[', &controls), Some(P::Smoothing(0.0)));
        controls.apply(P::Smoothing(0.95));
        assert_eq!(key_command(b']', &controls), Some(P::Smoothing(1.0)));
        assert_eq!(
            command_of(&msg("/moodcast/smoothing", vec![OscType::Float(0.5)])),
            Some(Ok(Some(P::Smoothing(0.5))))
        );
        assert_eq!(
            command_of(&msg(
                "/moodcast/smoothing/min_cutoff",
                vec![OscType::Int(2)]
            )),
            Some(Ok(Some(P::SmoothingCutoff(2.0))))
        );
        let e = command_of(&msg("/moodcast/smoothing", vec![OscType::Float(1.5)]))
            .unwrap()
            .unwrap_err();
        assert!(e.to_string().contains("0 (off) to 1"), "{e}");
    }
}
