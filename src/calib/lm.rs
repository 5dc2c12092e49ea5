//! Levenberg-Marquardt for small dense least-squares problems (a hundred
//! parameters, a few thousand residuals), and the parameter covariance that
//! the calibration report's sigmas come from.

use nalgebra::{DMatrix, DVector};

/// A least-squares problem: minimise the sum of squared residuals.
pub trait LeastSquares {
    fn residuals(&self, x: &DVector<f64>) -> DVector<f64>;

    /// Jacobian of the residuals; by default, central differences.
    fn jacobian(&self, x: &DVector<f64>) -> DMatrix<f64> {
        let r0 = self.residuals(x);
        let mut j = DMatrix::zeros(r0.len(), x.len());
        difference_columns(self, x, 0..x.len(), &mut j);
        j
    }
}

/// Central-difference step for a parameter of value `v`.
pub fn step_for(v: f64) -> f64 {
    1e-6 * v.abs().max(1e-3)
}

/// Fills the Jacobian columns `cols` by central differences of all residuals.
pub fn difference_columns<P: LeastSquares + ?Sized>(
    p: &P,
    x: &DVector<f64>,
    cols: std::ops::Range<usize>,
    j: &mut DMatrix<f64>,
) {
    let mut xp = x.clone();
    for c in cols {
        let h = step_for(x[c]);
        xp[c] = x[c] + h;
        let rp = p.residuals(&xp);
        xp[c] = x[c] - h;
        let rm = p.residuals(&xp);
        xp[c] = x[c];
        j.set_column(c, &((rp - rm) / (2.0 * h)));
    }
}

#[derive(Clone, Debug)]
pub struct Solution {
    pub x: DVector<f64>,
    pub residuals: DVector<f64>,
    /// J^T J at the solution.
    pub normal: DMatrix<f64>,
    pub iterations: u32,
}

impl Solution {
    pub fn cost(&self) -> f64 {
        self.residuals.norm_squared()
    }

    /// Covariance of the parameters, sigma^2 (J^T J)^-1 with sigma^2 the
    /// residual variance; `None` when the problem does not constrain them.
    pub fn covariance(&self) -> Option<DMatrix<f64>> {
        let dof = self.residuals.len() as f64 - self.x.len() as f64;
        if dof <= 0.0 {
            return None;
        }
        let s2 = self.cost() / dof;
        self.normal.clone().try_inverse().map(|inv| inv * s2)
    }

    /// One standard deviation per parameter (NaN where unconstrained).
    pub fn sigmas(&self) -> Vec<f64> {
        match self.covariance() {
            Some(c) => (0..self.x.len())
                .map(|i| c[(i, i)].max(0.0).sqrt())
                .collect(),
            None => vec![f64::NAN; self.x.len()],
        }
    }
}

pub fn levenberg_marquardt(
    problem: &dyn LeastSquares,
    x0: DVector<f64>,
    max_iter: u32,
) -> Solution {
    let mut x = x0;
    let mut r = problem.residuals(&x);
    let mut cost = r.norm_squared();
    let mut lambda = -1.0f64;
    let mut iterations = 0;
    let mut j = problem.jacobian(&x);
    let mut jtj = j.transpose() * &j;
    let mut grad = j.transpose() * &r;
    while iterations < max_iter {
        iterations += 1;
        if lambda < 0.0 {
            // Marquardt's scaling below makes the damping relative to each
            // parameter's own curvature, so lambda is a pure number.
            lambda = 1e-3;
        }
        let mut improved = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for i in 0..a.nrows() {
                // Marquardt's scaling, with a floor so unconstrained
                // parameters still get a damped step.
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-9);
            }
            let Some(delta) = a.cholesky().map(|c| c.solve(&(-&grad))) else {
                lambda *= 10.0;
                continue;
            };
            let xn = &x + &delta;
            let rn = problem.residuals(&xn);
            let cn = rn.norm_squared();
            if cn.is_finite() && cn < cost {
                let rel = (cost - cn) / cost.max(1e-300);
                let small = delta.norm() <= 1e-12 * (x.norm() + 1e-12);
                x = xn;
                r = rn;
                cost = cn;
                lambda = (lambda / 3.0).max(1e-15);
                improved = true;
                if rel < 1e-12 || small {
                    iterations = max_iter;
                }
                break;
            }
            lambda *= 4.0;
        }
        j = problem.jacobian(&x);
        jtj = j.transpose() * &j;
        grad = j.transpose() * &r;
        if !improved {
            break;
        }
    }
    Solution {
        x,
        residuals: r,
        normal: jtj,
        iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fits y = a exp(b t) + c.
    struct Exp {
        t: Vec<f64>,
        y: Vec<f64>,
    }

    impl LeastSquares for Exp {
        fn residuals(&self, x: &DVector<f64>) -> DVector<f64> {
            DVector::from_iterator(
                self.t.len(),
                self.t
                    .iter()
                    .zip(&self.y)
                    .map(|(t, y)| x[0] * (x[1] * t).exp() + x[2] - y),
            )
        }
    }

    #[test]
    fn converges_from_afar_and_reports_sigmas() {
        let t: Vec<f64> = (0..40).map(|i| i as f64 / 10.0).collect();
        // Deterministic "noise" of known size.
        let y: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(i, t)| 2.5 * (-0.7 * t).exp() + 0.3 + if i % 2 == 0 { 0.01 } else { -0.01 })
            .collect();
        let s = levenberg_marquardt(&Exp { t, y }, DVector::from_vec(vec![1.0, -0.1, 0.0]), 100);
        assert!(
            (s.x[0] - 2.5).abs() < 0.02 && (s.x[1] + 0.7).abs() < 0.01,
            "{:?}",
            s.x
        );
        let sig = s.sigmas();
        assert!(
            sig.iter().all(|v| v.is_finite() && *v > 0.0 && *v < 0.05),
            "{sig:?}"
        );
    }
}
