//! ETA quality: every exported ETA compared with the time the vehicle actually passed the
//! waypoint, by look-ahead bucket, and the change of each waypoint's ETA between epochs.
//!
//! The paper assumes ETAs are good and their changes bounded; this measures both on real traffic.

use crate::fast_hash::FastMap;

/// Look-ahead buckets (seconds from the prediction to the predicted ETA).
pub const BUCKETS: [(&str, f64, f64); 3] = [
    ("<30s", 0.0, 30.0),
    ("30-120s", 30.0, 120.0),
    (">120s", 120.0, f64::INFINITY),
];

/// Bins of the time since the episode began at which a prediction was made (minutes): the
/// first minutes show how warm the model starts.
pub const START_BINS: [(&str, f64, f64); 8] = [
    ("0-2min", 0.0, 120.0),
    ("2-4min", 120.0, 240.0),
    ("4-6min", 240.0, 360.0),
    ("6-8min", 360.0, 480.0),
    ("8-10min", 480.0, 600.0),
    ("10-20min", 600.0, 1200.0),
    ("20-30min", 1200.0, 1800.0),
    (">30min", 1800.0, f64::INFINITY),
];

/// The [`START_BINS`] index of a prediction made at episode time `made_at`.
pub fn start_bin(made_at: f64) -> usize {
    START_BINS
        .iter()
        .position(|(_, lo, hi)| made_at >= *lo && made_at < *hi)
        .unwrap_or(0)
}

/// The [`BUCKETS`] index of a prediction made at `made_at` for `eta`: its look-ahead, the ETA
/// minus the time it was made, is known when it is made.
pub fn lookahead_bin(made_at: f64, eta: f64) -> usize {
    let look = (eta - made_at).max(0.0);
    BUCKETS
        .iter()
        .position(|(_, lo, hi)| look >= *lo && look < *hi)
        .unwrap_or(2)
}

/// Errors (predicted − actual, s) in the order matched, per look-ahead bucket, each with the
/// [`START_BINS`] index of when its prediction was made.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Errors {
    values: [Vec<f64>; 3],
    starts: [Vec<u8>; 3],
}

impl Errors {
    /// Appends an error of look-ahead bucket `bucket` made in start bin `start`.
    pub fn push(&mut self, bucket: usize, start: usize, error: f64) {
        let b = bucket.min(2);
        self.values[b].push(error);
        self.starts[b].push(start.min(START_BINS.len() - 1) as u8);
    }

    /// Appends `other`'s errors after these.
    pub fn extend(&mut self, other: &Errors) {
        for b in 0..3 {
            self.values[b].extend_from_slice(&other.values[b]);
            self.starts[b].extend_from_slice(&other.starts[b]);
        }
    }

    /// The number of errors.
    pub fn len(&self) -> usize {
        self.values.iter().map(Vec::len).sum()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Per look-ahead bucket ([`BUCKETS`] order), the statistics of its errors.
    pub fn by_lookahead(&self) -> Vec<(String, Stats)> {
        BUCKETS
            .iter()
            .zip(&self.values)
            .map(|((name, _, _), v)| ((*name).to_owned(), Stats::of(v)))
            .collect()
    }

    /// Per start bin with errors ([`START_BINS`] order), the statistics per look-ahead bucket.
    pub fn by_start(&self) -> Vec<(String, Vec<(String, Stats)>)> {
        let mut out = Vec::new();
        for (s, (name, _, _)) in START_BINS.iter().enumerate() {
            let per: Vec<Vec<f64>> = (0..3)
                .map(|b| {
                    let pairs = self.values[b].iter().zip(&self.starts[b]);
                    pairs
                        .filter(|&(_, &k)| usize::from(k) == s)
                        .map(|(&v, _)| v)
                        .collect()
                })
                .collect();
            if per.iter().all(Vec::is_empty) {
                continue;
            }
            let stats = BUCKETS
                .iter()
                .zip(&per)
                .map(|((b, _, _), v)| ((*b).to_owned(), Stats::of(v)))
                .collect();
            out.push(((*name).to_owned(), stats));
        }
        out
    }
}

/// Summary statistics of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Stats {
    /// Number of values.
    pub count: usize,
    /// Median of the absolute values.
    pub median_abs: f64,
    /// 90th percentile of the absolute values.
    pub p90_abs: f64,
    /// Largest absolute value.
    pub max_abs: f64,
    /// Mean of the signed values (positive = predicted late, i.e. the car came early).
    pub mean: f64,
}

