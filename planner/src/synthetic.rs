//! Synthetic grid scenarios exactly as the reference generator (hhp-reference.md section 9).
//!
//! A 10 km x 10 km square centred on the origin (the unit grid `[-1, 1]^2`, 1 unit = 5 km, here in
//! metres), the drone starting at the centre and a goal at least 3.75 km away. Half the cars exist
//! at epoch 0 and the rest arrive in at least 10 random later epochs. Each route has 5 to 15
//! waypoints over 100 to 900 s, straight or L-shaped, and every epoch each car advances along its
//! route and its remaining ETAs are perturbed (p = 0.75, +-5 s). [`SyntheticFeed`] generates the
//! epochs lazily, one per `next_epoch`, so an agent can never see the future and nothing but the
//! current epoch is held in memory. The fixed-size variant ([`FixedSize`]) puts all cars in epoch 0
//! with an exact waypoint count each, for the graph-scaling table (|V| = cars x waypoints).
//!
//! ```
//! use dreamr_planner::feed::TransitFeed;
//! use dreamr_planner::synthetic::{SyntheticConfig, SyntheticFeed};
//! let cfg = SyntheticConfig { min_cars: 20, max_cars: 20, ..SyntheticConfig::default() };
//! let mut feed = SyntheticFeed::new(&cfg, 7);
//! let first = feed.next_epoch().unwrap().unwrap();
//! assert_eq!(first.cars.len(), 10); // half of the 20 cars exist at epoch 0
//! assert!(feed.header().goal[0].hypot(feed.header().goal[1]) >= 3750.0);
//! ```

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::episode::EpisodeHeader;
use crate::feed::{CarInfo, Epoch, FeedError, TransitFeed, Vec2, Waypoint};

/// Generator parameters, in metres and seconds (the reference's data-allinone-1.toml, converted).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SyntheticConfig {
    /// Fewest total cars per episode (half start at epoch 0).
    pub min_cars: u32,
    /// Most total cars per episode.
    pub max_cars: u32,
    /// Half the side of the square (m); 1 unit = 5 km.
    pub half_width: f64,
    /// Mean route duration (s); durations are U(0.2, 1.8) times this.
    pub avg_route_duration: f64,
    /// Mean waypoint count; counts are round(U(0.5, 1.5) times this).
    pub avg_route_waypoints: f64,
    /// Episode length (s).
    pub episode_duration: f64,
    /// Epoch length (s).
    pub epoch_duration: f64,
    /// Least start-goal distance (m).
    pub start_goal_mindist: f64,
    /// Least straight distance between a route's endpoints (m).
    pub route_min_length: f64,
    /// Most straight distance between a route's endpoints (m).
    pub route_max_length: f64,
    /// Probability that a route is straight (otherwise L-shaped).
    pub straight_route_prob: f64,
    /// Per-waypoint, per-epoch ETA perturbation probability.
    pub modify_waypt_prob: f64,
    /// Largest ETA shift of one perturbation (s), uniform in +-this.
    pub max_eta_shift: f64,
    /// Car speed cap used to bound route length for a given duration (m/s).
    pub max_car_speed: f64,
    /// Fewest epochs that add cars after epoch 0.
    pub min_car_add_epochs: u32,
    /// Fixed-size variant for the scaling table; `None` for the paper's scenarios.
    pub fixed: Option<FixedSize>,
}

/// The fixed-size variant: every car exists at epoch 0 with exactly `waypoints` waypoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FixedSize {
    /// Number of cars (all present at epoch 0, none added).
    pub cars: u32,
    /// Waypoints per car.
    pub waypoints: u32,
}

impl Default for SyntheticConfig {
    fn default() -> Self {
        let unit = crate::episode::METRES_PER_UNIT;
        Self {
            min_cars: 100,
            max_cars: 1000,
            half_width: unit,
            avg_route_duration: 500.0,
            avg_route_waypoints: 10.0,
            episode_duration: 1800.0,
            epoch_duration: 5.0,
            start_goal_mindist: 0.75 * unit,
            route_min_length: 0.2 * unit,
            route_max_length: 1.0 * unit,
            straight_route_prob: 0.5,
            modify_waypt_prob: 0.75,
            max_eta_shift: 5.0,
            max_car_speed: 0.007 * unit,
            min_car_add_epochs: 10,
            fixed: None,
        }
    }
}

