//! The period of real motion capture: the Bandai Namco walk-left cycle (fixtures/, CC BY-NC
//! 4.0), checked against an independent count of the steps, and a bow, which does not
//! repeat.

use moodcast::formats::{ReadOptions, read_clip};
use moodcast::skeleton::{BodyFrame, KinectJoint};
use moodcast::style::analysis::period::find_period;

fn fixture(name: &str) -> moodcast::skeleton::Clip {
    let path = moodcast::testdata::fixtures()
        .join("bandai-namco")
        .join(name);
    read_clip(&path, &ReadOptions::default()).unwrap().0
}

/// The stride period from the left ankle's forward swing: mean interval between its
/// upward crossings of its mean (body-local Z), seconds, and the number of crossings.
fn stride_from_ankle_crossings(clip: &moodcast::skeleton::Clip) -> (f64, usize) {
    let sk = &clip.skeleton;
    let ankle = sk.kinect_index(KinectJoint::AnkleLeft).unwrap();
    let z: Vec<(f64, f64)> = clip
        .frames
        .iter()
        .map(|f| {
            let b = &f.bodies[0];
            let frame = BodyFrame::from_body(sk, b).unwrap();
            (f.time_s(), frame.to_local(b.joints[ankle].position).z)
        })
        .collect();
    let mean = z.iter().map(|p| p.1).sum::<f64>() / z.len() as f64;
    let ups: Vec<f64> = z
        .windows(2)
        .filter(|w| w[0].1 < mean && w[1].1 >= mean)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * (mean - w[0].1) / (w[1].1 - w[0].1))
        .collect();
    let intervals: Vec<f64> = ups.windows(2).map(|w| w[1] - w[0]).collect();
    (
        intervals.iter().sum::<f64>() / intervals.len() as f64,
        ups.len(),
    )
}

#[test]
fn walk_left_period_is_the_stride() {
    for style in ["normal", "angry", "happy", "sad"] {
        let clip = fixture(&format!("dataset-1_walk-left_{style}_001.bvh"));
        let p = find_period(&clip).unwrap();
        let (stride, crossings) = stride_from_ankle_crossings(&clip);
        eprintln!(
            "{style}: period {:.3} s (score {:.2}, joint {}), ankle crossings {stride:.3} s",
            p.seconds, p.score, p.joint_name
        );
        assert!(crossings >= 3, "{style}: {crossings} crossings");
        assert!(
            (p.seconds - stride).abs() < 0.05 * stride,
            "{style}: period {p:?}, ankle crossings give {stride:.3} s"
        );
        assert!(p.cycles >= 2.0, "{style}: {p:?}");
        assert!(p.score > 0.6, "{style}: {p:?}");
        // The most periodic joint is a limb, not the trunk.
        let part = clip.skeleton.part(p.joint);
        assert_ne!(part, moodcast::skeleton::BodyPart::Trunk, "{style}: {p:?}");
    }
    // The neutral walk: a stride of about 1.1 s, four cycles, a clean repeat.
    let p = find_period(&fixture("dataset-1_walk-left_normal_001.bvh")).unwrap();
    assert!((1.0..1.25).contains(&p.seconds), "{p:?}");
    assert!(p.score > 0.9, "{p:?}");
}

#[test]
fn a_bow_has_no_period() {
    let e = find_period(&fixture("dataset-1_bow_normal_001.bvh")).unwrap_err();
    assert!(e.is_not_periodic(), "{e}");
    assert!(
        e.to_string().contains("dataset-1_bow_normal_001.bvh"),
        "{e}"
    );
}