impl Stats {
    /// Statistics of `values` (all zero when empty).
    ///
    /// ```
    /// let s = dreamr_bridge::eta_quality::Stats::of(&[-3.0, 1.0, 2.0]);
    /// assert_eq!((s.count, s.median_abs, s.max_abs, s.mean), (3, 2.0, 3.0, 0.0));
    /// ```
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Stats::default();
        }
        let mut abs: Vec<f64> = values.iter().map(|v| v.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let pick = |q: f64| abs[((abs.len() - 1) as f64 * q).round() as usize];
        Stats {
            count: values.len(),
            median_abs: pick(0.5),
            p90_abs: pick(0.9),
            max_abs: abs[abs.len() - 1],
            mean: values.iter().sum::<f64>() / values.len() as f64,
        }
    }
}

/// The ETA-quality report written into the run metrics.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EtaReport {
    /// Error (predicted − actual, s) per look-ahead bucket, in [`BUCKETS`] order.
    pub error_by_lookahead: Vec<(String, Stats)>,
    /// The same per time since the episode began when the prediction was made
    /// ([`START_BINS`], those with predictions), each per look-ahead bucket.
    #[serde(default)]
    pub error_by_start: Vec<(String, Vec<(String, Stats)>)>,
    /// Change of a waypoint's ETA from one epoch to the next (s).
    pub change_between_epochs: Stats,
    /// Predictions whose waypoint was never passed (route replaced, car vanished, run ended).
    pub unresolved: usize,
}

/// One prediction, in the order made.
#[derive(Debug, Clone, Copy)]
struct Prediction {
    /// The car's identity ([`CarSlot`]).
    car: u32,
    wp: u32,
    /// Index in [`BUCKETS`] (see [`lookahead_bin`]).
    bucket: u16,
    /// Index in [`START_BINS`] of the time it was made.
    start: u16,
    eta: f64,
}

/// A pass: car `car` passed waypoint `wp` at `actual`, once the first `made` predictions of
/// the log had been made.
#[derive(Debug, Clone, Copy)]
struct Pass {
    car: u32,
    wp: u32,
    made: usize,
    actual: f64,
}

/// A car's identity in an [`EtaTracker`] (from [`EtaTracker::slot`]), so a caller that keeps
/// it records predictions and passes without hashing the car's id. Never reused: a car
/// forgotten and seen again under the same id is a new identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CarSlot(u32);

/// Collects predictions and passes during a run, and matches them when asked for a report.
///
/// Both are appended to a log each, in the order they happen, and nothing else: an epoch's
/// predictions of every car land side by side and a pass is one entry, so recording them
/// touches no per-car state (which, after SUMO's step, is out of the CPU caches: matching as
/// they come would read each car's pending predictions at every pass). The report applies the
/// rules exactly: a
/// pass resolves the car's predictions of that waypoint made before it and not resolved yet,
/// errors in the order of the passes and, within one, of the predictions; a prediction's
/// change is against the waypoint's previous prediction if no pass came between.
///
/// So that a long run's logs stay bounded, the tracker settles once the prediction log holds
/// [`SETTLE_AT`] entries: what is matched so far becomes errors and changes (8 bytes each, in
/// the same order), and only the pending predictions of cars not forgotten stay in the log.
#[derive(Debug)]
pub struct EtaTracker {
    /// The identity of each car (feed id) seen and not forgotten.
    ids: FastMap<String, u32>,
    /// Identities handed out.
    cars: u32,
    log: Vec<Prediction>,
    passes: Vec<Pass>,
    /// Errors and changes matched at earlier settlements, in order.
    errors: Errors,
    changes: Vec<f64>,
    /// The first `carried` entries of the log are pending predictions carried over from the
    /// last settlement (their changes are in `changes` already).
    carried: usize,
    /// Identities forgotten since the last settlement.
    retired: Vec<u32>,
    /// Pending predictions of forgotten cars dropped at settlements.
    dropped: usize,
    /// The log length at which to settle ([`SETTLE_AT`]; smaller in tests).
    settle_at: usize,
}

/// Prediction-log entries at which an [`EtaTracker`] settles (24 bytes each: about 100 MB,
/// some 40 minutes of 500 cars with 15 waypoints).
pub const SETTLE_AT: usize = 1 << 22;

