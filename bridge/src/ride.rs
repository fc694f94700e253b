//! Which vehicles the drone may ride (`--ride`): by vehicle class, vehicle type id and id
//! pattern. Vehicles that match none are still simulated (they are traffic, their travel times
//! are learned) but are never offered to the planner.
//!
//! ```
//! use dreamr_bridge::ride::RideFilter;
//! let f: RideFilter = "passenger,bus".parse().unwrap();
//! assert!(f.matches("veh3", Some("bus"), Some("city_bus")));
//! assert!(!f.matches("t1", Some("truck"), Some("lorry")));
//! let f: RideFilter = "vtype:taxi,id:bus_*".parse().unwrap();
//! assert!(f.matches("bus_L1.4", Some("bus"), Some("coach")));
//! assert!(f.matches("x", Some("taxi"), Some("taxi")));
//! ```

use std::fmt;
use std::str::FromStr;

/// SUMO's vehicle classes (SUMO 1.28, `src/utils/common/SUMOVehicleClass.cpp`).
pub const VEHICLE_CLASSES: [&str; 34] = [
    "ignoring",
    "private",
    "emergency",
    "authority",
    "army",
    "vip",
    "pedestrian",
    "passenger",
    "hov",
    "taxi",
    "bus",
    "coach",
    "delivery",
    "truck",
    "trailer",
    "motorcycle",
    "moped",
    "bicycle",
    "evehicle",
    "tram",
    "rail_urban",
    "rail",
    "rail_electric",
    "rail_fast",
    "ship",
    "container",
    "cable_car",
    "subway",
    "aircraft",
    "wheelchair",
    "scooter",
    "drone",
    "custom1",
    "custom2",
];

/// One rule of a [`RideFilter`].
#[derive(Debug, Clone, PartialEq, Eq)]
enum Rule {
    /// The vehicle's class (`passenger`, `bus`, ...).
    Class(String),
    /// The vehicle's type id.
    Type(String),
    /// A glob over the vehicle's id (`*` any run, `?` one character).
    Id(String),
}

/// The vehicles the drone may ride: those matching any rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RideFilter {
    rules: Vec<Rule>,
}

impl Default for RideFilter {
    /// Passenger cars and buses.
    fn default() -> Self {
        RideFilter {
            rules: vec![Rule::Class("passenger".into()), Rule::Class("bus".into())],
        }
    }
}

impl RideFilter {
    /// Every vehicle.
    pub fn any() -> Self {
        RideFilter {
            rules: vec![Rule::Id("*".into())],
        }
    }

    /// Whether the rules need the vehicle's class or type (else the id decides alone).
    pub fn needs_kind(&self) -> bool {
        self.rules.iter().any(|r| !matches!(r, Rule::Id(_)))
    }

    /// Whether the vehicle `id` of class `class` and type `vtype` may be ridden (`None`: SUMO
    /// did not say; only the id rules can match it then).
    pub fn matches(&self, id: &str, class: Option<&str>, vtype: Option<&str>) -> bool {
        self.rules.iter().any(|r| match r {
            Rule::Class(c) => class == Some(c.as_str()),
            Rule::Type(t) => vtype == Some(t.as_str()),
            Rule::Id(g) => glob(g.as_bytes(), id.as_bytes()),
        })
    }
}

impl FromStr for RideFilter {
    type Err = String;

