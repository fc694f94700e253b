//! Riding: the reference's small "hop-off" MDP, solved exactly.
//!
//! State (on_car, h) with h the steps to the alight waypoint's ETA; actions STAY and HOPOFF;
//! deterministic, h falls by one each step. A step costs the time cost T (time coefficient x
//! dt, not alpha-weighted, as in the reference); a step that ends on the car at h = 0 or off the
//! car before h = 0 costs the no-hop-off penalty instead (hhp-reference.md section 6). Off the
//! car or h = 0 is terminal. One backward pass gives V_h(on) = -T h, Q_1 = (STAY: -penalty,
//! HOPOFF: -T) and Q_h = (STAY: -T h, HOPOFF: -penalty) for h >= 2.
//!
//! ```
//! use dreamr_planner::mdp::ride::RideValues;
//! let r = RideValues::solve(100, 5.0, 1000.0);
//! assert_eq!(r.value[7], -35.0);
//! assert_eq!((r.q_stay[1], r.q_hopoff[1]), (-1000.0, -5.0));
//! assert_eq!((r.q_stay[2], r.q_hopoff[2]), (-10.0, -1000.0));
//! ```

/// The riding MDP's values per horizon h = 0..=K (index 0 is terminal, all 0).
#[derive(Debug, Clone, PartialEq)]
pub struct RideValues {
    /// V_h(on car).
    pub value: Vec<f64>,
    /// Q_h(on car, STAY).
    pub q_stay: Vec<f64>,
    /// Q_h(on car, HOPOFF).
    pub q_hopoff: Vec<f64>,
}

impl RideValues {
    /// Solves the riding MDP for horizon `k`, step time cost `time_cost` and the no-hop-off
    /// `penalty`.
    pub fn solve(k: usize, time_cost: f64, penalty: f64) -> Self {
        let mut r = RideValues {
            value: vec![0.0; k + 1],
            q_stay: vec![0.0; k + 1],
            q_hopoff: vec![0.0; k + 1],
        };
        for h in 1..=k {
            // STAY lands on (on, h - 1): penalised at h - 1 = 0, else a time step plus its value.
            r.q_stay[h] = if h == 1 {
                -penalty
            } else {
                -time_cost + r.value[h - 1]
            };
            // HOPOFF lands off the car, terminal: penalised unless it is the last step.
            r.q_hopoff[h] = if h == 1 { -time_cost } else { -penalty };
            r.value[h] = r.q_stay[h].max(r.q_hopoff[h]);
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_values_are_minus_five_h() {
        let r = RideValues::solve(100, 5.0, 1000.0);
        for h in 0..=100 {
            assert_eq!(r.value[h], -5.0 * h as f64);
        }
        for h in 2..=100 {
            assert!(r.q_stay[h] > r.q_hopoff[h]);
        }
        assert!(r.q_hopoff[1] > r.q_stay[1]);
    }
}
