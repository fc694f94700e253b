//! The edges ahead of the fleet's cars: whose SUMO travel times the shell fetches each epoch.
//!
//! Kept as a count per network edge of the active cars that still have it ahead: a car's
//! counts move at each listing for the cars whose route index changed or that finished (a
//! finished car stays in `Fleet::live` until the epoch after), and when its route is
//! replaced (the old route's, before the plan goes). Why: listing them by
//! walking every car's remaining route read each car's plan (three cache misses per car after
//! SUMO's step, and a few hundred edges' worth of reads) every epoch; the counts only move
//! for the cars whose route index changed since the last epoch, and the list is one scan of
//! a small array.

use super::{Fleet, Life};
use crate::net::EdgeIdx;
use crate::waypoints::TravelTimes;

impl Fleet {
    /// The edges ahead of every active vehicle (sorted, unique): whose travel times to fetch.
    pub fn edges_ahead(&mut self) -> Vec<EdgeIdx> {
        let mut out = Vec::new();
        self.edges_ahead_into(&mut out, |_, _| true);
        out
    }

    /// [`Fleet::edges_ahead`] that `keep` accepts (given the fleet's travel times), into `out`
    /// (the SUMO shell keeps the buffer from epoch to epoch).
    pub fn edges_ahead_into(
        &mut self,
        out: &mut Vec<EdgeIdx>,
        keep: impl Fn(&TravelTimes, EdgeIdx) -> bool,
    ) {
        for n in 0..self.live.len() {
            let k = self.live[n];
            let car = &self.cars[k];
            let want = match (&car.last, car.life == Life::Active) {
                (Some(o), true) => Some(o.route_index.max(0) as u32),
                _ => None,
            };
            self.count_ahead(k, want);
        }
        out.clear();
        let counts = self.ahead_count.iter().enumerate();
        let ahead = counts
            .filter(|&(_, &n)| n > 0)
            .map(|(i, _)| EdgeIdx(i as u32));
        out.extend(ahead.filter(|&e| keep(&self.times, e)));
    }

    /// Counts car `k`'s edges after route index `from` as ahead of it (`None`: none of them),
    /// instead of those after its `ahead_from`.
    pub(super) fn count_ahead(&mut self, k: usize, from: Option<u32>) {
        let car = &mut self.cars[k];
        if car.ahead_from == from {
            return;
        }
        let Some(plan) = car.cold.plan.as_ref() else {
            car.ahead_from = None;
            return;
        };
        let n = plan.edges.len();
        // The counted edges are `edges[first(i)..]`.
        let first = |i: Option<u32>| i.map_or(n, |i| (i as usize).saturating_add(1).min(n));
        let (was, now) = (first(car.ahead_from), first(from));
        let counts = &mut self.ahead_count;
        if now > was {
            for e in &plan.edges[was..now] {
                counts[e.0 as usize] -= 1;
            }
        } else {
            for e in &plan.edges[now..was] {
                counts[e.0 as usize] += 1;
            }
        }
        car.ahead_from = from;
    }

    /// The edges ahead computed from scratch (every active car's remaining route), for tests.
    #[cfg(test)]
    pub(super) fn edges_ahead_walked(&self) -> Vec<EdgeIdx> {
        let mut flags = vec![false; self.net.edges.len()];
        for car in self
            .live
            .iter()
            .map(|&k| &self.cars[k])
            .filter(|c| c.life == Life::Active)
        {
            let (Some(o), Some(plan)) = (&car.last, &car.cold.plan) else {
                continue;
            };
            let i = o.route_index.max(0) as usize;
            for e in plan.edges.iter().skip(i + 1) {
                flags[e.0 as usize] = true;
            }
        }
        (0..flags.len())
            .filter(|&i| flags[i])
            .map(|i| EdgeIdx(i as u32))
            .collect()
    }
}