    /// A comma-separated list: a vehicle class (`passenger`, `class:bus`), a type id
    /// (`vtype:taxi`), an id pattern (`id:bus_*`), or `all`.
    fn from_str(s: &str) -> Result<Self, String> {
        let mut rules = Vec::new();
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let (kind, value) = item.split_once(':').unwrap_or(("class", item));
            let rule = match (kind, value) {
                ("class", "all" | "*") => Rule::Id("*".into()),
                ("class", c) if VEHICLE_CLASSES.contains(&c) => Rule::Class(c.into()),
                ("class", c) => {
                    return Err(format!(
                        "{c:?} is not a SUMO vehicle class (one of {}); a vehicle type is vtype:{c}, an id pattern id:{c}*",
                        VEHICLE_CLASSES.join(", ")
                    ));
                }
                ("vtype" | "type", t) if !t.is_empty() => Rule::Type(t.into()),
                ("id", g) if !g.is_empty() => Rule::Id(g.into()),
                _ => {
                    return Err(format!(
                        "{item:?}: expected a vehicle class (passenger), vtype:TYPE or id:PATTERN"
                    ));
                }
            };
            rules.push(rule);
        }
        if rules.is_empty() {
            return Err("no vehicles to ride: give e.g. passenger,bus".into());
        }
        Ok(RideFilter { rules })
    }
}

impl fmt::Display for RideFilter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, r) in self.rules.iter().enumerate() {
            if k > 0 {
                f.write_str(",")?;
            }
            match r {
                Rule::Class(c) => write!(f, "{c}")?,
                Rule::Type(t) => write!(f, "vtype:{t}")?,
                Rule::Id(g) => write!(f, "id:{g}")?,
            }
        }
        Ok(())
    }
}

/// Whether `text` matches the glob `pat` (`*` any run, `?` one byte), by the classic
/// backtracking over the last `*`: linear in practice, never exponential.
fn glob(pat: &[u8], text: &[u8]) -> bool {
    let (mut p, mut t) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while t < text.len() {
        match pat.get(p) {
            Some(b'*') => {
                star = Some((p, t));
                p += 1;
            }
            Some(&c) if c == b'?' || c == text[t] => {
                p += 1;
                t += 1;
            }
            _ => match star {
                Some((sp, st)) => {
                    p = sp + 1;
                    t = st + 1;
                    star = Some((sp, st + 1));
                }
                None => return false,
            },
        }
    }
    pat[p..].iter().all(|&c| c == b'*')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs_match_as_a_shell_does() {
        for (p, t, want) in [
            ("bus_*", "bus_L1.0", true),
            ("bus_*", "xbus_1", false),
            ("*", "", true),
            ("a?c", "abc", true),
            ("a?c", "ac", false),
            ("*.0", "cars.0", true),
            ("*.0", "cars.10", false),
            ("*0", "cars.10", true),
            ("*.0", "cars.01", false),
            ("a*b*c", "aXbYbc", true),
            ("", "x", false),
        ] {
            assert_eq!(glob(p.as_bytes(), t.as_bytes()), want, "{p} {t}");
        }
    }

    #[test]
    fn filters_parse_match_and_print() {
        let d = RideFilter::default();
        assert_eq!(d.to_string(), "passenger,bus");
        assert_eq!("passenger, bus".parse::<RideFilter>().unwrap(), d);
        assert!(d.matches("c", Some("passenger"), None));
        assert!(!d.matches("c", Some("truck"), Some("passenger")));
        assert!(!d.matches("c", None, None));
        let f: RideFilter = "vtype:taxi,id:bus_*,class:truck".parse().unwrap();
        assert!(f.needs_kind());
        assert!(f.matches("a", None, Some("taxi")));
        assert!(f.matches("bus_9", None, None));
        assert!(f.matches("t", Some("truck"), None));
        assert!(!f.matches("t", Some("passenger"), Some("car")));
        let ids: RideFilter = "id:veh*".parse().unwrap();
        assert!(!ids.needs_kind());
        assert!(
            "all"
                .parse::<RideFilter>()
                .unwrap()
                .matches("x", None, None)
        );
        assert_eq!(RideFilter::any().to_string(), "id:*");
        for (bad, want) in [
            ("car", "not a SUMO vehicle class"),
            ("", "no vehicles"),
            ("vtype:", "expected"),
            ("colour:red", "expected"),
        ] {
            let e = bad.parse::<RideFilter>().unwrap_err();
            assert!(e.contains(want), "{bad}: {e}");
        }
    }
}
