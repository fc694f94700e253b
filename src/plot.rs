//! Figures for papers as standalone SVG, written by hand: one or more panels side by side on
//! shared axes, lines with markers and standard-error bars, a legend under the panels.
//!
//! Sizes are in points (a panel is 3.5 in wide, one column of a two-column paper) and the
//! text is set at 7.5-8.5 pt, so a figure included at its own width reads as set. Colours
//! are Okabe-Ito (distinguishable with every common colour-vision deficiency) and every
//! series also has its own marker shape, so the figure survives greyscale printing. The
//! output is a pure function of the data: no fonts are measured, nothing depends on the
//! machine, the same data gives the same bytes.

use std::fmt::Write as _;

/// One point with its standard-error bars (0: none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// Half-length of the x error bar.
    pub x_err: f64,
    /// Half-length of the y error bar.
    pub y_err: f64,
}

/// A named line through its points, in order, drawn in style `style` (colour and marker).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Index into the palette and the markers.
    pub style: usize,
    /// The points (non-finite ones are left out).
    pub points: Vec<Point>,
}

/// One panel: a title and its series.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Shown above the panel (empty: none).
    pub title: String,
    /// The series.
    pub series: Vec<Series>,
}

/// A figure: panels side by side sharing both axes' ranges, one legend.
#[derive(Debug, Clone)]
pub struct Figure {
    /// The SVG's `<title>` (not drawn: papers put it in the caption).
    pub title: String,
    /// The SVG's `<desc>`: what the points and bars are.
    pub desc: String,
    /// x axis label, with its unit.
    pub x_label: String,
    /// y axis label, with its unit.
    pub y_label: String,
    /// Include 0 in the y range (counts, rates).
    pub y_from_zero: bool,
    /// The panels.
    pub panels: Vec<Panel>,
}

/// Okabe-Ito colours.
pub const PALETTE: [&str; 7] = [
    "#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#000000",
];
/// The palette index of black.
pub const BLACK: usize = 6;
/// The palette index of vermillion.
pub const VERMILLION: usize = 5;

const PANEL_W: f64 = 252.0;
const PANEL_H: f64 = 180.0;
/// Plot area inside a panel: left, top, right, bottom margins.
const MARGIN: [f64; 4] = [46.0, 16.0, 14.0, 30.0];
const LEGEND_ROW: f64 = 11.0;

/// Ticks at 1, 2 or 5 times a power of ten, about five across `lo..hi`.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return vec![lo];
    }
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 6.0)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// XML text escaping.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A tick label: no trailing zeros, no "-0".
fn num(v: f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    let s = format!("{}", if r == 0.0 { 0.0 } else { r });
    s.trim_end_matches(".0").to_owned()
}

/// A marker of style `k` centred on (x, y), filled with `c`.
fn marker(k: usize, x: f64, y: f64, c: &str) -> String {
    const R: f64 = 2.8;
    // (sides, rotation in degrees); 0 sides: a circle.
    const SHAPES: [(u32, f64); 7] = [
        (0, 0.0),
        (4, 45.0),
        (3, -90.0),
        (4, 0.0),
        (3, 90.0),
        (5, -90.0),
        (6, 0.0),
    ];
    let (sides, rot) = SHAPES[k % SHAPES.len()];
    if sides == 0 {
        return format!("<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"{R}\" fill=\"{c}\"/>");
    }
    let r = if sides == 4 { R * 1.15 } else { R * 1.25 };
    let pts: Vec<String> = (0..sides)
        .map(|i| {
            let a = (rot + 360.0 * f64::from(i) / f64::from(sides)).to_radians();
            format!("{:.2},{:.2}", x + r * a.cos(), y + r * a.sin())
        })
        .collect();
    format!("<polygon points=\"{}\" fill=\"{c}\"/>", pts.join(" "))
}

/// Axis range of some values with their error bars, padded by 5%; (0, 1) when empty.
fn range(values: impl Iterator<Item = (f64, f64)>, from_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (v, e) in values {
        if v.is_finite() {
            let e = if e.is_finite() { e } else { 0.0 };
            lo = lo.min(v - e);
            hi = hi.max(v + e);
        }
    }
    if lo > hi {
        return (0.0, 1.0);
    }
    if from_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    let lo = if from_zero && lo >= 0.0 {
        0.0
    } else {
        lo - pad
    };
    (lo, hi + pad)
}

