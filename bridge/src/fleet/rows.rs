//! The last step's observations in their order: the car of each row with its id and route id
//! bytes, side by side in two buffers.
//!
//! Why: SUMO reports the vehicles in the same order step after step, and between two steps of
//! ours SUMO's own step has evicted the fleet from the CPU caches. Comparing a row's id with
//! the row expected at the same position of the last step reads these buffers front to back,
//! where looking the car up (hashing, or reading its id and route id through the `Car`) costs a
//! cache miss or two per vehicle and step.

/// A row's car index for a car moved out of the fleet's array (see `Fleet::compact`).
pub(super) const PARKED: usize = usize::MAX;

/// One step's rows.
#[derive(Debug, Default)]
pub(super) struct StepRows {
    cars: Vec<usize>,
    /// Per row: its key in the step's input (where [`super::Fleet::advance_step`] reads its
    /// observation).
    keys: Vec<usize>,
    /// Per row: whether the car was active with this route id once the step was processed
    /// (it will need no route while both stay so).
    settled: Vec<bool>,
    /// Per row: id bytes `ids[a..b]`, route id bytes `routes[c..d]`.
    spans: Vec<(u32, u32, u32, u32)>,
    ids: Vec<u8>,
    routes: Vec<u8>,
}

impl StepRows {
    /// Empties the rows (keeps the buffers).
    pub(super) fn clear(&mut self) {
        self.cars.clear();
        self.keys.clear();
        self.settled.clear();
        self.spans.clear();
        self.ids.clear();
        self.routes.clear();
    }

    /// Appends a row (`settled`, `key`: see the fields); returns its index.
    pub(super) fn push(
        &mut self,
        car: usize,
        id: &[u8],
        route: &[u8],
        settled: bool,
        key: usize,
    ) -> usize {
        let (a, c) = (self.ids.len() as u32, self.routes.len() as u32);
        self.ids.extend_from_slice(id);
        self.routes.extend_from_slice(route);
        let (b, d) = (self.ids.len() as u32, self.routes.len() as u32);
        self.spans.push((a, b, c, d));
        self.settled.push(settled);
        self.keys.push(key);
        self.cars.push(car);
        self.cars.len() - 1
    }

    /// Number of rows.
    pub(super) fn len(&self) -> usize {
        self.cars.len()
    }

    /// The key of row `row` (0 out of range).
    pub(super) fn key(&self, row: usize) -> usize {
        self.keys.get(row).copied().unwrap_or(0)
    }

    /// The car of row `row` (`None` out of range or for a car parked since).
    pub(super) fn car(&self, row: usize) -> Option<usize> {
        self.cars.get(row).copied().filter(|&k| k != PARKED)
    }

    /// Whether row `row`'s car was settled (see the field; `false` out of range).
    pub(super) fn settled(&self, row: usize) -> bool {
        self.settled.get(row).copied().unwrap_or(false)
    }

    /// Row `row`'s car got its route (now active with the row's route id).
    pub(super) fn settle(&mut self, row: usize) {
        if let Some(s) = self.settled.get_mut(row) {
            *s = true;
        }
    }

    /// Renumbers the rows' cars after the fleet moved them (`new[old]`, [`PARKED`] for a car
    /// no longer in the fleet's array).
    pub(super) fn renumber(&mut self, new: &[usize]) {
        for k in &mut self.cars {
            *k = new.get(*k).copied().unwrap_or(PARKED);
        }
    }

    /// The id bytes of row `row` (empty out of range).
    pub(super) fn id(&self, row: usize) -> &[u8] {
        self.spans
            .get(row)
            .and_then(|&(a, b, _, _)| self.ids.get(a as usize..b as usize))
            .unwrap_or(&[])
    }

    /// The route id bytes of row `row` (empty out of range).
    pub(super) fn route(&self, row: usize) -> &[u8] {
        self.spans
            .get(row)
            .and_then(|&(_, _, c, d)| self.routes.get(c as usize..d as usize))
            .unwrap_or(&[])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_keep_ids_and_routes_apart() {
        let mut r = StepRows::default();
        assert_eq!(r.push(7, b"veh1", b"r1", true, 4), 0);
        assert_eq!(r.push(3, b"veh10", b"", false, 9), 1);
        assert_eq!((r.len(), r.key(0), r.key(1)), (2, 4, 9));
        assert!(r.settled(0) && !r.settled(1) && !r.settled(2));
        r.settle(1);
        assert!(r.settled(1));
        assert_eq!(
            (r.car(1), r.id(1), r.route(1)),
            (Some(3), &b"veh10"[..], &b""[..])
        );
        assert_eq!(
            (r.car(0), r.id(0), r.route(0)),
            (Some(7), &b"veh1"[..], &b"r1"[..])
        );
        assert_eq!((r.car(2), r.id(2)), (None, &b""[..]));
        r.renumber(&[PARKED, PARKED, PARKED, 0]);
        assert_eq!(
            (r.car(0), r.car(1), r.id(1)),
            (None, Some(0), &b"veh10"[..])
        );
        r.clear();
        assert_eq!(r.car(0), None);
    }
}
