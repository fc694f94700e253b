//! Coordinate frames: SUMO network x/y, the planner frame, and lon/lat.
//!
//! The planner frame is SUMO's network x/y shifted so that the centre of the network's
//! `convBoundary` is the origin: metres, x east, y north (SUMO's axes already point that way).
//! Lon/lat go through the network's projection: network x/y minus `netOffset` are projected
//! coordinates in `projParameter` (UTM for OSM imports). A network without a projection has no
//! lon/lat, and asking for one is an error, never a silent x/y.

use crate::net::{Location, XY};
use dreamr_planner::feed::Vec2;

/// Error converting between frames.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// The network has no projection (`projParameter="!"`), so it has no lon/lat.
    #[error("the network has no projection (projParameter=\"!\"): lon/lat are undefined")]
    NoProjection,
    /// The projection string is not understood.
    #[error("projection \"{proj}\": {message}")]
    BadProjection {
        /// The proj.4 string.
        proj: String,
        /// What proj4rs said.
        message: String,
    },
    /// A point could not be transformed.
    #[error("cannot transform ({x}, {y}): {message}")]
    Transform {
        /// Input x.
        x: f64,
        /// Input y.
        y: f64,
        /// What proj4rs said.
        message: String,
    },
}

/// The projection pair (network's, WGS84 lon/lat).
#[derive(Clone)]
struct Projection {
    net: proj4rs::Proj,
    wgs84: proj4rs::Proj,
}

/// Converts between SUMO x/y, the planner frame and lon/lat for one network.
#[derive(Clone)]
pub struct Frames {
    origin: XY,
    net_offset: XY,
    projection: Option<Projection>,
}

impl std::fmt::Debug for Frames {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frames")
            .field("origin", &self.origin)
            .field("net_offset", &self.net_offset)
            .field("projected", &self.projection.is_some())
            .finish()
    }
}