impl SyntheticConfig {
    /// The fixed-size scaling variant with |V| = `cars * waypoints` at epoch 0.
    pub fn fixed_size(cars: u32, waypoints: u32) -> Self {
        Self {
            fixed: Some(FixedSize { cars, waypoints }),
            ..Self::default()
        }
    }

    /// Number of epochs after epoch 0 (360 for 1800 s of 5 s epochs).
    pub fn num_epochs(&self) -> u32 {
        (self.episode_duration / self.epoch_duration).round() as u32
    }
}

#[derive(Debug, Clone)]
struct Car {
    id: String,
    pos: Vec2,
    route: Option<Vec<Waypoint>>,
}

/// A lazily generated synthetic episode; implements [`TransitFeed`].
#[derive(Debug, Clone)]
pub struct SyntheticFeed {
    cfg: SyntheticConfig,
    rng: ChaCha8Rng,
    header: EpisodeHeader,
    cars: Vec<Car>,
    /// (epoch index, cars added then), ascending; epoch 0 first.
    additions: Vec<(u32, u32)>,
    next_index: u32,
    time: f64,
}

impl SyntheticFeed {
    /// A new episode from `seed` (same seed and config, same epochs bit for bit).
    pub fn new(cfg: &SyntheticConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let goal = sample_goal(cfg, &mut rng);
        let additions = match cfg.fixed {
            Some(f) => vec![(0, f.cars)],
            None => addition_schedule(cfg, &mut rng),
        };
        let header = EpisodeHeader {
            num_epochs: cfg.num_epochs(),
            start: [0.0, 0.0],
            goal,
            epoch_duration: cfg.epoch_duration,
        };
        Self {
            cfg: cfg.clone(),
            rng,
            header,
            cars: Vec::new(),
            additions,
            next_index: 0,
            time: 0.0,
        }
    }

    /// Start, goal and epoch count of this episode.
    pub fn header(&self) -> &EpisodeHeader {
        &self.header
    }

    fn add_cars(&mut self, count: u32) {
        for _ in 0..count {
            let id = format!("car-{}", self.cars.len() + 1);
            let (pos, mut route) = new_route(&self.cfg, self.time, &mut self.rng);
            perturb_route(&self.cfg, &mut route, self.time, &mut self.rng);
            self.cars.push(Car {
                id,
                pos,
                route: Some(route),
            });
        }
    }

    fn advance(&mut self) {
        let next_time = self.time + self.cfg.epoch_duration;
        for car in &mut self.cars {
            advance_car(car, self.time, next_time);
        }
        self.time = next_time;
        for car in &mut self.cars {
            if let Some(route) = car.route.as_mut() {
                perturb_route(&self.cfg, route, self.time, &mut self.rng);
            }
        }
    }

    fn snapshot(&self) -> Epoch {
        let cars = self
            .cars
            .iter()
            .map(|c| CarInfo {
                id: c.id.clone(),
                pos: c.pos,
                route: c.route.clone(),
                track: Vec::new(),
            })
            .collect();
        Epoch {
            index: self.next_index,
            time: self.time,
            cars,
        }
    }
}

impl TransitFeed for SyntheticFeed {
    fn epoch_duration(&self) -> f64 {
        self.cfg.epoch_duration
    }

    fn next_epoch(&mut self) -> Result<Option<Epoch>, FeedError> {
        if self.next_index > self.header.num_epochs {
            return Ok(None);
        }
        if self.next_index > 0 {
            self.advance();
        }
        while let Some(&(e, n)) = self.additions.first() {
            if e != self.next_index {
                break;
            }
            self.additions.remove(0);
            self.add_cars(n);
        }
        let epoch = self.snapshot();
        self.next_index += 1;
        Ok(Some(epoch))
    }
}

