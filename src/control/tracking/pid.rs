//! The discrete PID of seed 001 eq. 14, per axis: `m_k = Kp·ε_k + Ki·Σⱼ εⱼ + Kd·(ε_k − ε_{k−1})`,
//! the adjustment of the commanded position for the next period (eq. 11: `P_{n+1} = P_n + m`).
//! The controller chases in the belt's plane and gives z no error (§2.6).
//! The adjustment is limited to the tool's speed over one period, and its change from one period
//! to the next to the tool's acceleration; while it is limited the error is not integrated
//! (conditional integration), so the chase does not wind up on its way in.

use nalgebra::Vector3;

/// The PID's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    /// `[Kp, Ki, Kd]`, each per axis x, y, z.
    gains: [[f64; 3]; 3],
    sum: Vector3<f64>,
    last: Option<Vector3<f64>>,
    /// The last adjustment.
    step: Vector3<f64>,
}

impl Pid {
    /// A PID at rest with gains `[kp, ki, kd]` (each per axis).
    pub fn new(gains: [[f64; 3]; 3]) -> Pid {
        Pid { gains, sum: Vector3::zeros(), last: None, step: Vector3::zeros() }
    }

    /// The adjustment for error `e` (m): at most `max_step` long (m), and differing from the last
    /// one by at most `max_change` (m).
    pub fn update(&mut self, e: Vector3<f64>, max_step: f64, max_change: f64) -> Vector3<f64> {
        let [kp, ki, kd] = self.gains.map(Vector3::from);
        let de = self.last.map_or(Vector3::zeros(), |l| e - l);
        self.last = Some(e);
        let trial = kp.component_mul(&e) + ki.component_mul(&(self.sum + e)) + kd.component_mul(&de);
        let mut m = if trial.norm() > max_step { trial * (max_step / trial.norm()) } else { trial };
        let change = m - self.step;
        if change.norm() > max_change {
            m = self.step + change * (max_change / change.norm());
        }
        if (m - trial).norm() < 1e-15 {
            self.sum += e;
        }
        self.step = m;
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The PID driving a position (P += m each period) after a target moving at constant speed.
    fn chase(gains: [[f64; 3]; 3], periods: usize) -> Vec<f64> {
        let mut pid = Pid::new(gains);
        let (mut p, v, dt) = (Vector3::zeros(), Vector3::new(0.04, 0.0, 0.0), 0.01);
        let mut target = Vector3::new(0.05, 0.02, 0.0);
        (0..periods)
            .map(|_| {
                let e = target - p;
                p += pid.update(e, 0.006, 1.0);
                target += v * dt;
                (target - p).norm()
            })
            .collect()
    }

    #[test]
    fn with_an_integral_term_the_chase_of_a_moving_target_converges_and_without_it_lags() {
        let pi = chase([[0.25; 3], [0.01; 3], [0.05; 3]], 600);
        let p = chase([[0.25; 3], [0.0; 3], [0.05; 3]], 600);
        eprintln!("PID after 6 s: {:.4} mm; P only: {:.4} mm", pi[599] * 1e3, p[599] * 1e3);
        assert!(pi[599] < 1e-5, "{}", pi[599]);
        // P alone leaves the ramp's steady-state lag v·dt/Kp.
        assert!((p[599] - 0.04 * 0.01 / 0.25).abs() < 2e-5, "{}", p[599]);
        // The way in is limited to 6 mm a period.
        assert!(pi.windows(2).all(|w| w[0] - w[1] <= 0.006 + 1e-12));
    }
}
