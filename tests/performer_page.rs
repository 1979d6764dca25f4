//! The performer's controls on the monitor page, in a real browser (headless Chromium over
//! WebDriver) against `moodcast stream --monitor`: the mirror box mirrors the stream, the
//! calibrate button makes the page say `calibrating …` and then `calibrated: hips … m`, and
//! recentre is carried out (the log says so), and the smoothing slider shows the latency
//! it adds. With `MOODCAST_DOCS_SCREENSHOT=1` it also
//! writes the screenshot of the controls the README shows
//! (`docs/images/performer-controls.png`). Without Chromium it skips, saying why.

mod browser_support;
mod monitor_support;

use browser_support::Browser;
use monitor_support::{Receiver, Stream};
use serde_json::json;
use std::time::{Duration, Instant};

fn fixture() -> String {
    moodcast::testdata::fixtures()
        .join("kinect-v2/Ges01_wavehand.csv")
        .display()
        .to_string()
}

/// Waits until `script` (returning a bool) holds, saying `what` when it never does.
fn wait(browser: &Browser, script: &str, what: &str) {
    assert!(
        browser.wait_for(script, Duration::from_secs(10)),
        "{what}: the page says {}",
        browser.text("#performer")
    );
}

/// Crops a PNG to `rect` (CSS pixels × `scale`).
fn crop_png(png: &[u8], rect: [f64; 4], scale: f64) -> Vec<u8> {
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    let x0 = ((rect[0].max(0.0) * scale) as usize).min(w - 1);
    let y0 = ((rect[1].max(0.0) * scale) as usize).min(h - 1);
    let cw = ((rect[2] * scale) as usize).min(w - x0);
    let ch = ((rect[3] * scale) as usize).min(h - y0);
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, cw as u32, ch as u32);
        enc.set_color(info.color_type);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().unwrap();
        let mut data = Vec::with_capacity(cw * ch * channels);
        for y in y0..y0 + ch {
            let row = &buf[(y * w + x0) * channels..(y * w + x0 + cw) * channels];
            data.extend_from_slice(row);
        }
        writer.write_image_data(&data).unwrap();
    }
    out
}

#[test]
fn the_page_calibrates_recentres_and_mirrors() {
    let Some(browser) = Browser::start(1280, 900) else {
        return;
    };
    let rx = Receiver::start();
    let stream = Stream::start(&["--source", &fixture(), "--loop"], &rx);
    browser.goto(&stream.url());
    assert!(
        browser.wait_for(
            "const m = window.moodcastMonitor; return !!m && !!m.hello && m.statusReceived >= 1 && !document.getElementById('calibrate').disabled;",
            Duration::from_secs(20),
        ),
        "the page's performer controls never came alive"
    );
    // Mirror.
    let mirror = browser.find("#mirror");
    browser.click(&mirror);
    wait(
        &browser,
        "return document.getElementById('performer-status').textContent.includes('mirrored');",
        "mirror",
    );
    assert_eq!(stream.status()["mirror"], json!(true));
    // Calibrate: "calibrating 0.x s", then "calibrated: hips 0.xx m".
    let calibrate = browser.find("#calibrate");
    let clicked = Instant::now();
    browser.click(&calibrate);
    wait(
        &browser,
        "return document.getElementById('performer-status').textContent.startsWith('calibrat');",
        "calibrate",
    );
    wait(
        &browser,
        "return document.getElementById('performer-status').textContent.startsWith('calibrated: hips');",
        "calibrated",
    );
    let said = browser.text("#performer-status");
    eprintln!(
        "calibrate clicked -> the page says {said:?} after {:.1} s",
        clicked.elapsed().as_secs_f64()
    );
    let recentre = browser.find("#recentre");
    browser.click(&recentre);
    let end = Instant::now() + Duration::from_secs(5);
    while !stream
        .stderr()
        .iter()
        .any(|l| l.contains("control: recentre (monitor page)"))
    {
        assert!(Instant::now() < end, "{:?}", stream.stderr());
        std::thread::sleep(Duration::from_millis(50));
    }
    // Smoothing at 0.5: the page shows the latency it adds, measured.
    browser.exec(
        "const k = document.getElementById('smoothing'); k.value = '0.5'; k.dispatchEvent(new Event('change'));",
        json!([]),
    );
    wait(
        &browser,
        "return /\\+\\d+ ms latency/.test(document.getElementById('smoothing-latency').textContent);",
        "smoothing latency",
    );
    eprintln!(
        "smoothing 0.5: the page shows {:?}",
        browser.text("#smoothing-latency")
    );
    if std::env::var("MOODCAST_DOCS_SCREENSHOT").is_ok_and(|v| v == "1") {
        let rect = browser.exec(
            "const r = document.getElementById('controls').getBoundingClientRect(); return [r.x, r.y, r.width, r.height, window.devicePixelRatio];",
            json!([]),
        );
        let r: Vec<f64> = rect
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        // With a margin around the section, so the buttons' borders are in.
        let m = 8.0;
        let rect = [r[0] - m, r[1] - m, r[2] + 2.0 * m, r[3] + 2.0 * m];
        let png = crop_png(&browser.screenshot_png(), rect, r[4]);
        let path = moodcast::testdata::fixtures()
            .parent()
            .unwrap()
            .join("docs/images/performer-controls.png");
        std::fs::write(&path, png).unwrap();
        eprintln!("wrote {}", path.display());
    }
    let summary = stream.interrupt();
    assert!(
        summary["telemetry"]["control_applied"].as_u64().unwrap() >= 3,
        "{summary}"
    );
}