fn uniform_point(cfg: &SyntheticConfig, rng: &mut impl Rng) -> Vec2 {
    let w = cfg.half_width;
    [rng.random_range(-w..=w), rng.random_range(-w..=w)]
}

fn sample_goal(cfg: &SyntheticConfig, rng: &mut impl Rng) -> Vec2 {
    loop {
        let g = uniform_point(cfg, rng);
        if g[0].hypot(g[1]) >= cfg.start_goal_mindist {
            return g;
        }
    }
}

/// Epoch 0 holds half the cars; the rest come in >= `min_car_add_epochs` epochs drawn from 2..=N.
fn addition_schedule(cfg: &SyntheticConfig, rng: &mut impl Rng) -> Vec<(u32, u32)> {
    let total = rng.random_range(cfg.min_cars..=cfg.max_cars.max(cfg.min_cars));
    let n_epochs = cfg.num_epochs();
    let mut out = vec![(0, (0.5 * total as f64).round() as u32)];
    if n_epochs < 2 {
        return out;
    }
    let n_add = ((total as f64 / 50.0).round() as u32).clamp(cfg.min_car_add_epochs, n_epochs - 1);
    let per_epoch = (total as f64 / (2.0 * n_add as f64)).round() as u32;
    let mut epochs: Vec<u32> =
        rand::seq::index::sample(rng, (n_epochs - 1) as usize, n_add as usize)
            .into_iter()
            .map(|i| i as u32 + 2)
            .collect();
    epochs.sort_unstable();
    out.extend(epochs.into_iter().map(|e| (e, per_epoch)));
    out
}

fn lerp(a: Vec2, b: Vec2, f: f64) -> Vec2 {
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
}

fn dist(a: Vec2, b: Vec2) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// A new car at time `t0`: its initial position and its waypoints (section 9.2).
fn new_route(cfg: &SyntheticConfig, t0: f64, rng: &mut impl Rng) -> (Vec2, Vec<Waypoint>) {
    let fixed_n = cfg.fixed.map(|f| f.waypoints.max(1));
    let (lo, hi) = (0.2 * cfg.avg_route_duration, 1.8 * cfg.avg_route_duration);
    let mut duration = rng.random_range(lo..hi);
    if let Some(n) = fixed_n {
        // Consecutive ETAs at least 2.2 epochs apart, as the reference's count rule ensures.
        while (n as f64) > duration / (2.2 * cfg.epoch_duration) {
            duration = rng.random_range(lo..hi);
        }
    }
    let start = uniform_point(cfg, rng);
    let max_len = cfg.route_max_length.min(cfg.max_car_speed * duration);
    let end = loop {
        let e = uniform_point(cfg, rng);
        let l = dist(start, e);
        if l >= cfg.route_min_length && l <= max_len {
            break e;
        }
    };
    let n = fixed_n.unwrap_or_else(|| sample_count(cfg, duration, rng));
    let points = if rng.random::<f64>() < cfg.straight_route_prob {
        straight_points(start, end, n)
    } else {
        l_points(cfg, start, end, n, fixed_n.is_some(), rng)
            .unwrap_or_else(|| straight_points(start, end, n))
    };
    let step = duration / n as f64;
    let route = points
        .into_iter()
        .enumerate()
        .map(|(i, pos)| Waypoint {
            id: i as u32 + 1,
            pos,
            eta: t0 + (i as f64 + 1.0) * step,
        })
        .collect();
    (start, route)
}

fn sample_count(cfg: &SyntheticConfig, duration: f64, rng: &mut impl Rng) -> u32 {
    let (lo, hi) = (0.5 * cfg.avg_route_waypoints, 1.5 * cfg.avg_route_waypoints);
    loop {
        let n = rng.random_range(lo..hi).round().max(1.0) as u32;
        if (n as f64) <= duration / (2.2 * cfg.epoch_duration) {
            return n;
        }
    }
}

