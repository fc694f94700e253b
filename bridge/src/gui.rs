//! What sumo-gui shows of a run with `--gui`: the drone as a disc large enough to see, its
//! planned path as lines coloured like `map.svg` (flights blue, rides orange), the car it flies
//! to or rides in those colours (its own colour restored afterwards), and a view that follows
//! the drone, zoomed to keep that car in sight.
//!
//! Pure, like the feed core it belongs to: [`GuiView::note`] takes the episode loop's
//! visualisation requests, [`GuiView::commands`] appends the TraCI commands they need to the
//! batch the feed sends once per epoch anyway (no round trip of its own), and
//! [`GuiView::reply`] reads back what it asked in that batch (the colour of a car before it is
//! highlighted). Headless, none of this exists: the loop sends no such requests and the core
//! has no `GuiView`.

use crate::fleet::Fleet;
use crate::net::XY;
use dreamr_planner::feed::{FeedRequest, Focus, PlanLeg, Vec2};
use traci_client::batch::BatchReply;
use traci_client::proto::{Color, Pos2D};
use traci_client::{Batch, Handle};

/// sumo-gui's view settings (`--gui-settings-file`): vehicles drawn three times their size,
/// so the cars around the drone can be told apart at a zoom that also shows its path; the
/// rest is sumo-gui's standard scheme (vehicles in their own colours, which is what the focus
/// car's highlight sets).
pub const SETTINGS: &str = r#"<viewsettings>
    <scheme name="dreamr">
        <vehicles vehicleQuality="2" vehicle_minSize="1.00" vehicle_exaggeration="3.00"/>
    </scheme>
</viewsettings>
"#;

/// sumo-gui's first (default) view.
pub const VIEW: &str = "View #0";

/// The drone's POI id.
pub const DRONE: &str = "drone";

/// The id of the plan's leg `i` (a polygon).
pub fn leg_id(i: usize) -> String {
    format!("dreamr.plan.{i}")
}

/// Flight legs and the car flown to: `map.svg`'s `.fly` (#1f6fd1).
pub const FLY: Color = Color {
    r: 0x1f,
    g: 0x6f,
    b: 0xd1,
    a: 255,
};

/// Ride legs and the car ridden: `map.svg`'s `.ride` (#e8590c).
pub const RIDE: Color = Color {
    r: 0xe8,
    g: 0x59,
    b: 0x0c,
    a: 255,
};

/// The drone's disc: red, as in SUMO's own highlight colours, visible on grey roads.
const DRONE_COLOR: Color = Color {
    r: 230,
    g: 30,
    b: 30,
    a: 255,
};

/// Diameter of the drone's disc, metres (a car is about 5 m long).
const DRONE_SIZE: f64 = 24.0;

/// Line widths of the plan's legs, metres (`map.svg` draws rides wider than flights).
const FLY_WIDTH: f64 = 3.0;
const RIDE_WIDTH: f64 = 5.0;

/// Shapes' layers: above the roads (0); the drone above its path.
const LEG_LAYER: i32 = 100;
const DRONE_LAYER: i32 = 110;

/// Half the side of the view's box around the drone, metres: at least enough for the cars on
/// the roads around it, widened to hold the focus car, at most what still shows a car.
const HALF_MIN: f64 = 250.0;
const HALF_MAX: f64 = 500.0;
/// Room kept around the focus car beyond its distance from the drone.
const MARGIN: f64 = 1.25;

/// How sumo-gui's view is driven.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GuiConfig {
    /// Move and zoom the view to the drone every epoch (else the user's view is left alone).
    pub follow: bool,
    /// Save the view every epoch as `epoch-NNNNN.png` in this directory (frames for a video).
    pub screenshots: Option<std::path::PathBuf>,
}

impl Default for GuiConfig {
    fn default() -> Self {
        GuiConfig {
            follow: true,
            screenshots: None,
        }
    }
}

/// The car in focus: its SUMO and feed ids, and its own colour (once read back) to restore.
#[derive(Debug, Clone, PartialEq)]
struct FocusCar {
    sumo_id: String,
    feed_id: String,
    saved: Option<Color>,
}

