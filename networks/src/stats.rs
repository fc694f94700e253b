//! Figures of a built network, read back from its files: edges, junctions, traffic lights, the
//! extent of its junctions, and the number of vehicles in its route file.

use std::io::BufRead;
use std::path::Path;

use quick_xml::events::{BytesStart, Event};

use crate::error::NetworkError;

/// What a built network contains.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NetStats {
    /// Edges, internal (junction) edges not counted.
    pub edges: usize,
    /// Junctions, internal ones not counted.
    pub junctions: usize,
    /// Traffic-light programs.
    pub traffic_lights: usize,
    /// East-west extent of the junctions (m).
    pub width_m: f64,
    /// North-south extent of the junctions (m).
    pub height_m: f64,
    /// Vehicles in the route file.
    pub vehicles: usize,
}

impl std::fmt::Display for NetStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} edges, {} junctions, {} traffic lights, {:.2} km x {:.2} km, {} vehicles",
            self.edges,
            self.junctions,
            self.traffic_lights,
            self.width_m / 1000.0,
            self.height_m / 1000.0,
            self.vehicles
        )
    }
}

/// Reads the figures of a `.net.xml` and its `.rou.xml`.
pub fn read(net: &Path, routes: &Path) -> Result<NetStats, NetworkError> {
    let mut stats = net_stats(open(net)?).map_err(|problem| bad(net, problem))?;
    stats.vehicles = count_vehicles(open(routes)?).map_err(|problem| bad(routes, problem))?;
    Ok(stats)
}

fn open(path: &Path) -> Result<std::io::BufReader<std::fs::File>, NetworkError> {
    let f = std::fs::File::open(path).map_err(NetworkError::io(path))?;
    Ok(std::io::BufReader::new(f))
}

fn bad(path: &Path, problem: String) -> NetworkError {
    NetworkError::BadOutput {
        tool: "the build".to_string(),
        path: path.to_path_buf(),
        problem,
    }
}

/// Counts the elements of a SUMO net (any reader; `Err` is a description of the XML problem).
///
/// ```
/// let net = r#"<net><edge id=":j_0" function="internal"/><edge id="a"/><edge id="b"/>
///   <tlLogic id="j"/><junction id="j" type="traffic_light" x="0" y="0"/>
///   <junction id=":j_0" type="internal" x="5" y="5"/><junction id="k" type="priority" x="250" y="100"/></net>"#;
/// let s = dreamr_networks::stats::net_stats(net.as_bytes()).unwrap();
/// assert_eq!((s.edges, s.junctions, s.traffic_lights), (2, 2, 1));
/// assert_eq!((s.width_m, s.height_m), (250.0, 100.0));
/// ```
pub fn net_stats(reader: impl BufRead) -> Result<NetStats, String> {
    let mut stats = NetStats::default();
    let mut extent = Extent::default();
    for_each_start(reader, |e| match e.name().as_ref() {
        b"edge" if attr(e, b"function").as_deref() != Some("internal") => stats.edges += 1,
        b"tlLogic" => stats.traffic_lights += 1,
        b"junction" if attr(e, b"type").as_deref() != Some("internal") => {
            stats.junctions += 1;
            let coord = |k: &[u8]| attr(e, k).and_then(|v| v.parse::<f64>().ok());
            if let (Some(x), Some(y)) = (coord(b"x"), coord(b"y")) {
                extent.add(x, y);
            }
        }
        _ => {}
    })?;
    (stats.width_m, stats.height_m) = extent.size();
    Ok(stats)
}

/// Counts `<vehicle>` elements of a route file.
pub fn count_vehicles(reader: impl BufRead) -> Result<usize, String> {
    let mut n = 0;
    for_each_start(reader, |e| {
        if e.name().as_ref() == b"vehicle" {
            n += 1;
        }
    })?;
    Ok(n)
}

/// Calls `f` on every start (or empty) element of an XML stream.
fn for_each_start(reader: impl BufRead, mut f: impl FnMut(&BytesStart<'_>)) -> Result<(), String> {
    let mut xml = quick_xml::Reader::from_reader(reader);
    let mut buf = Vec::new();
    loop {
        match xml.read_event_into(&mut buf) {
            Ok(Event::Start(e) | Event::Empty(e)) => f(&e),
            Ok(Event::Eof) => return Ok(()),
            Ok(_) => {}
            Err(e) => return Err(format!("XML error at byte {}: {e}", xml.buffer_position())),
        }
        buf.clear();
    }
}

fn attr(e: &BytesStart<'_>, key: &[u8]) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == key)
        .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
}

/// Running min/max of points.
#[derive(Debug, Default)]
struct Extent(Option<(f64, f64, f64, f64)>);

impl Extent {
    fn add(&mut self, x: f64, y: f64) {
        let (x0, y0, x1, y1) = self.0.unwrap_or((x, y, x, y));
        self.0 = Some((x0.min(x), y0.min(y), x1.max(x), y1.max(y)));
    }

    fn size(&self) -> (f64, f64) {
        self.0
            .map_or((0.0, 0.0), |(x0, y0, x1, y1)| (x1 - x0, y1 - y0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vehicles_are_counted_and_broken_xml_is_an_error() {
        let rou = r#"<routes><vType id="p"/><vehicle id="0"><route edges="a"/></vehicle><vehicle id="1"/></routes>"#;
        assert_eq!(count_vehicles(rou.as_bytes()), Ok(2));
        assert!(count_vehicles("<routes><vehicle id=\"0\"></routes>".as_bytes()).is_err());
    }

    #[test]
    fn empty_net_has_zero_extent() {
        let s = net_stats("<net/>".as_bytes()).unwrap();
        assert_eq!(s, NetStats::default());
    }
}