/// What one matching of the logs gives (see `EtaTracker::resolve`).
struct Matched {
    errors: Errors,
    changes: Vec<f64>,
    /// The log indices of the predictions resolved.
    resolved: Vec<u32>,
}

impl Default for EtaTracker {
    fn default() -> Self {
        EtaTracker {
            ids: FastMap::default(),
            cars: 0,
            log: Vec::new(),
            passes: Vec::new(),
            errors: Default::default(),
            changes: Vec::new(),
            carried: 0,
            retired: Vec::new(),
            dropped: 0,
            settle_at: SETTLE_AT,
        }
    }
}

impl EtaTracker {
    /// An empty tracker.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty tracker that settles at `n` log entries (tests).
    #[cfg(test)]
    fn settling_at(n: usize) -> Self {
        EtaTracker {
            settle_at: n.max(1),
            ..Self::default()
        }
    }

    /// Records the ETA of waypoint `wp` of car `car` predicted at time `now`.
    pub fn predict(&mut self, car: &str, wp: u32, now: f64, eta: f64) {
        self.predict_all(car, now, [(wp, eta)]);
    }

    /// Records the ETAs of several waypoints of one car predicted at time `now`.
    pub fn predict_all(&mut self, car: &str, now: f64, etas: impl IntoIterator<Item = (u32, f64)>) {
        let slot = self.slot(car);
        self.predict_all_at(slot, now, etas);
    }

    /// The identity of car `car` (made on first use, or after [`Self::forget_car`]).
    pub fn slot(&mut self, car: &str) -> CarSlot {
        if let Some(&s) = self.ids.get(car) {
            return CarSlot(s);
        }
        let s = self.cars;
        self.cars += 1;
        self.ids.insert(car.to_owned(), s);
        CarSlot(s)
    }

    /// [`Self::predict_all`] for the car `slot`.
    pub fn predict_all_at(
        &mut self,
        slot: CarSlot,
        now: f64,
        etas: impl IntoIterator<Item = (u32, f64)>,
    ) {
        let car = slot.0;
        let start = start_bin(now) as u16;
        self.log
            .extend(etas.into_iter().map(|(wp, eta)| Prediction {
                car,
                wp,
                bucket: lookahead_bin(now, eta) as u16,
                start,
                eta,
            }));
        if self.log.len() >= self.settle_at {
            self.settle();
        }
    }

    /// Turns what is matched so far into errors and changes and keeps, of the prediction
    /// log, only the pending predictions of cars not forgotten (the passes are all used).
    fn settle(&mut self) {
        let m = self.resolve();
        self.errors.extend(&m.errors);
        self.changes.extend(m.changes);
        let resolved = m.resolved.len();
        let mut done = vec![false; self.log.len()];
        for r in m.resolved {
            done[r as usize] = true;
        }
        self.retired.sort_unstable();
        let retired = std::mem::take(&mut self.retired);
        let before = self.log.len();
        let mut i = 0;
        self.log.retain(|p| {
            i += 1;
            !done[i - 1] && retired.binary_search(&p.car).is_err()
        });
        let kept = self.log.len();
        self.dropped += before - kept - resolved;
        self.carried = kept;
        self.passes.clear();
    }

    /// The vehicle `car` passed waypoint `wp` at time `actual`: resolve its predictions.
    pub fn passed(&mut self, car: &str, wp: u32, actual: f64) {
        if let Some(&s) = self.ids.get(car) {
            self.passed_at(CarSlot(s), wp, actual);
        }
    }

    /// [`Self::passed`] for the car `slot`.
    pub fn passed_at(&mut self, slot: CarSlot, wp: u32, actual: f64) {
        self.passes.push(Pass {
            car: slot.0,
            wp,
            made: self.log.len(),
            actual,
        });
    }

    /// Car `car`'s waypoints will never be passed (its route was replaced or it vanished):
    /// its predictions stay unresolved, and the id seen again is a new car.
    pub fn forget_car(&mut self, car: &str) {
        if let Some(id) = self.ids.remove(car) {
            self.retired.push(id);
        }
    }

