//! Preview rendering: a 10 s clip at 30 fps (a synthetic Kinect v2 walk) and a stylized
//! copy as a 2-panel animated GIF (640x400, 300 frames) into memory; the same as a
//! 6-key-frame contact sheet; and the palette-mapped GIF frame encoding alone.
//!
//! `cargo bench --bench render`

#[path = "../tests/render_support/mod.rs"]
mod render_support;

use divan::counter::ItemsCount;
use divan::{Bencher, black_box};
use moodcast::render::{Panel, RenderOptions, animate_gif_to, contact_sheet_png_to};

fn main() {
    divan::main();
}

/// The 10 s synthetic walk and a wider-swinging copy tagged angry (the two panels).
fn walk_and_angry_walk() -> (moodcast::skeleton::Clip, moodcast::skeleton::Clip) {
    let input = render_support::walk_clip("walk.bvh", 10.0, 30.0, 0.3);
    let output = render_support::tagged(
        render_support::walk_clip("walk.bvh", 10.0, 30.0, 0.7),
        "angry",
        1.0,
    );
    (input, output)
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn gif_2_panels_10s_at_30fps(bencher: Bencher) {
    let (input, output) = walk_and_angry_walk();
    let panels = [Panel::new(&input), Panel::new(&output)];
    let options = RenderOptions::default();
    bencher.counter(ItemsCount::new(300usize)).bench(|| {
        let mut out = Vec::with_capacity(1 << 22);
        let s = animate_gif_to(black_box(&panels), &options, &mut out, "bench.gif").unwrap();
        assert_eq!(s.frames, 300);
        out.len()
    });
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn png_sheet_2_clips_6_key_frames(bencher: Bencher) {
    let (input, output) = walk_and_angry_walk();
    let panels = [Panel::new(&input), Panel::new(&output)];
    let options = RenderOptions::sheet();
    bencher.bench(|| {
        let mut out = Vec::new();
        contact_sheet_png_to(black_box(&panels), &options, &mut out, "bench.png").unwrap();
        out.len()
    });
}