/// What the view shows and what is still to send (see the module doc).
#[derive(Debug, Clone)]
pub struct GuiView {
    cfg: GuiConfig,
    poi: bool,
    drone: Option<Vec2>,
    /// Legs drawn (polygons `leg_id(0..legs)`).
    legs: usize,
    plan: Option<Vec<PlanLeg>>,
    focus: Option<FocusCar>,
    new_focus: Option<Option<Focus>>,
    colour: Option<Handle<Color>>,
    /// The view box's half side last sent, metres.
    half: Option<f64>,
    /// Calls of [`Self::commands`] so far (the screenshots' numbers).
    epochs: u32,
}

impl GuiView {
    /// A view driven as `cfg` says.
    pub fn new(cfg: GuiConfig) -> Self {
        GuiView {
            cfg,
            poi: false,
            drone: None,
            legs: 0,
            plan: None,
            focus: None,
            new_focus: None,
            colour: None,
            half: None,
            epochs: 0,
        }
    }

    /// Takes a visualisation request (kept for [`Self::commands`]); any other request is
    /// handed back.
    pub fn note(&mut self, r: FeedRequest) -> Option<FeedRequest> {
        match r {
            FeedRequest::DronePosition(p) => self.drone = Some(p),
            FeedRequest::Plan(legs) => self.plan = Some(legs),
            FeedRequest::Focus(f) => self.new_focus = Some(f),
            other => return Some(other),
        }
        None
    }

    /// Appends the commands for what was noted since the last call: the drone's disc, the
    /// focus car's colours, the plan's lines, the view's box.
    pub fn commands(&mut self, fleet: &Fleet, b: &mut Batch) {
        let frames = fleet.frames();
        let xy = |p: Vec2| frames.planner_to_sumo(p);
        if let Some(p) = self.drone {
            let pos = pos2d(xy(p));
            if self.poi {
                b.poi_set_position(DRONE, pos);
            } else {
                let size = [DRONE_SIZE, DRONE_SIZE];
                b.poi_add_sized(DRONE, pos, DRONE_COLOR, "drone", DRONE_LAYER, size);
                self.poi = true;
            }
        }
        if let Some(f) = self.new_focus.take() {
            self.refocus(f, fleet, b);
        }
        if let Some(legs) = self.plan.take() {
            for i in 0..self.legs {
                b.polygon_remove(&leg_id(i), LEG_LAYER);
            }
            let legs: Vec<&PlanLeg> = legs.iter().filter(|l| l.points.len() >= 2).collect();
            for (i, leg) in legs.iter().enumerate() {
                let shape = leg_shape(leg, fleet);
                let shape: Vec<(f64, f64)> = shape.iter().map(|p| p.0.into()).collect();
                let (colour, width) = if leg.ride {
                    (RIDE, RIDE_WIDTH)
                } else {
                    (FLY, FLY_WIDTH)
                };
                b.polygon_add(
                    &leg_id(i),
                    &shape,
                    colour,
                    false,
                    "dreamr.plan",
                    LEG_LAYER,
                    width,
                );
            }
            self.legs = legs.len();
        }
        if self.cfg.follow
            && let Some(p) = self.drone
        {
            let car = self.focus.as_ref().and_then(|f| fleet.position(&f.feed_id));
            let half = smoothed(self.half, view_half(p, car));
            self.half = Some(half);
            let c = xy(p);
            b.gui_set_boundary(VIEW, [c[0] - half, c[1] - half, c[0] + half, c[1] + half]);
        }
        if let Some(dir) = &self.cfg.screenshots {
            let file = dir.join(format!("epoch-{:05}.png", self.epochs));
            b.gui_screenshot(VIEW, &file.to_string_lossy(), -1, -1);
        }
        self.epochs += 1;
    }