    /// The report so far (predictions still pending count as unresolved).
    pub fn report(&self) -> EtaReport {
        let m = self.resolve();
        let joined = |a: &[f64], b: &[f64]| [a, b].concat();
        let mut errors = self.errors.clone();
        errors.extend(&m.errors);
        EtaReport {
            error_by_lookahead: errors.by_lookahead(),
            error_by_start: errors.by_start(),
            change_between_epochs: Stats::of(&joined(&self.changes, &m.changes)),
            unresolved: self.dropped + self.log.len() - m.resolved.len(),
        }
    }

    /// Matches the passes with the predictions: the errors per bucket (in the order of the
    /// passes, and of the predictions within one), the changes between a waypoint's
    /// consecutive pending predictions (in the order made; none for the carried ones, whose
    /// changes are counted already), and which were resolved.
    fn resolve(&self) -> Matched {
        // Both logs grouped by (car, waypoint), each group in its log's order. The predictions
        // by a counting sort on the car (identities are dense) and then a stable sort of each
        // car's few hundred by waypoint, which stays in the cache: a sort of the whole log on
        // (car, waypoint, index) took 3-4x as long, every key a random read of the log.
        let mut starts = vec![0usize; self.cars as usize + 1];
        for p in &self.log {
            starts[p.car as usize + 1] += 1;
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let mut preds = vec![0u32; self.log.len()];
        let mut fill = starts.clone();
        for (i, p) in self.log.iter().enumerate() {
            preds[fill[p.car as usize]] = i as u32;
            fill[p.car as usize] += 1;
        }
        for c in starts.windows(2) {
            preds[c[0]..c[1]].sort_by_key(|&i| self.log[i as usize].wp);
        }
        let mut passes: Vec<u32> = (0..self.passes.len() as u32).collect();
        passes.sort_unstable_by_key(|&i| {
            let p = &self.passes[i as usize];
            (p.car, p.wp, i)
        });
        // The predictions each pass resolved (`resolved[a..a + n]` for pass `by_pass[s] = (a,
        // n)`, in the order made: a pass belongs to one group), and each prediction's change
        // at its index: so both come out in order without a sort.
        let mut resolved: Vec<u32> = Vec::new();
        let mut by_pass: Vec<(u32, u32)> = vec![(0, 0); self.passes.len()];
        let mut change_at: Vec<Option<f64>> = vec![None; self.log.len()];
        let key = |p: &Prediction| (p.car, p.wp);
        let pass_key = |i: u32| {
            let s = &self.passes[i as usize];
            (s.car, s.wp)
        };
        let (mut a, mut b) = (0, 0);
        while a < preds.len() {
            let group = key(&self.log[preds[a] as usize]);
            let end = a + preds[a..]
                .iter()
                .take_while(|&&i| key(&self.log[i as usize]) == group)
                .count();
            // The group's passes (passes of waypoints never predicted are skipped).
            b += passes[b..]
                .iter()
                .take_while(|&&i| pass_key(i) < group)
                .count();
            let n = passes[b..]
                .iter()
                .take_while(|&&i| pass_key(i) == group)
                .count();
            let group_passes = &passes[b..b + n];
            b += n;
            // Walk the group's predictions in the order made; each pass resolves the pending
            // ones made before it.
            let mut next_pass = 0;
            let mut pending_from = a;
            for j in a..end {
                let i = preds[j] as usize;
                // Passes made before this prediction resolve everything pending before it.
                while let Some(&s) = group_passes.get(next_pass)
                    && self.passes[s as usize].made <= i
                {
                    by_pass[s as usize] = (resolved.len() as u32, (j - pending_from) as u32);
                    resolved.extend_from_slice(&preds[pending_from..j]);
                    pending_from = j;
                    next_pass += 1;
                }
                if j > pending_from && i >= self.carried {
                    let prev = &self.log[preds[j - 1] as usize];
                    change_at[i] = Some(self.log[i].eta - prev.eta);
                }
            }
            if let Some(&s) = group_passes.get(next_pass)
                && pending_from < end
            {
                by_pass[s as usize] = (resolved.len() as u32, (end - pending_from) as u32);
                resolved.extend_from_slice(&preds[pending_from..end]);
            }
            a = end;
        }
        let mut errors = Errors::default();
        for (pass, &(a, n)) in self.passes.iter().zip(&by_pass) {
            for &r in &resolved[a as usize..(a + n) as usize] {
                let p = &self.log[r as usize];
                errors.push(p.bucket.into(), p.start.into(), p.eta - pass.actual);
            }
        }
        Matched {
            errors,
            changes: change_at.into_iter().flatten().collect(),
            resolved,
        }
    }
}

impl EtaReport {
    /// A small Markdown table for the README and the run summary.
    pub fn table(&self) -> String {
        let mut s = String::from("| look-ahead | n | median abs err s | p90 s | bias s |\n");
        s.push_str("|---|---|---|---|---|\n");
        for (name, st) in &self.error_by_lookahead {
            s.push_str(&format!(
                "| {name} | {} | {:.1} | {:.1} | {:+.1} |\n",
                st.count, st.median_abs, st.p90_abs, st.mean
            ));
        }
        let c = &self.change_between_epochs;
        s.push_str(&format!(
            "| ETA change/epoch | {} | {:.1} | {:.1} | max {:.1} |\n",
            c.count, c.median_abs, c.p90_abs, c.max_abs
        ));
        s
    }

