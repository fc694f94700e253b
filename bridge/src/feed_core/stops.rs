//! The planned stops of the vehicles whose routes are fetched, asked in the same batch as the
//! routes (SUMO's `getStops`, with the stop the vehicle is at first), and a new vehicle's
//! acceleration, deceleration and top speed (the time it loses at a stop); read into the
//! fleet's [`Stop`]s on the episode clock.

use super::{Clock, SumoTime};
use crate::fleet::RouteNeeded;
use crate::waypoints::{Motion, Stop};
use traci_client::vars::vehicle;
use traci_client::{Batch, BatchReply, Handle, proto::NextStops};

/// One vehicle's queries: its stops, and its motion when it is new.
type Queries = (Handle<NextStops>, Option<[Handle<f64>; 3]>);

/// The stop queries of one routes batch, in the order of the routes asked.
#[derive(Debug, Default)]
pub struct StopQueries {
    handles: Vec<Queries>,
}

impl StopQueries {
    /// Queues the stops of every vehicle of `needed` (and the motion of the new ones) in `b`.
    pub fn queue(&mut self, b: &mut Batch, needed: &[RouteNeeded]) {
        self.handles.clear();
        for n in needed {
            let stops = b.vehicle_stops(&n.id, 0);
            let motion = n.new.then(|| {
                [vehicle::ACCEL, vehicle::DECEL, vehicle::MAX_SPEED].map(|v| b.get(v, &n.id))
            });
            self.handles.push((stops, motion));
        }
    }

    /// The stops and motion of the `k`-th vehicle asked (`id`): no stops where SUMO refused
    /// the query (it is logged), no motion where it was not asked or not answered.
    pub fn read(
        &self,
        reply: &BatchReply<'_>,
        k: usize,
        id: &str,
        clock: &Clock,
    ) -> (Vec<Stop>, Option<Motion>) {
        let Some(&(stops, motion)) = self.handles.get(k) else {
            return (Vec::new(), None);
        };
        let stops = match reply.get(stops) {
            Ok(NextStops(list)) => list
                .into_iter()
                .filter(|s| s.speed <= 0.0)
                .map(|s| stop(s, clock))
                .collect(),
            Err(e) => {
                tracing::warn!("vehicle {id}: no stops: {e}");
                Vec::new()
            }
        };
        let motion = motion.and_then(|[a, d, v]| {
            Some(Motion {
                accel: reply.get(a).ok()?,
                decel: reply.get(d).ok()?,
                max_speed: reply.get(v).ok()?,
            })
        });
        (stops, motion)
    }
}

/// SUMO's stop on the episode clock (a time below 0 is SUMO's "not set").
fn stop(s: traci_client::proto::NextStop, clock: &Clock) -> Stop {
    let time = |t: f64| (t >= 0.0).then(|| clock.episode(SumoTime(t)));
    let arrived = time(s.arrival);
    let duration = s.duration.max(0.0);
    // A stop reached: SUMO counts its duration down, so the dwell from the arrival is what
    // has passed plus what is left.
    let duration = match arrived {
        Some(at) => duration + (clock.episode(clock.now) - at).max(0.0),
        None => duration,
    };
    Stop {
        lane: s.lane,
        start_pos: s.start_pos,
        end_pos: s.end_pos,
        duration,
        until: time(s.until),
        arrived,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use traci_client::proto::NextStop;
    use traci_client::proto::constants::INVALID_DOUBLE_VALUE;

    #[test]
    fn sumos_stops_are_read_on_the_episode_clock() {
        // Epoch 0 at SUMO's 102 s; read at 160 s.
        let clock = Clock {
            now: SumoTime(160.0),
            t0: Some(SumoTime(102.0)),
        };
        let sumo = |duration, until, arrival| NextStop {
            lane: "B0C0_0".into(),
            start_pos: 150.0,
            end_pos: 170.0,
            duration,
            until,
            arrival,
            ..NextStop::default()
        };
        // Not reached, no until-time.
        let s = stop(
            sumo(20.0, INVALID_DOUBLE_VALUE, INVALID_DOUBLE_VALUE),
            &clock,
        );
        assert_eq!((s.duration, s.until, s.arrived), (20.0, None, None));
        assert_eq!(
            (s.lane.as_str(), s.start_pos, s.end_pos),
            ("B0C0_0", 150.0, 170.0)
        );
        // Until 200 s: episode 98 s.
        let s = stop(sumo(20.0, 200.0, INVALID_DOUBLE_VALUE), &clock);
        assert_eq!(s.until, Some(98.0));
        // Reached at 158.25 s with 18.25 s left (SUMO counts the duration down): 20 s from
        // the arrival, at episode 56.25 s.
        let s = stop(sumo(18.25, INVALID_DOUBLE_VALUE, 158.25), &clock);
        assert_eq!((s.arrived, s.duration), (Some(56.25), 20.0));
        // No duration given (SUMO's -1): none.
        let s = stop(sumo(-1.0, 200.0, INVALID_DOUBLE_VALUE), &clock);
        assert_eq!(s.duration, 0.0);
    }
}
