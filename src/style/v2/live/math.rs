//! Small numerical pieces of the live engine v2, each allocation-free: the rotation
//! nearest to a sum of rotation matrices (a window's chordal mean, made at each choice)
//! and a running median of a bone's length.

use glam::{DMat3, DQuat, DVec4};

/// The rotation nearest (Frobenius) to `sum`, a sum of rotation matrices: the chordal
/// mean. Found as the dominant eigenvector of Horn's symmetric 4×4 matrix of `sum` by a
/// few power iterations started from `warm` (an earlier mean of the same window: the
/// nearer it is, the fewer iterations). `count` is the number of rotations summed (it
/// shifts the spectrum positive).
pub fn nearest_rotation(sum: &DMat3, count: f64, warm: DQuat, iterations: usize) -> DQuat {
    // Horn (1987): for M = Σ R_i, the quaternion q maximising tr(R(q)ᵀ M) is the top
    // eigenvector of K below (M's columns are x_axis, y_axis, z_axis).
    let m = |r: usize, c: usize| sum.col(c)[r];
    let (sxx, sxy, sxz) = (m(0, 0), m(0, 1), m(0, 2));
    let (syx, syy, syz) = (m(1, 0), m(1, 1), m(1, 2));
    let (szx, szy, szz) = (m(2, 0), m(2, 1), m(2, 2));
    // Rows of K in (w, x, y, z) order, shifted by `count` so every eigenvalue is ≥ 0
    // (they lie in [−count, count]).
    let shift = count.max(1.0);
    let k = [
        DVec4::new(sxx + syy + szz + shift, szy - syz, sxz - szx, syx - sxy),
        DVec4::new(szy - syz, sxx - syy - szz + shift, sxy + syx, szx + sxz),
        DVec4::new(sxz - szx, sxy + syx, -sxx + syy - szz + shift, syz + szy),
        DVec4::new(syx - sxy, szx + sxz, syz + szy, -sxx - syy + szz + shift),
    ];
    let mut q = DVec4::new(warm.w, warm.x, warm.y, warm.z);
    for _ in 0..iterations {
        let next = DVec4::new(k[0].dot(q), k[1].dot(q), k[2].dot(q), k[3].dot(q));
        let len = next.length();
        if !(len.is_finite() && len > 1e-300) {
            return warm;
        }
        q = next / len;
    }
    DQuat::from_xyzw(q.y, q.z, q.w, q.x).normalize()
}

/// Samples of a bone's length the running median spans (about a second at 30 Hz).
pub const BONE_MEDIAN_SAMPLES: usize = 31;

/// The running median of one bone's length over its last [`BONE_MEDIAN_SAMPLES`]
/// measurements, so that one bad frame cannot change it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneMedian {
    ring: [f64; BONE_MEDIAN_SAMPLES],
    sorted: [f64; BONE_MEDIAN_SAMPLES],
    len: usize,
    head: usize,
}

impl Default for BoneMedian {
    fn default() -> BoneMedian {
        BoneMedian {
            ring: [0.0; BONE_MEDIAN_SAMPLES],
            sorted: [0.0; BONE_MEDIAN_SAMPLES],
            len: 0,
            head: 0,
        }
    }
}

impl BoneMedian {
    /// Forgets every measurement.
    pub fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    /// Adds one length (metres; non-finite or non-positive values are ignored).
    pub fn push(&mut self, length_m: f64) {
        if !(length_m.is_finite() && length_m > 0.0) {
            return;
        }
        if self.len == BONE_MEDIAN_SAMPLES {
            // Full: the oldest (at `head`) leaves the sorted copy.
            let old = self.ring[self.head];
            let i = self.sorted[..self.len]
                .partition_point(|&x| x < old)
                .min(self.len - 1);
            self.sorted.copy_within(i + 1..self.len, i);
            self.len -= 1;
        }
        self.ring[self.head] = length_m;
        self.head = (self.head + 1) % BONE_MEDIAN_SAMPLES;
        let i = self.sorted[..self.len].partition_point(|&x| x < length_m);
        self.sorted.copy_within(i..self.len, i + 1);
        self.sorted[i] = length_m;
        self.len += 1;
    }

    /// The median, metres, once there is a measurement.
    pub fn median(&self) -> Option<f64> {
        (self.len > 0).then(|| self.sorted[self.len / 2])
    }

    /// Measurements held.
    pub fn count(&self) -> usize {
        self.len
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::style::v2::pose::chordal_mean;
    use glam::DVec3;

    #[test]
    fn the_nearest_rotation_is_the_chordal_mean() {
        let rots: Vec<DQuat> = (0..40)
            .map(|i| {
                let t = i as f64 * 0.3;
                DQuat::from_scaled_axis(DVec3::new(
                    0.4 + 0.2 * t.sin(),
                    -0.3 + 0.25 * (1.7 * t).cos(),
                    0.1 * (0.5 * t).sin(),
                ))
            })
            .collect();
        let mut sum = DMat3::ZERO;
        for q in &rots {
            sum += DMat3::from_quat(*q);
        }
        let want = chordal_mean(rots.iter().copied());
        // From a cold start (identity) many iterations, from a warm start two.
        let cold = nearest_rotation(&sum, 40.0, DQuat::IDENTITY, 60);
        assert!(cold.angle_between(want) < 1e-9, "{cold} vs {want}");
        let nudged = want * DQuat::from_rotation_y(0.02);
        let warm = nearest_rotation(&sum, 40.0, nudged, 2);
        assert!(
            warm.angle_between(want) < 2e-3,
            "{}",
            warm.angle_between(want)
        );
    }

    #[test]
    fn the_bone_median_ignores_one_bad_frame_and_follows_a_change() {
        let mut m = BoneMedian::default();
        assert_eq!(m.median(), None);
        for i in 0..100 {
            m.push(0.30 + 0.001 * ((i % 5) as f64 - 2.0));
        }
        assert!((m.median().unwrap() - 0.30).abs() < 1e-9);
        m.push(2.0);
        assert!((m.median().unwrap() - 0.30).abs() < 0.0011);
        m.push(f64::NAN);
        m.push(-1.0);
        for _ in 0..BONE_MEDIAN_SAMPLES {
            m.push(0.4);
        }
        assert_eq!(m.median(), Some(0.4));
        assert_eq!(m.count(), BONE_MEDIAN_SAMPLES);
        // Sorted array stays sorted through every replacement.
        for i in 0..200 {
            m.push(((i * 37) % 101) as f64 / 100.0 + 0.01);
            let s = &m.sorted[..m.len];
            assert!(s.windows(2).all(|w| w[0] <= w[1]));
        }
    }
}