    /// The errors by time since the episode began (rows) and look-ahead (columns: median / p90
    /// and count), as Markdown.
    pub fn start_table(&self) -> String {
        start_table(&self.error_by_start)
    }
}

/// A table of errors by start bin and look-ahead (see [`EtaReport::start_table`]).
pub fn start_table(rows: &[(String, Vec<(String, Stats)>)]) -> String {
    let mut s = String::from("| made at |");
    let mut rule = String::from("|---|");
    for (name, _, _) in BUCKETS {
        s.push_str(&format!(" {name} median / p90 s (n) |"));
        rule.push_str("---|");
    }
    s.push('\n');
    s.push_str(&rule);
    s.push('\n');
    for (bin, per) in rows {
        s.push_str(&format!("| {bin} |"));
        for (_, st) in per {
            if st.count == 0 {
                s.push_str(" - |");
            } else {
                s.push_str(&format!(
                    " {:.1} / {:.1} ({}) |",
                    st.median_abs, st.p90_abs, st.count
                ));
            }
        }
        s.push('\n');
    }
    s
}

impl EtaReport {
    /// Statistics of look-ahead bucket `name` (`None` if absent).
    pub fn bucket(&self, name: &str) -> Option<&Stats> {
        self.error_by_lookahead
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_land_in_their_lookahead_bucket() {
        let mut t = EtaTracker::new();
        t.predict("v", 1, 0.0, 20.0); // look-ahead 20 s
        t.predict("v", 1, 5.0, 26.0); // change +6, look-ahead 21 s
        t.predict("v", 2, 0.0, 100.0); // 30-120
        t.predict("v", 3, 0.0, 500.0); // >120
        t.passed("v", 1, 24.0);
        t.passed("v", 2, 90.0);
        t.passed("w", 9, 1.0); // unknown: ignored
        let r = t.report();
        assert_eq!(r.error_by_lookahead[0].1.count, 2);
        assert_eq!(r.error_by_lookahead[0].1.mean, -1.0);
        assert_eq!(r.error_by_lookahead[1].1.median_abs, 10.0);
        assert_eq!(r.error_by_lookahead[2].1.count, 0);
        assert_eq!(r.change_between_epochs.count, 1);
        assert_eq!(r.change_between_epochs.max_abs, 6.0);
        assert_eq!(r.unresolved, 1);
        t.forget_car("v");
        assert_eq!(t.report().unresolved, 1);
        assert!(r.table().contains("| 30-120s | 1 | 10.0 |"));
    }
}

#[cfg(test)]
mod model_tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::{BTreeMap, HashMap};

    /// The tracker's semantics written plainly: per car, the latest ETA per waypoint and
    /// every prediction in the order made, resolved by a scan at each pass.
    /// A car in the model: the latest ETA per waypoint, and (waypoint, made at, ETA) in order.
    type ModelCar = (BTreeMap<u32, f64>, Vec<(u32, f64, f64)>);

    #[derive(Default)]
    struct Model {
        cars: HashMap<String, ModelCar>,
        errors: Errors,
        changes: Vec<f64>,
        dropped: usize,
    }

    impl Model {
        fn predict_all(&mut self, car: &str, now: f64, etas: &[(u32, f64)]) {
            let (last, preds) = self.cars.entry(car.to_owned()).or_default();
            for &(wp, eta) in etas {
                match last.get_mut(&wp) {
                    Some(old) => {
                        self.changes.push(eta - *old);
                        *old = eta;
                    }
                    None => {
                        last.insert(wp, eta);
                    }
                }
                preds.push((wp, now, eta));
            }
        }

