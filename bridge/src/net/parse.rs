//! Streaming `.net.xml` parser (quick-xml events over the file's bytes, no DOM).
//!
//! The whole file is read (and un-gzipped) into memory first so that errors can name the line of
//! the offending element; the parse itself is a single pass over borrowed events.

use super::{
    Connection, Edge, EdgeFunction, Junction, Lane, Location, NetError, Network, Polyline,
    SignalProgram, XY,
};
use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// Reads a `.net.xml` or `.net.xml.gz` file (gzip is recognised by its magic bytes).
pub fn read_net(path: &Path) -> Result<Network, NetError> {
    let io = |source| NetError::Io {
        path: path.to_path_buf(),
        source,
    };
    let raw = std::fs::read(path).map_err(io)?;
    let bytes = if raw.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::with_capacity(raw.len() * 8);
        flate2::read::MultiGzDecoder::new(raw.as_slice())
            .read_to_end(&mut out)
            .map_err(io)?;
        out
    } else {
        raw
    };
    parse_net_bytes(&bytes, path)
}

/// Parses network XML from memory; `path` only names the source in errors.
///
/// ```
/// let xml = br#"<net><location netOffset="0,0" convBoundary="0,0,100,0"
///   origBoundary="0,0,100,0" projParameter="!"/>
///   <edge id="a" from="J0" to="J1"><lane id="a_0" index="0" speed="13.9" length="100"
///   shape="0,0 100,0"/></edge></net>"#;
/// let net = dreamr_bridge::net::parse_net_bytes(xml, "toy.net.xml".as_ref()).unwrap();
/// assert_eq!(net.edges[0].length(), 100.0);
/// assert!(net.location.proj_parameter.is_none());
/// ```
pub fn parse_net_bytes(bytes: &[u8], path: &Path) -> Result<Network, NetError> {
    Parser {
        bytes,
        path,
        parts: Parts::default(),
    }
    .run()
}

#[derive(Default)]
struct Parts {
    location: Option<Location>,
    edges: Vec<Edge>,
    junctions: Vec<Junction>,
    /// Connections with the byte offset of their element, resolved to edge indices at the end.
    connections: Vec<(RawConnection, usize)>,
    signals: Vec<SignalProgram>,
}

struct RawConnection {
    from: String,
    to: String,
    from_lane: u32,
    to_lane: u32,
    via: Option<String>,
    signal: Option<(String, u32)>,
}

struct Parser<'a> {
    bytes: &'a [u8],
    path: &'a Path,
    parts: Parts,
}

impl<'a> Parser<'a> {
    fn run(mut self) -> Result<Network, NetError> {
        let mut reader = Reader::from_reader(self.bytes);
        reader.config_mut().check_end_names = true;
        let mut open: Vec<Vec<u8>> = Vec::new();
        let mut saw_net = false;
        loop {
            let at = reader.buffer_position() as usize;
            let event = reader.read_event().map_err(|e| {
                self.error(
                    reader.error_position() as usize,
                    format!("malformed XML: {e}"),
                )
            })?;
            match event {
                Event::Start(e) => {
                    saw_net |= e.name().as_ref() == b"net";
                    self.element(&e, at)?;
                    open.push(e.name().as_ref().to_vec());
                }
                Event::Empty(e) => self.element(&e, at)?,
                Event::End(_) => {
                    open.pop();
                }
                Event::Eof => break,
                _ => {}
            }
        }
        if let Some(name) = open.last() {
            let message = format!(
                "file ends inside <{}>: truncated net file",
                String::from_utf8_lossy(name)
            );
            return Err(self.error(self.bytes.len(), message));
        }
        if !saw_net {
            return Err(self.error(0, "no <net> element: not a SUMO network".into()));
        }
        self.finish()
    }