impl Figure {
    fn points(&self) -> impl Iterator<Item = &Point> {
        self.panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.points)
            .filter(|p| p.x.is_finite() && p.y.is_finite())
    }

    /// Legend entries: every series name once, in order of appearance, with its style.
    fn legend(&self) -> Vec<(&str, usize)> {
        let mut out: Vec<(&str, usize)> = Vec::new();
        for s in self.panels.iter().flat_map(|p| &p.series) {
            if !out.iter().any(|(n, _)| *n == s.name) {
                out.push((&s.name, s.style));
            }
        }
        out
    }

    /// The figure as an SVG document.
    pub fn svg(&self) -> String {
        let xr = range(self.points().map(|p| (p.x, p.x_err)), false);
        let yr = range(self.points().map(|p| (p.y, p.y_err)), self.y_from_zero);
        let n = self.panels.len().max(1) as f64;
        let width = PANEL_W * n;
        let legend = self.legend();
        let longest = legend
            .iter()
            .map(|(s, _)| s.chars().count())
            .max()
            .unwrap_or(0);
        // 5 pt a character is wider than Helvetica's and DejaVu Sans's average at 7.5 pt.
        let entry_w = 28.0 + 5.0 * longest as f64;
        let cols = ((width - 16.0) / entry_w).floor().max(1.0) as usize;
        let rows = legend.len().div_ceil(cols);
        let height = PANEL_H + 6.0 + LEGEND_ROW * rows as f64;
        let mut s = String::new();
        let _ = write!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}pt\" height=\"{height}pt\" \
             viewBox=\"0 0 {width} {height}\" font-family=\"Helvetica, Arial, sans-serif\" \
             font-size=\"7.5\">\n<title>{}</title>\n<desc>{}</desc>\n\
             <rect width=\"{width}\" height=\"{height}\" fill=\"white\"/>\n",
            esc(&self.title),
            esc(&self.desc)
        );
        for (i, panel) in self.panels.iter().enumerate() {
            self.draw_panel(&mut s, i, panel, xr, yr);
        }
        for (k, (name, style)) in legend.iter().enumerate() {
            let (col, row) = (k % cols, k / cols);
            let x = 12.0 + entry_w * col as f64;
            let y = PANEL_H + 6.0 + LEGEND_ROW * row as f64;
            let c = PALETTE[style % PALETTE.len()];
            let _ = writeln!(
                s,
                "<g class=\"legend\"><line x1=\"{x:.2}\" y1=\"{y:.2}\" x2=\"{:.2}\" y2=\"{y:.2}\" \
                 stroke=\"{c}\" stroke-width=\"1\"/>{}<text x=\"{:.2}\" y=\"{:.2}\">{}</text></g>",
                x + 16.0,
                marker(*style, x + 8.0, y, c),
                x + 20.0,
                y + 2.6,
                esc(name)
            );
        }
        s.push_str("</svg>\n");
        s
    }

    fn draw_panel(&self, s: &mut String, i: usize, panel: &Panel, xr: (f64, f64), yr: (f64, f64)) {
        let ox = PANEL_W * i as f64;
        let [ml, mt, mr, mb] = MARGIN;
        let (l, t, r, b) = (ox + ml, mt, ox + PANEL_W - mr, PANEL_H - mb);
        let sx = |x: f64| l + (x - xr.0) / (xr.1 - xr.0) * (r - l);
        let sy = |y: f64| b - (y - yr.0) / (yr.1 - yr.0) * (b - t);
        let _ = writeln!(s, "<g class=\"panel\">");
        if !panel.title.is_empty() {
            let _ = writeln!(
                s,
                "<text x=\"{:.2}\" y=\"11\" text-anchor=\"middle\" font-size=\"8.5\">{}</text>",
                (l + r) / 2.0,
                esc(&panel.title)
            );
        }
        for x in ticks(xr.0, xr.1) {
            let _ = writeln!(
                s,
                "<line x1=\"{0:.2}\" y1=\"{t}\" x2=\"{0:.2}\" y2=\"{b}\" stroke=\"#e4e4e4\" stroke-width=\"0.5\"/>\
                 <text x=\"{0:.2}\" y=\"{1:.2}\" text-anchor=\"middle\">{2}</text>",
                sx(x),
                b + 9.0,
                num(x)
            );
        }
        for y in ticks(yr.0, yr.1) {
            let _ = writeln!(
                s,
                "<line x1=\"{l}\" y1=\"{0:.2}\" x2=\"{r}\" y2=\"{0:.2}\" stroke=\"#e4e4e4\" stroke-width=\"0.5\"/>\
                 <text x=\"{1:.2}\" y=\"{2:.2}\" text-anchor=\"end\">{3}</text>",
                sy(y),
                l - 3.0,
                sy(y) + 2.6,
                num(y)
            );
        }
        let _ = writeln!(
            s,
            "<rect x=\"{l}\" y=\"{t}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\" stroke-width=\"0.6\"/>\
             <text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\" font-size=\"8.5\">{}</text>",
            r - l,
            b - t,
            (l + r) / 2.0,
            PANEL_H - 6.0,
            esc(&self.x_label)
        );
        if i == 0 {
            let _ = writeln!(
                s,
                "<text transform=\"translate({:.2} {:.2}) rotate(-90)\" text-anchor=\"middle\" font-size=\"8.5\">{}</text>",
                ox + 9.0,
                (t + b) / 2.0,
                esc(&self.y_label)
            );
        }
        for series in &panel.series {
            draw_series(s, series, &sx, &sy);
        }
        s.push_str("</g>\n");
    }
}