/// Waypoints i/n along start -> end, i = 1..=n (the start is the car's position, not a waypoint).
fn straight_points(start: Vec2, end: Vec2, n: u32) -> Vec<Vec2> {
    (1..=n)
        .map(|i| lerp(start, end, i as f64 / n as f64))
        .collect()
}

/// The elbow of an L-route, or `None` when both sides leave the square.
fn elbow(cfg: &SyntheticConfig, start: Vec2, end: Vec2, rng: &mut impl Rng) -> Option<Vec2> {
    let f = rng.random_range(1.0 / 3.0..2.0 / 3.0);
    let foot = lerp(start, end, f);
    let l = dist(start, end);
    let (ux, uy) = ((end[0] - start[0]) / l, (end[1] - start[1]) / l);
    let inside = |p: Vec2| p[0].abs() < cfg.half_width && p[1].abs() < cfg.half_width;
    // Direction angle - 90 degrees first, then + 90 degrees.
    [[uy, -ux], [-uy, ux]]
        .into_iter()
        .map(|nrm| [foot[0] + 0.5 * l * nrm[0], foot[1] + 0.5 * l * nrm[1]])
        .find(|&p| inside(p))
}

/// L-route waypoints. The reference rounds the per-leg counts (so the count differs from `n`);
/// the fixed-size variant instead spaces exactly `n` points evenly by arc length.
fn l_points(
    cfg: &SyntheticConfig,
    start: Vec2,
    end: Vec2,
    n: u32,
    exact: bool,
    rng: &mut impl Rng,
) -> Option<Vec<Vec2>> {
    let e = elbow(cfg, start, end, rng)?;
    let (l1, l2) = (dist(start, e), dist(e, end));
    if exact {
        let total = l1 + l2;
        let pts = (1..=n)
            .map(|i| {
                let s = total * i as f64 / n as f64;
                if s <= l1 {
                    lerp(start, e, s / l1)
                } else {
                    lerp(e, end, (s - l1) / l2)
                }
            })
            .collect();
        return Some(pts);
    }
    let spacing = dist(start, end) / n as f64;
    let leg = |a: Vec2, b: Vec2, len: f64| -> Vec<Vec2> {
        let k = ((len / spacing).round() as u32).max(2);
        (0..k)
            .map(|i| lerp(a, b, i as f64 / (k - 1) as f64))
            .collect()
    };
    let mut pts = leg(start, e, l1);
    pts.pop();
    pts.extend(leg(e, end, l2));
    pts.remove(0);
    Some(pts)
}

/// Move a car from `t` to `next` along its route, dropping passed waypoints (section 9.3).
fn advance_car(car: &mut Car, t: f64, next: f64) {
    let Some(route) = car.route.as_mut() else {
        return;
    };
    let passed = route.iter().take_while(|w| w.eta < next).count();
    let anchor = if passed > 0 {
        Some(route[passed - 1])
    } else {
        None
    };
    route.drain(..passed);
    let Some(target) = route.first().copied() else {
        // The reference keeps the previous position of a finished car (hhp-reference.md 14.9).
        car.route = None;
        return;
    };
    let (apos, at) = anchor.map_or((car.pos, t), |a| (a.pos, a.eta));
    let f = (next - at) / (target.eta - at);
    car.pos = lerp(apos, target.pos, f);
}