impl Frames {
    /// Frames for a network's `<location>`; fails only on a projection proj4rs cannot read.
    ///
    /// ```
    /// use dreamr_bridge::{frames::Frames, net::{Location, XY}};
    /// let loc = Location { net_offset: XY([0.0, 0.0]), conv_boundary: [0.0, 0.0, 200.0, 100.0],
    ///     orig_boundary: [0.0, 0.0, 200.0, 100.0], proj_parameter: None };
    /// let f = Frames::new(&loc).unwrap();
    /// assert_eq!(f.sumo_to_planner(XY([100.0, 50.0])), [0.0, 0.0]);
    /// assert_eq!(f.planner_to_sumo([0.0, 0.0]), XY([100.0, 50.0]));
    /// assert!(f.sumo_to_lonlat(XY([0.0, 0.0])).is_err());
    /// ```
    pub fn new(location: &Location) -> Result<Self, FrameError> {
        let b = location.conv_boundary;
        let projection = match &location.proj_parameter {
            None => None,
            Some(p) => Some(Projection {
                net: proj(p)?,
                wgs84: proj("+proj=longlat +datum=WGS84 +no_defs")?,
            }),
        };
        Ok(Frames {
            origin: XY([(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0]),
            net_offset: location.net_offset,
            projection,
        })
    }

    /// Whether lon/lat are available.
    pub fn has_lonlat(&self) -> bool {
        self.projection.is_some()
    }

    /// SUMO x/y to the planner frame.
    pub fn sumo_to_planner(&self, p: XY) -> Vec2 {
        [p[0] - self.origin[0], p[1] - self.origin[1]]
    }

    /// Planner frame to SUMO x/y.
    pub fn planner_to_sumo(&self, p: Vec2) -> XY {
        XY([p[0] + self.origin[0], p[1] + self.origin[1]])
    }

    /// SUMO x/y to lon/lat (degrees).
    pub fn sumo_to_lonlat(&self, p: XY) -> Result<[f64; 2], FrameError> {
        let pr = self.projection.as_ref().ok_or(FrameError::NoProjection)?;
        let mut pt = (p[0] - self.net_offset[0], p[1] - self.net_offset[1], 0.0);
        proj4rs::transform::transform(&pr.net, &pr.wgs84, &mut pt).map_err(|e| {
            FrameError::Transform {
                x: p[0],
                y: p[1],
                message: e.to_string(),
            }
        })?;
        Ok([pt.0.to_degrees(), pt.1.to_degrees()])
    }

    /// Lon/lat (degrees) to SUMO x/y.
    pub fn lonlat_to_sumo(&self, ll: [f64; 2]) -> Result<XY, FrameError> {
        let pr = self.projection.as_ref().ok_or(FrameError::NoProjection)?;
        let mut pt = (ll[0].to_radians(), ll[1].to_radians(), 0.0);
        proj4rs::transform::transform(&pr.wgs84, &pr.net, &mut pt).map_err(|e| {
            FrameError::Transform {
                x: ll[0],
                y: ll[1],
                message: e.to_string(),
            }
        })?;
        Ok(XY([pt.0 + self.net_offset[0], pt.1 + self.net_offset[1]]))
    }
}

fn proj(s: &str) -> Result<proj4rs::Proj, FrameError> {
    proj4rs::Proj::from_proj_string(s).map_err(|e| FrameError::BadProjection {
        proj: s.to_owned(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sf() -> Location {
        Location {
            net_offset: XY([-549867.32, -4179840.29]),
            conv_boundary: [885.18, 111.64, 5855.25, 4941.11],
            orig_boundary: [-122.435008, 37.747669, -122.316016, 37.811375],
            proj_parameter: Some(
                "+proj=utm +zone=10 +ellps=WGS84 +datum=WGS84 +units=m +no_defs".into(),
            ),
        }
    }

    #[test]
    fn matches_sumo_convert_geo() {
        // Golden values from SUMO 1.28's traci.simulation.convertGeo on the sf-north net.
        let f = Frames::new(&sf()).unwrap();
        let golden = [
            ([0.0, 0.0], [-122.4338256804151, 37.76452764532385]),
            ([3000.0, 2500.0], [-122.39958430347158, 37.78689096208181]),
            ([5855.25, 4941.11], [-122.36697119348737, 37.80872215447134]),
        ];
        for (xy, ll) in golden {
            let got = f.sumo_to_lonlat(XY(xy)).unwrap();
            assert!(
                (got[0] - ll[0]).abs() < 1e-7 && (got[1] - ll[1]).abs() < 1e-7,
                "{got:?}"
            );
        }
    }

    #[test]
    fn lonlat_round_trip_is_centimetre_exact() {
        let f = Frames::new(&sf()).unwrap();
        for p in [[885.18, 111.64], [3000.0, 2500.0], [5855.25, 4941.11]] {
            let back = f.lonlat_to_sumo(f.sumo_to_lonlat(XY(p)).unwrap()).unwrap();
            assert!((back[0] - p[0]).abs() < 0.01 && (back[1] - p[1]).abs() < 0.01);
        }
    }

    #[test]
    fn planner_frame_is_centred_and_invertible() {
        let f = Frames::new(&sf()).unwrap();
        let c = XY([(885.18 + 5855.25) / 2.0, (111.64 + 4941.11) / 2.0]);
        assert_eq!(f.sumo_to_planner(c), [0.0, 0.0]);
        let p = XY([1234.5, 678.9]);
        let back = f.planner_to_sumo(f.sumo_to_planner(p));
        assert!((back[0] - p[0]).abs() < 1e-9 && (back[1] - p[1]).abs() < 1e-9);
    }

    #[test]
    fn no_projection_is_an_error_not_xy() {
        let mut loc = sf();
        loc.proj_parameter = None;
        let f = Frames::new(&loc).unwrap();
        assert!(matches!(
            f.sumo_to_lonlat(XY([1.0, 2.0])),
            Err(FrameError::NoProjection)
        ));
        assert!(matches!(
            f.lonlat_to_sumo([1.0, 2.0]),
            Err(FrameError::NoProjection)
        ));
    }
}
