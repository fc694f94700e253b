//! The edges ahead of the fleet's cars: whose SUMO travel times the shell fetches each epoch.

use super::Fleet;
use crate::net::EdgeIdx;

impl Fleet {
    /// The edges ahead of every active vehicle (sorted, unique): whose travel times to fetch.
    pub fn edges_ahead(&self) -> Vec<EdgeIdx> {
        let mut out = Vec::new();
        self.edges_ahead_into(&mut Vec::new(), &mut out, |_| true);
        out
    }

    /// [`Fleet::edges_ahead`] that `keep` accepts, into `out`, with `flags` as scratch: the
    /// SUMO shell calls this every epoch and keeps both buffers (a fresh flag per network
    /// edge, zeroed, was a page-sized allocation per epoch).
    pub fn edges_ahead_into(
        &self,
        flags: &mut Vec<bool>,
        out: &mut Vec<EdgeIdx>,
        keep: impl Fn(EdgeIdx) -> bool,
    ) {
        // One flag per network edge instead of sorting every car's remaining route (tens of
        // thousands of entries at 500 cars): same sorted, unique list, in linear time.
        flags.clear();
        flags.resize(self.net.edges.len(), false);
        let live = self.live.iter().map(|&k| &self.cars[k]);
        for car in live.filter(|c| c.active) {
            let (Some(o), Some(plan)) = (&car.last, &car.cold.plan) else {
                continue;
            };
            let i = o.route_index.max(0) as usize;
            for e in plan.edges.iter().skip(i + 1) {
                if let Some(flag) = flags.get_mut(e.0 as usize) {
                    *flag = true;
                }
            }
        }
        out.clear();
        let ahead = (0..flags.len()).filter(|&i| flags[i]);
        out.extend(ahead.map(|i| EdgeIdx(i as u32)).filter(|&e| keep(e)));
    }
}