/// Perturb remaining ETAs, never the last one, keeping them ordered (section 9.4).
fn perturb_route(cfg: &SyntheticConfig, route: &mut [Waypoint], now: f64, rng: &mut impl Rng) {
    let gap = 2.0 * cfg.max_eta_shift;
    let mut latest = now;
    for i in 0..route.len().saturating_sub(1) {
        let change = rng.random::<f64>() < cfg.modify_waypt_prob;
        if change && route[i].eta - latest > gap && route[i + 1].eta - route[i].eta > gap {
            route[i].eta += rng.random_range(-cfg.max_eta_shift..=cfg.max_eta_shift);
        }
        latest = latest.max(route[i].eta);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_epochs(cfg: &SyntheticConfig, seed: u64) -> Vec<Epoch> {
        let mut f = SyntheticFeed::new(cfg, seed);
        std::iter::from_fn(|| f.next_epoch().unwrap()).collect()
    }

    #[test]
    fn epochs_cover_the_episode_and_cars_double() {
        let cfg = SyntheticConfig {
            min_cars: 200,
            max_cars: 200,
            ..Default::default()
        };
        let eps = all_epochs(&cfg, 3);
        assert_eq!(eps.len(), 361);
        assert_eq!(eps[0].cars.len(), 100);
        assert!((eps[360].time - 1800.0).abs() < 1e-9);
        let last = eps[360].cars.len();
        assert!((190..=210).contains(&last), "{last} cars at the end");
        for (k, e) in eps.iter().enumerate() {
            assert_eq!(e.index as usize, k);
        }
    }

    #[test]
    fn routes_follow_the_generator_rules() {
        let cfg = SyntheticConfig {
            min_cars: 300,
            max_cars: 300,
            ..Default::default()
        };
        let mut f = SyntheticFeed::new(&cfg, 11);
        let e0 = f.next_epoch().unwrap().unwrap();
        for car in &e0.cars {
            let wps = car.waypoints();
            assert!((3..=25).contains(&wps.len()), "{} waypoints", wps.len());
            let end = wps.last().unwrap();
            assert!(end.eta > 0.0 && end.eta <= 1.36 * 900.0 + 1e-6);
            for w in wps {
                assert!(w.pos[0].abs() <= 5000.0 + 1e-6 && w.pos[1].abs() <= 5000.0 + 1e-6);
            }
            for pair in wps.windows(2) {
                assert!(pair[0].id < pair[1].id && pair[0].eta < pair[1].eta);
            }
        }
    }

    #[test]
    fn etas_never_decrease_along_routes_over_the_whole_episode() {
        let cfg = SyntheticConfig {
            min_cars: 100,
            max_cars: 100,
            ..Default::default()
        };
        for e in all_epochs(&cfg, 5) {
            for c in &e.cars {
                for p in c.waypoints().windows(2) {
                    assert!(p[0].eta <= p[1].eta, "epoch {} car {}", e.index, c.id);
                }
                if let Some(w) = c.waypoints().first() {
                    assert!(w.eta >= e.time, "a remaining waypoint is already passed");
                }
            }
        }
    }

    #[test]
    fn perturbation_is_bounded_per_epoch() {
        let cfg = SyntheticConfig {
            min_cars: 60,
            max_cars: 60,
            ..Default::default()
        };
        let eps = all_epochs(&cfg, 9);
        for pair in eps.windows(2) {
            for c in &pair[1].cars {
                let Some(prev) = pair[0].car(&c.id) else {
                    continue;
                };
                for w in c.waypoints() {
                    if let Some(pw) = prev.waypoint(w.id) {
                        assert!((w.eta - pw.eta).abs() <= 5.0 + 1e-9);
                    }
                }
            }
        }
    }

    #[test]
    fn fixed_size_has_exact_vertex_count() {
        let cfg = SyntheticConfig::fixed_size(100, 10);
        let mut f = SyntheticFeed::new(&cfg, 1);
        let e0 = f.next_epoch().unwrap().unwrap();
        assert_eq!(e0.cars.len(), 100);
        assert_eq!(e0.num_waypoints(), 1000);
        let e1 = f.next_epoch().unwrap().unwrap();
        assert_eq!(e1.cars.len(), 100, "the fixed variant adds no cars");
    }

    #[test]
    fn same_seed_same_epochs() {
        let cfg = SyntheticConfig {
            min_cars: 50,
            max_cars: 80,
            ..Default::default()
        };
        assert_eq!(all_epochs(&cfg, 42), all_epochs(&cfg, 42));
        assert_ne!(all_epochs(&cfg, 42)[0], all_epochs(&cfg, 43)[0]);
    }
}
