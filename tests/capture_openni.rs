//! OpenNI2 through the bindgen bindings and moodcast's safe wrapper, against the
//! system's libOpenNI2 (Debian `libopenni2-0`) and its drivers: no camera is attached in
//! CI, and Debian's DummyDevice driver provides a device at the URI "Dummy".
//! One test function: OpenNI2 is process-global, and opening "Dummy" adds it to the
//! device list, so the steps must run in this order.
#![cfg(feature = "kinect")]

use moodcast::capture::openni::{OpenNi, OpenNiError, SensorKind};

#[test]
fn initialize_list_open_dummy_and_fail_clearly_on_missing_devices() {
    let openni = OpenNi::initialize().expect("OpenNI2 initializes");
    let v = openni.version();
    assert_eq!((v.major, v.minor), (2, 2), "OpenNI2 2.2 expected, got {v}");

    // No camera here: the list is empty (a developer's own camera is allowed outside CI).
    let devices = openni.devices().expect("device list");
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        assert!(
            devices.is_empty(),
            "CI has no camera, yet OpenNI2 lists {devices:?}"
        );
    }
    if devices.is_empty() {
        // Empty URI = first device: with none, the error says what to install.
        let e = openni.open("").unwrap_err();
        assert!(matches!(e, OpenNiError::NoDevice), "{e}");
        let text = e.to_string();
        for needle in [
            "libfreenect",
            "libfreenect2",
            "Orbbec",
            "Kinect v1",
            "Kinect v2",
            "Drivers",
        ] {
            assert!(text.contains(needle), "missing {needle:?} in: {text}");
        }
    }

    // A URI nobody serves: a clear error naming it and OpenNI2's reason.
    let e = openni.open("freenect://0").unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, OpenNiError::Open { .. }), "{text}");
    assert!(
        text.contains("freenect://0")
            && text.contains("ONI_STATUS_NO_DEVICE")
            && text.contains("Couldn't open"),
        "{text}"
    );
    assert!(matches!(
        openni.open("bad\0uri"),
        Err(OpenNiError::BadUri(_))
    ));

    // Debian's Dummy driver: opened by its URI only, one 320x240 @ 30 Hz colour (RGB888)
    // and depth (1 mm) mode each, no IR; vendor "Table Tennis", empty name.
    let dummy = openni.open("Dummy").expect("the Dummy device opens");
    let info = dummy.info().clone();
    assert_eq!(info.uri, "Dummy");
    assert_eq!(info.vendor, "Table Tennis");
    assert!(info.driver().contains("Dummy"));
    let sensors = dummy.sensors();
    let kinds: Vec<SensorKind> = sensors.iter().map(|s| s.kind).collect();
    assert_eq!(kinds, vec![SensorKind::Color, SensorKind::Depth]);
    for s in &sensors {
        assert_eq!(s.modes.len(), 1);
        let m = s.modes[0];
        assert_eq!((m.width, m.height, m.fps), (320, 240, 30));
    }
    assert_eq!(sensors[0].modes[0].format_name(), "RGB888");
    assert_eq!(sensors[1].modes[0].format_name(), "depth 1 mm");
    // Once open, it is listed.
    assert!(openni.devices().unwrap().iter().any(|d| d.uri == "Dummy"));

    // The C++ openni::Device object NiTE2 is given: the handle and info, not owning.
    let cpp = dummy.cpp_device();
    assert_eq!(cpp.fields().m_device, dummy.raw_handle());
    assert!(!cpp.fields().m_isOwner);
    assert!(cpp.fields().m_pPlaybackControl.is_null());
    let depth = &cpp.fields().m_aSensorInfo[2]; // ONI_SENSOR_DEPTH = 3
    assert_eq!(depth.m_videoModes.m_count, 1);
    assert!(
        cpp.fields().m_aSensorInfo[0].m_pInfo.is_null(),
        "no IR sensor"
    );
    drop(cpp);
    drop(dummy);

    // A second initialization is counted: dropping it leaves the first working.
    let second = OpenNi::initialize().unwrap();
    drop(second);
    assert!(openni.open("Dummy").is_ok());
}