    fn finish(self) -> Result<Network, NetError> {
        let Parts {
            location,
            edges,
            junctions,
            connections,
            signals,
        } = self.parts;
        let location = location.ok_or_else(|| NetError::Syntax {
            path: self.path.to_path_buf(),
            line: 1,
            message: "no <location> element".into(),
        })?;
        let ids: HashMap<&str, u32> = edges
            .iter()
            .enumerate()
            .map(|(i, e)| (e.id.as_str(), i as u32))
            .collect();
        let mut resolved = Vec::with_capacity(connections.len());
        for (c, at) in connections {
            let find = |id: &str| ids.get(id).copied().map(super::EdgeIdx);
            let (Some(from), Some(to)) = (find(&c.from), find(&c.to)) else {
                let message = format!("<connection> between unknown edges {} -> {}", c.from, c.to);
                return Err(error_at(self.bytes, self.path, at, message));
            };
            let via = c.via;
            resolved.push(Connection {
                from,
                to,
                from_lane: c.from_lane,
                to_lane: c.to_lane,
                via,
                signal: c.signal,
            });
        }
        Ok(Network::new(location, edges, junctions, resolved, signals))
    }

    fn error(&self, at: usize, message: String) -> NetError {
        error_at(self.bytes, self.path, at, message)
    }

    fn element(&mut self, e: &BytesStart, at: usize) -> Result<(), NetError> {
        let attrs = || Attrs::new(e, self.bytes, self.path, at);
        match e.name().as_ref() {
            b"location" => self.parts.location = Some(location(&attrs()?)?),
            b"edge" => self.parts.edges.push(edge(&attrs()?)?),
            b"lane" => {
                let lane = lane(&attrs()?)?;
                match self.parts.edges.last_mut() {
                    Some(edge) => edge.lanes.push(lane),
                    None => return Err(self.error(at, "<lane> outside any <edge>".into())),
                }
            }
            b"junction" => self.parts.junctions.push(junction(&attrs()?)?),
            b"tlLogic" => {
                let a = attrs()?;
                let id = a.req("id")?.to_owned();
                self.parts.signals.push(SignalProgram {
                    id,
                    phases: Vec::new(),
                });
            }
            b"phase" => {
                let a = attrs()?;
                let phase = (a.num("duration")?, a.req("state")?.to_owned());
                match self.parts.signals.last_mut() {
                    Some(p) => p.phases.push(phase),
                    None => return Err(self.error(at, "<phase> outside any <tlLogic>".into())),
                }
            }
            b"connection" => {
                let a = attrs()?;
                // Connections out of internal lanes repeat what the normal ones say.
                if !a.req("from")?.starts_with(':') {
                    self.parts.connections.push((connection(&a)?, at));
                }
            }
            _ => {}
        }
        Ok(())
    }
}

fn error_at(bytes: &[u8], path: &Path, at: usize, message: String) -> NetError {
    let upto = &bytes[..at.min(bytes.len())];
    let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
    NetError::Syntax {
        path: path.to_path_buf(),
        line,
        message,
    }
}

/// The attributes of one element, decoded once, with typed accessors that report the line.
struct Attrs<'e> {
    tag: String,
    map: Vec<(&'e [u8], String)>,
    bytes: &'e [u8],
    path: &'e Path,
    at: usize,
}

impl<'e> Attrs<'e> {
    fn new(
        e: &'e BytesStart,
        bytes: &'e [u8],
        path: &'e Path,
        at: usize,
    ) -> Result<Self, NetError> {
        let tag = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        let mut map = Vec::new();
        for a in e.attributes() {
            let a = a.map_err(|err| error_at(bytes, path, at, format!("<{tag}>: {err}")))?;
            let value = a
                .unescape_value()
                .map_err(|err| error_at(bytes, path, at, format!("<{tag}>: {err}")))?;
            map.push((a.key.into_inner(), value.into_owned()));
        }
        Ok(Attrs {
            tag,
            map,
            bytes,
            path,
            at,
        })
    }

    fn err(&self, message: String) -> NetError {
        error_at(
            self.bytes,
            self.path,
            self.at,
            format!("<{}> {message}", self.tag),
        )
    }

    fn opt(&self, key: &str) -> Option<&str> {
        self.map
            .iter()
            .find(|(k, _)| *k == key.as_bytes())
            .map(|(_, v)| v.as_str())
    }

    fn req(&self, key: &str) -> Result<&str, NetError> {
        self.opt(key)
            .ok_or_else(|| self.err(format!("without {key}")))
    }

    fn num<T: std::str::FromStr>(&self, key: &str) -> Result<T, NetError> {
        let v = self.req(key)?;
        v.parse()
            .map_err(|_| self.err(format!("{key}=\"{v}\" is not a number")))
    }