    /// The focus car changes to `f`: the old one gets its colour back, the new one is read
    /// (unless it is the same car) and painted.
    fn refocus(&mut self, f: Option<Focus>, fleet: &Fleet, b: &mut Batch) {
        let new = f.and_then(|f| {
            let sumo_id = fleet.sumo_id(&f.car)?.to_owned();
            Some((sumo_id, f))
        });
        let old = self.focus.take();
        let same = matches!((&old, &new), (Some(o), Some((id, _))) if &o.sumo_id == id);
        if let Some(o) = &old
            && !same
            && let Some(c) = o.saved
        {
            b.vehicle_set_color(&o.sumo_id, c);
        }
        let Some((sumo_id, f)) = new else {
            return;
        };
        let saved = if same {
            old.and_then(|o| o.saved)
        } else {
            None
        };
        if !same {
            self.colour = Some(b.get(traci_client::vars::vehicle::COLOR, &sumo_id));
        }
        b.vehicle_set_color(&sumo_id, if f.riding { RIDE } else { FLY });
        self.focus = Some(FocusCar {
            sumo_id,
            feed_id: f.car,
            saved,
        });
    }

    /// Reads what [`Self::commands`] asked in the batch `reply` answers (a refused command, a
    /// car that just left, changes nothing).
    pub fn reply(&mut self, reply: &BatchReply<'_>) {
        if let Some(h) = self.colour.take()
            && let Ok(c) = reply.get(h)
            && let Some(f) = self.focus.as_mut()
        {
            f.saved = Some(c);
        }
    }
}

/// A leg's line in SUMO x/y: a ride along the car's roads when the fleet knows them (from
/// the leg's start), else through the leg's points.
fn leg_shape(leg: &PlanLeg, fleet: &Fleet) -> Vec<XY> {
    let frames = fleet.frames();
    let start = frames.planner_to_sumo(leg.points[0]);
    let road = leg
        .along
        .as_ref()
        .and_then(|(car, wps)| fleet.road_line(car, wps))
        .filter(|l| !l.is_empty());
    match road {
        Some(mut line) => {
            if line[0] != start {
                line.insert(0, start);
            }
            line
        }
        None => leg
            .points
            .iter()
            .map(|&p| frames.planner_to_sumo(p))
            .collect(),
    }
}

fn pos2d(p: XY) -> Pos2D {
    Pos2D { x: p[0], y: p[1] }
}

/// Half the side of a square view around drone `p` that holds car `car` with room to spare.
///
/// ```
/// use dreamr_bridge::gui::view_half;
/// assert_eq!(view_half([0.0, 0.0], None), 250.0);
/// assert_eq!(view_half([0.0, 0.0], Some([10.0, 0.0])), 250.0);
/// assert_eq!(view_half([0.0, 0.0], Some([0.0, 300.0])), 375.0);
/// assert_eq!(view_half([0.0, 0.0], Some([0.0, 1e5])), 500.0);
/// ```
pub fn view_half(p: Vec2, car: Option<Vec2>) -> f64 {
    match car {
        None => HALF_MIN,
        Some(c) => {
            let d = (c[0] - p[0]).abs().max((c[1] - p[1]).abs());
            (d * MARGIN).clamp(HALF_MIN, HALF_MAX)
        }
    }
}

/// The view widens at once (the car must stay in sight) and narrows gently (no jumps).
fn smoothed(last: Option<f64>, want: f64) -> f64 {
    match last {
        Some(h) if want < h => h + 0.3 * (want - h),
        _ => want,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_widens_at_once_and_narrows_gently() {
        assert_eq!(smoothed(None, 300.0), 300.0);
        assert_eq!(smoothed(Some(200.0), 300.0), 300.0);
        assert!((smoothed(Some(300.0), 200.0) - 270.0).abs() < 1e-9);
    }

    #[test]
    fn only_visualisation_requests_are_taken() {
        let mut v = GuiView::new(GuiConfig::default());
        assert_eq!(v.note(FeedRequest::DronePosition([1.0, 2.0])), None);
        assert_eq!(v.note(FeedRequest::Plan(Vec::new())), None);
        assert_eq!(v.note(FeedRequest::Focus(None)), None);
        let pickup = FeedRequest::Pickup {
            car: "a".into(),
            waypoint: 1,
        };
        assert_eq!(v.note(pickup.clone()), Some(pickup));
    }
}
