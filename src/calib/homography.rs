//! Plane-to-image homographies by the normalised direct linear transform
//! (Hartley): both point sets are moved to their centroid and scaled to a
//! mean distance of sqrt(2) before the SVD, which is what makes the DLT
//! well conditioned with pixel coordinates in the thousands.

use nalgebra::{DMatrix, Matrix3, Point2, Vector3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography(Matrix3<f64>);

impl Homography {
    pub fn from_matrix(m: Matrix3<f64>) -> Self {
        Homography(m)
    }

    pub fn matrix(&self) -> Matrix3<f64> {
        self.0
    }

    pub fn apply(&self, p: &Point2<f64>) -> Point2<f64> {
        let q = self.0 * Vector3::new(p.x, p.y, 1.0);
        Point2::new(q.x / q.z, q.y / q.z)
    }
}

/// Similarity that takes `pts` to centroid 0 and mean distance sqrt(2).
fn normaliser(pts: &[Point2<f64>]) -> Matrix3<f64> {
    let n = pts.len() as f64;
    let c = pts
        .iter()
        .fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords)
        / n;
    let mean = pts.iter().map(|p| (p.coords - c).norm()).sum::<f64>() / n;
    let s = if mean > 0.0 { 2f64.sqrt() / mean } else { 1.0 };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

/// Whether the points lie (nearly) on one line: the spread across their
/// main direction is negligible next to the spread along it.
fn collinear(pts: &[Point2<f64>]) -> bool {
    let n = pts.len() as f64;
    let c = pts
        .iter()
        .fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords)
        / n;
    let cov = pts.iter().fold(nalgebra::Matrix2::zeros(), |a, p| {
        let d = p.coords - c;
        a + d * d.transpose()
    });
    let e = cov.symmetric_eigenvalues();
    let (lo, hi) = (e.min(), e.max());
    hi <= 0.0 || lo <= 1e-10 * hi
}

/// The homography taking `src` to `dst` (at least 4 points, not collinear).
pub fn homography(src: &[Point2<f64>], dst: &[Point2<f64>]) -> Option<Homography> {
    if src.len() < 4 || src.len() != dst.len() || collinear(src) || collinear(dst) {
        return None;
    }
    let (ts, td) = (normaliser(src), normaliser(dst));
    let mut a = DMatrix::zeros(2 * src.len(), 9);
    for (k, (s, d)) in src.iter().zip(dst).enumerate() {
        let s = ts * Vector3::new(s.x, s.y, 1.0);
        let d = td * Vector3::new(d.x, d.y, 1.0);
        let (x, y, u, v) = (s.x, s.y, d.x, d.y);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for j in 0..9 {
            a[(2 * k, j)] = r0[j];
            a[(2 * k + 1, j)] = r1[j];
        }
    }
    let h = smallest_right_singular(&a)?;
    let hn = Matrix3::from_row_slice(h.as_slice());
    let m = td.try_inverse()? * hn * ts;
    if !m.iter().all(|v| v.is_finite()) || m[(2, 2)].abs() < 1e-300 {
        return None;
    }
    Some(Homography(m / m[(2, 2)]))
}

/// Unit vector minimising |A x| (the right singular vector of the smallest
/// singular value), via the eigenvectors of A^T A.
pub fn smallest_right_singular(a: &DMatrix<f64>) -> Option<nalgebra::DVector<f64>> {
    let ata = a.transpose() * a;
    let eig = nalgebra::SymmetricEigen::try_new(ata, 1e-14, 500)?;
    let (i, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    Some(eig.eigenvectors.column(i).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_homography() {
        let h = Matrix3::new(1200.0, -80.0, 900.0, 60.0, 1150.0, 700.0, 0.05, -0.03, 1.0);
        let src: Vec<Point2<f64>> = (0..35)
            .map(|i| Point2::new((i % 7) as f64 * 0.06, (i / 7) as f64 * 0.06))
            .collect();
        let dst: Vec<Point2<f64>> = src.iter().map(|p| Homography(h).apply(p)).collect();
        let est = homography(&src, &dst).unwrap();
        for (s, d) in src.iter().zip(&dst) {
            assert!((est.apply(s) - d).norm() < 1e-7);
        }
        let line: Vec<Point2<f64>> = (0..6)
            .map(|i| Point2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert!(homography(&line, &line).is_none());
    }
}
