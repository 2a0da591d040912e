//! The exact delay margin of a linear loop with one input delay: the smallest delay at which
//! x'(t) = A x(t) - b k x(t - tau) stops being asymptotically stable.
//!
//! With the loop stable at tau = 0, a root of det(sI - A + b k e^{-s tau}) = 0 can reach the
//! imaginary axis only at a frequency w where the loop gain L(jw) = k (jwI - A)^{-1} b has
//! |L(jw)| = 1, and there at the delays tau = (arg L(jw) + pi + 2 pi m) / w, m = 0, 1, ...
//! (1 + L(jw) e^{-jw tau} = 0). The margin is the smallest such tau over every crossing
//! (Gu, Kharitonov & Chen, *Stability of Time-Delay Systems*, 2003, section 2.2: the frequency
//! sweeping test for a single delay). The crossings are found by scanning |L| on a fine
//! logarithmic grid and refining each sign change of |L| - 1, so none between two grid
//! points of the scan is assumed away except one narrower than a grid step.
//!
//! The rig's laws read the state through the measurement path, u = k_b T_sen - F x with
//! T_sen = C x, so with a measurement delay tau the loop is this form with k = F - k_b C and
//! each T-S rule frozen (its A, its gain).

use nalgebra::{Complex, SMatrix, SVector};

type Mat8 = SMatrix<f64, 8, 8>;
type Vec8 = SVector<f64, 8>;
type Row8 = SMatrix<f64, 1, 8>;

/// Frequencies scanned for crossings (rad/s): 1e-3 to 1e6, this many points per decade.
const POINTS_PER_DECADE: usize = 2000;
const W_MIN: f64 = 1e-3;
const W_MAX: f64 = 1e6;

/// What the frequency sweep found.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DelayMargin {
    /// Unstable without any delay: no margin.
    UnstableAtZero,
    /// |L(jw)| < 1 at every frequency: stable for every constant delay.
    Any,
    /// Stable for every delay below `tau` (s); a pair of roots crosses at `omega` (rad/s).
    Finite { tau: f64, omega: f64 },
}

impl DelayMargin {
    /// The margin in seconds: 0 when unstable at zero delay, None for any delay.
    pub fn seconds(self) -> Option<f64> {
        match self {
            Self::UnstableAtZero => Some(0.0),
            Self::Any => None,
            Self::Finite { tau, .. } => Some(tau),
        }
    }
}

/// The loop gain L(jw) = k (jwI - A)^{-1} b.
pub fn loop_gain(a: &Mat8, b: &Vec8, k: &Row8, w: f64) -> Complex<f64> {
    let m: SMatrix<Complex<f64>, 8, 8> = a.map(|x| Complex::new(-x, 0.0))
        + SMatrix::<Complex<f64>, 8, 8>::identity() * Complex::new(0.0, w);
    let bc = b.map(|x| Complex::new(x, 0.0));
    let Some(v) = m.lu().solve(&bc) else { return Complex::new(f64::INFINITY, 0.0) };
    let kc = k.map(|x| Complex::new(x, 0.0));
    (kc * v)[0]
}

/// The delay margin of x' = A x - b k x(t - tau).
pub fn delay_margin(a: &Mat8, b: &Vec8, k: &Row8) -> DelayMargin {
    let closed = a - b * k;
    if closed.complex_eigenvalues().iter().any(|l| l.re >= 0.0) {
        return DelayMargin::UnstableAtZero;
    }
    let excess = |w: f64| loop_gain(a, b, k, w).norm() - 1.0;
    let decades = (W_MAX / W_MIN).log10();
    let n = (decades * POINTS_PER_DECADE as f64) as usize;
    let at = |i: usize| W_MIN * 10f64.powf(decades * i as f64 / n as f64);
    let mut best: Option<(f64, f64)> = None;
    let (mut w0, mut e0) = (at(0), excess(at(0)));
    for i in 1..=n {
        let (w1, e1) = (at(i), excess(at(i)));
        if (e0 >= 0.0) != (e1 >= 0.0) {
            let w = refine(&excess, w0, w1);
            let phase = loop_gain(a, b, k, w).arg();
            // w tau = arg L + pi (mod 2 pi), the smallest tau >= 0.
            let tau = (phase + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) / w;
            if best.is_none_or(|(t, _)| tau < t) {
                best = Some((tau, w));
            }
        }
        (w0, e0) = (w1, e1);
    }
    match best {
        Some((tau, omega)) => DelayMargin::Finite { tau, omega },
        None => DelayMargin::Any,
    }
}

/// The frequency in [lo, hi] where `excess` changes sign, to machine precision.
fn refine(excess: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let below = excess(lo) >= 0.0;
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if (excess(mid) >= 0.0) == below {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x' = -a x - k x(t - tau) embedded in the first state (the others decoupled and
    /// stable): stable at zero delay, with the closed-form margin
    /// tau* = arccos(-a/k) / sqrt(k^2 - a^2) for k > |a| (Hayes 1950), and none for k < a.
    #[test]
    fn a_scalar_loop_has_the_closed_form_margin() {
        let mut a = Mat8::identity() * -1.0;
        let mut b = Vec8::zeros();
        b[0] = 1.0;
        for (aa, kk) in [(0.0, 1.0), (1.0, 3.0), (-0.5, 2.0), (2.0, 50.0)] {
            a[(0, 0)] = -aa;
            let mut k = Row8::zeros();
            k[0] = kk;
            let exact = (-aa / kk).acos() / (kk * kk - aa * aa).sqrt();
            match delay_margin(&a, &b, &k) {
                DelayMargin::Finite { tau, omega } => {
                    assert!(
                        (tau - exact).abs() < 1e-9 * exact.max(1.0),
                        "{aa} {kk}: {tau} vs {exact}"
                    );
                    assert!((omega - (kk * kk - aa * aa).sqrt()).abs() < 1e-6 * omega);
                }
                m => panic!("{aa} {kk}: {m:?}"),
            }
        }
        a[(0, 0)] = -2.0;
        let mut k = Row8::zeros();
        k[0] = 1.0;
        assert_eq!(delay_margin(&a, &b, &k), DelayMargin::Any, "|k| < a: any delay");
        a[(0, 0)] = 1.0;
        assert_eq!(delay_margin(&a, &b, &k), DelayMargin::UnstableAtZero);
    }
}