/// One series: its line, error bars (with caps) and markers.
fn draw_series(s: &mut String, series: &Series, sx: &dyn Fn(f64) -> f64, sy: &dyn Fn(f64) -> f64) {
    let c = PALETTE[series.style % PALETTE.len()];
    let pts: Vec<&Point> = series
        .points
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .collect();
    let path: Vec<String> = pts
        .iter()
        .map(|p| format!("{:.2},{:.2}", sx(p.x), sy(p.y)))
        .collect();
    let _ = write!(
        s,
        "<g class=\"series\"><title>{}</title><polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"1\"/>",
        esc(&series.name),
        path.join(" ")
    );
    const CAP: f64 = 1.8;
    for p in &pts {
        let (x, y) = (sx(p.x), sy(p.y));
        let line = |(xa, ya, xb, yb): (f64, f64, f64, f64)| {
            format!(
                "<line x1=\"{xa:.2}\" y1=\"{ya:.2}\" x2=\"{xb:.2}\" y2=\"{yb:.2}\" stroke=\"{c}\" stroke-width=\"0.7\"/>"
            )
        };
        if p.y_err > 0.0 && p.y_err.is_finite() {
            let (y0, y1) = (sy(p.y - p.y_err), sy(p.y + p.y_err));
            s.push_str(&line((x, y0, x, y1)));
            s.push_str(&line((x - CAP, y0, x + CAP, y0)));
            s.push_str(&line((x - CAP, y1, x + CAP, y1)));
        }
        if p.x_err > 0.0 && p.x_err.is_finite() {
            let (x0, x1) = (sx(p.x - p.x_err), sx(p.x + p.x_err));
            s.push_str(&line((x0, y, x1, y)));
            s.push_str(&line((x0, y - CAP, x0, y + CAP)));
            s.push_str(&line((x1, y - CAP, x1, y + CAP)));
        }
        s.push_str(&marker(series.style, x, y, c));
    }
    s.push_str("</g>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(ticks(0.0, 10.0), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(1234.0, 1789.0);
        assert!(t.iter().all(|&v| (1234.0..=1789.0).contains(&v)), "{t:?}");
        assert!(t.len() >= 3 && t.len() <= 7, "{t:?}");
        assert_eq!(ticks(5.0, 5.0), vec![5.0]);
    }

    fn p(x: f64, y: f64) -> Point {
        Point {
            x,
            y,
            x_err: 1.0,
            y_err: 2.0,
        }
    }

    #[test]
    fn a_figure_has_its_panels_points_legend_and_escaped_text() {
        let series = |name: &str, style, points| Series {
            name: name.into(),
            style,
            points,
        };
        let fig = Figure {
            title: "T & U".into(),
            desc: "d".into(),
            x_label: "time (s)".into(),
            y_label: "y".into(),
            y_from_zero: false,
            panels: vec![
                Panel {
                    title: "a<b".into(),
                    series: vec![
                        series("one", 0, vec![p(0.0, 1.0), p(1.0, 3.0), p(f64::NAN, 2.0)]),
                        series("two", BLACK, vec![]),
                    ],
                },
                Panel {
                    title: "c".into(),
                    series: vec![series("one", 0, vec![p(100.0, 50.0)])],
                },
            ],
        };
        let svg = fig.svg();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert!(svg.contains("width=\"504pt\""), "two panels of 3.5 in");
        assert_eq!(
            svg.matches("<circle").count(),
            3 + 1,
            "NaN left out; one legend marker"
        );
        assert_eq!(svg.matches("class=\"series\"").count(), 3);
        assert_eq!(svg.matches("class=\"legend\"").count(), 2, "each name once");
        assert_eq!(svg.matches("class=\"panel\"").count(), 2);
        assert!(svg.contains("T &amp; U") && svg.contains("a&lt;b"));
        assert!(!svg.contains("NaN"), "{svg}");
        assert_eq!(svg, fig.svg(), "same data, same bytes");
    }

    #[test]
    fn panels_share_their_axes() {
        // The same point in two panels lands at the same place in each.
        let one = |pt| Panel {
            title: String::new(),
            series: vec![Series {
                name: "s".into(),
                style: 1,
                points: vec![pt],
            }],
        };
        let fig = Figure {
            title: String::new(),
            desc: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            y_from_zero: true,
            panels: vec![one(p(10.0, 10.0)), one(p(10.0, 10.0)), one(p(20.0, 40.0))],
        };
        let svg = fig.svg();
        let polys: Vec<&str> = svg
            .split("<polyline points=\"")
            .skip(1)
            .map(|t| t.split('"').next().unwrap())
            .collect();
        let xy = |s: &str| -> (f64, f64) {
            let (x, y) = s.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        };
        let (a, b) = (xy(polys[0]), xy(polys[1]));
        assert!(
            (b.0 - a.0 - PANEL_W).abs() < 0.01 && (a.1 - b.1).abs() < 0.01,
            "{a:?} {b:?}"
        );
        assert!(svg.contains(">0</text>"), "the y range starts at zero");
    }
}