        fn passed(&mut self, car: &str, wp: u32, actual: f64) {
            let Some((last, preds)) = self.cars.get_mut(car) else {
                return;
            };
            if last.remove(&wp).is_none() {
                return;
            }
            let errors = &mut self.errors;
            preds.retain(|&(w, made_at, eta)| {
                if w != wp {
                    return true;
                }
                let look = (eta - made_at).max(0.0);
                let b = BUCKETS
                    .iter()
                    .position(|(_, lo, hi)| look >= *lo && look < *hi)
                    .unwrap_or(2);
                let s = START_BINS
                    .iter()
                    .position(|(_, lo, hi)| made_at >= *lo && made_at < *hi)
                    .unwrap_or(0);
                errors.push(b, s, eta - actual);
                false
            });
        }

        fn forget_car(&mut self, car: &str) {
            if let Some((_, preds)) = self.cars.remove(car) {
                self.dropped += preds.len();
            }
        }

        fn report(&self) -> EtaReport {
            let pending: usize = self.cars.values().map(|c| c.1.len()).sum();
            EtaReport {
                error_by_lookahead: self.errors.by_lookahead(),
                error_by_start: self.errors.by_start(),
                change_between_epochs: Stats::of(&self.changes),
                unresolved: self.dropped + pending,
            }
        }
    }

    #[derive(Debug, Clone)]
    enum Op {
        /// A car's route ahead: waypoints `from..from + n` (or `ids` when given), at `now`.
        Predict {
            car: u8,
            now: u8,
            from: u32,
            n: u8,
            ids: Option<Vec<u32>>,
            etas: Vec<u16>,
        },
        Pass {
            car: u8,
            wp: u32,
            actual: u16,
        },
        Forget {
            car: u8,
        },
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            20 => (
                0..2u8,
                any::<u8>(),
                0..12u32,
                0..8u8,
                proptest::option::weighted(0.2, proptest::collection::vec(0..12u32, 0..6)),
                proptest::collection::vec(any::<u16>(), 8),
            )
                .prop_map(|(car, now, from, n, ids, etas)| Op::Predict {
                    car,
                    now,
                    from,
                    n,
                    ids,
                    etas
                }),
            20 => (0..2u8, 0..14u32, any::<u16>()).prop_map(|(car, wp, actual)| Op::Pass {
                car,
                wp,
                actual
            }),
            1 => (0..2u8).prop_map(|car| Op::Forget { car }),
        ]
    }

    proptest! {
        /// The tracker's report is the plain model's, to the bit (same errors in the same
        /// order), whatever the order of predictions, passes and forgotten cars.
        #[test]
        fn tracker_matches_the_plain_model(
            ops in proptest::collection::vec(op(), 0..400),
            settle in proptest::option::of(1usize..40),
        ) {
            // Also settling every few predictions (a long run's logs, bounded).
            let mut t = settle.map_or_else(EtaTracker::new, EtaTracker::settling_at);
            let mut m = Model::default();
            for op in ops {
                match op {
                    Op::Predict { car, now, from, n, ids, etas } => {
                        let ids: Vec<u32> = ids.unwrap_or_else(|| (from..from + u32::from(n)).collect());
                        let etas: Vec<(u32, f64)> = ids
                            .iter()
                            .zip(&etas)
                            .map(|(&w, &e)| (w, f64::from(e) / 30.0))
                            .collect();
                        let car = format!("c{car}");
                        // Made over 34 minutes: every start bin.
                        let now = f64::from(now) * 8.0;
                        t.predict_all(&car, now, etas.iter().copied());
                        m.predict_all(&car, now, &etas);
                    }
                    Op::Pass { car, wp, actual } => {
                        let car = format!("c{car}");
                        t.passed(&car, wp, f64::from(actual) / 30.0);
                        m.passed(&car, wp, f64::from(actual) / 30.0);
                    }
                    Op::Forget { car } => {
                        let car = format!("c{car}");
                        t.forget_car(&car);
                        m.forget_car(&car);
                    }
                }
                prop_assert_eq!(t.report().unresolved, m.report().unresolved);
            }
            prop_assert_eq!(t.report(), m.report());
        }
    }
}