    fn floats<const N: usize>(&self, key: &str) -> Result<[f64; N], NetError> {
        let v = self.req(key)?;
        let mut out = [0.0; N];
        let mut parts = v.split(',');
        for slot in &mut out {
            *slot = parts
                .next()
                .and_then(|p| p.trim().parse().ok())
                .ok_or_else(|| self.err(format!("{key}=\"{v}\": expected {N} numbers")))?;
        }
        Ok(out)
    }

    fn shape(&self, key: &str) -> Result<Option<Polyline>, NetError> {
        let Some(v) = self.opt(key) else {
            return Ok(None);
        };
        let mut points = Vec::new();
        for p in v.split_ascii_whitespace() {
            let mut xy = p.split(',').map(str::parse::<f64>);
            match (xy.next(), xy.next()) {
                (Some(Ok(x)), Some(Ok(y))) => points.push(XY([x, y])),
                _ => return Err(self.err(format!("{key}: bad point \"{p}\""))),
            }
        }
        Ok(Some(Polyline(points)))
    }
}

fn location(a: &Attrs) -> Result<Location, NetError> {
    let proj = a
        .opt("projParameter")
        .map(str::trim)
        .filter(|p| !p.is_empty() && *p != "!");
    Ok(Location {
        net_offset: XY(a.floats::<2>("netOffset")?),
        conv_boundary: a.floats::<4>("convBoundary")?,
        orig_boundary: a.floats::<4>("origBoundary")?,
        proj_parameter: proj.map(str::to_owned),
    })
}

fn edge(a: &Attrs) -> Result<Edge, NetError> {
    let function = match a.opt("function") {
        None | Some("normal") => EdgeFunction::Normal,
        Some("internal") => EdgeFunction::Internal,
        Some(_) => EdgeFunction::Other,
    };
    Ok(Edge {
        id: a.req("id")?.to_owned(),
        function,
        from: a.opt("from").map(str::to_owned),
        to: a.opt("to").map(str::to_owned),
        edge_type: a.opt("type").unwrap_or_default().to_owned(),
        lanes: Vec::new(),
    })
}

fn lane(a: &Attrs) -> Result<Lane, NetError> {
    let allows_passenger = match (a.opt("allow"), a.opt("disallow")) {
        (Some(allow), _) => allow
            .split_ascii_whitespace()
            .any(|c| c == "passenger" || c == "all"),
        (None, Some(dis)) => !dis
            .split_ascii_whitespace()
            .any(|c| c == "passenger" || c == "all"),
        (None, None) => true,
    };
    let shape = a
        .shape("shape")?
        .ok_or_else(|| a.err("without shape".into()))?;
    if shape.0.len() < 2 {
        return Err(a.err("shape has fewer than 2 points".into()));
    }
    Ok(Lane {
        id: a.req("id")?.to_owned(),
        index: a.num("index")?,
        speed: a.num("speed")?,
        length: a.num("length")?,
        shape,
        allows_passenger,
    })
}

fn junction(a: &Attrs) -> Result<Junction, NetError> {
    let pos = XY([a.num("x")?, a.num("y")?]);
    Ok(Junction {
        id: a.req("id")?.to_owned(),
        kind: a.opt("type").unwrap_or_default().to_owned(),
        pos,
    })
}

fn connection(a: &Attrs) -> Result<RawConnection, NetError> {
    Ok(RawConnection {
        from: a.req("from")?.to_owned(),
        to: a.req("to")?.to_owned(),
        from_lane: a.num("fromLane")?,
        to_lane: a.num("toLane")?,
        via: a.opt("via").map(str::to_owned),
        // linkIndex -1: the connection passes the light's junction without being controlled
        // by it (netconvert writes it for uncontrolled links of joined clusters).
        signal: match (a.opt("tl"), a.opt("linkIndex")) {
            (Some(tl), Some(_)) => match a.num::<i64>("linkIndex")? {
                i if i < 0 => None,
                i => Some((
                    tl.to_owned(),
                    u32::try_from(i).map_err(|_| a.err(format!("linkIndex {i} is too large")))?,
                )),
            },
            _ => None,
        },
    })
}
