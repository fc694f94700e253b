//! The SVG map of a run: the road network, the drone's path with its rides highlighted, start
//! and goal, and the map-data attribution (ODbL for OpenStreetMap networks).

use crate::net::{EdgeFunction, Network, XY};
use std::fmt::Write;

/// The OpenStreetMap attribution that must accompany any map built from OSM data.
pub const OSM_ATTRIBUTION: &str =
    "Map data (c) OpenStreetMap contributors, ODbL 1.0, https://www.openstreetmap.org/copyright";

/// One sample of the drone's path (SUMO x/y) and whether it was riding then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Position (SUMO x/y).
    pub pos: XY,
    /// Riding a car at this sample.
    pub riding: bool,
}

/// What to draw besides the network.
#[derive(Debug, Clone, Default)]
pub struct MapContent<'a> {
    /// The drone's path, in time order.
    pub path: &'a [PathPoint],
    /// Start (SUMO x/y).
    pub start: Option<XY>,
    /// Goal (SUMO x/y).
    pub goal: Option<XY>,
    /// Title line.
    pub title: String,
    /// Attribution text (e.g. [`OSM_ATTRIBUTION`]); drawn when present.
    pub attribution: Option<&'a str>,
}

/// Pixel width of the map; the height follows the network's aspect ratio.
const WIDTH: f64 = 1000.0;

struct Canvas {
    min: XY,
    scale: f64,
    height: f64,
}

impl Canvas {
    fn new(net: &Network) -> Self {
        let b = net.location.conv_boundary;
        let (w, h) = ((b[2] - b[0]).max(1.0), (b[3] - b[1]).max(1.0));
        let pad = 0.03 * w.max(h);
        let scale = WIDTH / (w + 2.0 * pad);
        Canvas {
            min: XY([b[0] - pad, b[1] - pad]),
            scale,
            height: (h + 2.0 * pad) * scale,
        }
    }

    /// SVG's y axis points down, SUMO's up.
    fn px(&self, p: XY) -> (f64, f64) {
        (
            (p[0] - self.min[0]) * self.scale,
            self.height - (p[1] - self.min[1]) * self.scale,
        )
    }

    fn points(&self, pts: &[XY]) -> String {
        let mut s = String::with_capacity(pts.len() * 14);
        for (i, &p) in pts.iter().enumerate() {
            let (x, y) = self.px(p);
            if i > 0 {
                s.push(' ');
            }
            let _ = write!(s, "{x:.1},{y:.1}");
        }
        s
    }
}

/// Renders the map as an SVG document (deterministic: same input, same bytes).
///
/// ```
/// use dreamr_bridge::{net::{parse_net_bytes, XY}, svg::*};
/// let xml = br#"<net><location netOffset="0,0" convBoundary="0,0,100,50"
///   origBoundary="0,0,100,50" projParameter="!"/><edge id="a" from="A" to="B">
///   <lane id="a_0" index="0" speed="10" length="100" shape="0,0 100,50"/></edge></net>"#;
/// let net = parse_net_bytes(xml, "toy".as_ref()).unwrap();
/// let path = [PathPoint { pos: XY([0.0, 0.0]), riding: false }, PathPoint { pos: XY([50.0, 25.0]), riding: true }];
/// let svg = render(&net, &MapContent { path: &path, ..Default::default() });
/// assert!(svg.starts_with("<svg") && svg.contains("class=\"ride\""));
/// ```
pub fn render(net: &Network, content: &MapContent) -> String {
    let c = Canvas::new(net);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH:.0}" height="{:.0}" viewBox="0 0 {WIDTH:.0} {:.0}">"#,
        c.height, c.height
    );
    s.push_str(concat!(
        "<style>.road{fill:none;stroke:#bbb;stroke-width:1}",
        ".fly{fill:none;stroke:#1f6fd1;stroke-width:2.5}",
        ".ride{fill:none;stroke:#e8590c;stroke-width:4.5;stroke-linecap:round}",
        "text{font-family:sans-serif}</style>\n"
    ));
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    s.push_str("<g id=\"roads\">\n");
    for e in net
        .edges
        .iter()
        .filter(|e| e.function == EdgeFunction::Normal)
    {
        if let Some(l) = e.lanes.first() {
            let _ = writeln!(
                s,
                r#"<polyline class="road" points="{}"/>"#,
                c.points(&l.shape.0)
            );
        }
    }
    s.push_str("</g>\n");
    draw_path(&mut s, &c, content.path);
    draw_marker(&mut s, &c, content.start, "#2b8a3e", "start");
    draw_marker(&mut s, &c, content.goal, "#c92a2a", "goal");
    let _ = writeln!(
        s,
        r#"<text x="10" y="22" font-size="16">{}</text>"#,
        escape(&content.title)
    );
    if let Some(a) = content.attribution {
        let _ = writeln!(
            s,
            r##"<text x="10" y="{:.0}" font-size="11" fill="#555">{}</text>"##,
            c.height - 8.0,
            escape(a)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// The path as runs of flight and ride polylines (a ride run starts at the boarding point).
fn draw_path(s: &mut String, c: &Canvas, path: &[PathPoint]) {
    s.push_str("<g id=\"drone\">\n");
    let mut i = 0;
    while i + 1 < path.len() {
        let riding = path[i + 1].riding;
        let mut j = i + 1;
        while j + 1 < path.len() && path[j + 1].riding == riding {
            j += 1;
        }
        let pts: Vec<XY> = path[i..=j].iter().map(|p| p.pos).collect();
        let class = if riding { "ride" } else { "fly" };
        let _ = writeln!(
            s,
            r#"<polyline class="{class}" points="{}"/>"#,
            c.points(&pts)
        );
        i = j;
    }
    s.push_str("</g>\n");
}

fn draw_marker(s: &mut String, c: &Canvas, at: Option<XY>, colour: &str, label: &str) {
    let Some(p) = at else { return };
    let (x, y) = c.px(p);
    let _ = writeln!(
        s,
        r#"<circle cx="{x:.1}" cy="{y:.1}" r="7" fill="{colour}"/><text x="{:.1}" y="{:.1}" font-size="13" fill="{colour}">{label}</text>"#,
        x + 9.0,
        y - 9.0
    );
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::parse_net_bytes;

    fn net() -> Network {
        let xml = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/testdata/line-net.xml"
        ));
        parse_net_bytes(&xml.unwrap(), "line".as_ref()).unwrap()
    }

    #[test]
    fn draws_roads_rides_and_attribution() {
        let p = |x: f64, riding| PathPoint {
            pos: XY([x, 0.0]),
            riding,
        };
        let path = [
            p(0.0, false),
            p(100.0, false),
            p(200.0, true),
            p(300.0, true),
            p(400.0, false),
        ];
        let content = MapContent {
            path: &path,
            start: Some(XY([0.0, 0.0])),
            goal: Some(XY([400.0, 0.0])),
            title: "a <test>".into(),
            attribution: Some(OSM_ATTRIBUTION),
        };
        let svg = render(&net(), &content);
        assert_eq!(svg.matches("class=\"road\"").count(), 3);
        assert_eq!(svg.matches("class=\"ride\"").count(), 1);
        assert_eq!(svg.matches("class=\"fly\"").count(), 2);
        assert!(svg.contains("OpenStreetMap contributors, ODbL 1.0"));
        assert!(svg.contains("a &lt;test&gt;"));
        assert_eq!(svg, render(&net(), &content));
    }

    #[test]
    fn no_attribution_unless_asked() {
        let svg = render(&net(), &MapContent::default());
        assert!(!svg.contains("OpenStreetMap"));
    }
}
