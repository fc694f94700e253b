//! Line charts with error bars as standalone SVG (for papers: vector, plain text labels,
//! a colour-blind-safe palette), written by hand: a few lines of markup, no font files.

use std::fmt::Write as _;

/// One point of a series, with standard-error bars and an optional label beside it.
#[derive(Debug, Clone)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub x_err: f64,
    pub y_err: f64,
    pub label: String,
}

/// A named line through its points, in order.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<Point>,
}

/// A chart: title, axis labels, series.
#[derive(Debug, Clone)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Okabe-Ito colours (distinguishable with every common colour-vision deficiency).
const PALETTE: [&str; 7] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
];
/// The palette index of black.
pub const BLACK: usize = 6;
/// The palette index of vermillion.
pub const VERMILLION: usize = 1;
const W: f64 = 720.0;
const H: f64 = 480.0;
/// Plot area: left, top, right, bottom.
const AREA: [f64; 4] = [80.0, 50.0, 700.0, 420.0];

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
}

/// A tick label: no trailing zeros, no "-0".
fn num(v: f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    let s = format!("{}", if r == 0.0 { 0.0 } else { r });
    s.trim_end_matches(".0").to_owned()
}

impl Chart {
    /// The data range over every point and its error bars, padded by 5%; (0, 1) when empty.
    fn range(&self, get: fn(&Point) -> (f64, f64)) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in self.series.iter().flat_map(|s| &s.points) {
            let (v, e) = get(p);
            if v.is_finite() {
                let e = if e.is_finite() { e } else { 0.0 };
                lo = lo.min(v - e);
                hi = hi.max(v + e);
            }
        }
        if lo > hi {
            return (0.0, 1.0);
        }
        let pad = if hi > lo {
            0.05 * (hi - lo)
        } else {
            0.5 * lo.abs().max(1.0)
        };
        (lo - pad, hi + pad)
    }

    /// The chart as an SVG document.
    pub fn svg(&self) -> String {
        let (x0, x1) = self.range(|p| (p.x, p.x_err));
        let (y0, y1) = self.range(|p| (p.y, p.y_err));
        let [l, t, r, b] = AREA;
        let sx = |x: f64| l + (x - x0) / (x1 - x0) * (r - l);
        let sy = |y: f64| b - (y - y0) / (y1 - y0) * (b - t);
        let mut s = String::new();
        let _ = write!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" \
             viewBox=\"0 0 {W} {H}\" font-family=\"Helvetica, Arial, sans-serif\" font-size=\"12\">\n\
             <rect width=\"{W}\" height=\"{H}\" fill=\"white\"/>\n\
             <text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
            W / 2.0,
            esc(&self.title)
        );
        for x in ticks(x0, x1) {
            let _ = writeln!(
                s,
                "<line x1=\"{0:.1}\" y1=\"{t}\" x2=\"{0:.1}\" y2=\"{b}\" stroke=\"#ddd\"/>\
                 <text x=\"{0:.1}\" y=\"{1}\" text-anchor=\"middle\">{2}</text>",
                sx(x),
                b + 16.0,
                num(x)
            );
        }
        for y in ticks(y0, y1) {
            let _ = writeln!(
                s,
                "<line x1=\"{l}\" y1=\"{0:.1}\" x2=\"{r}\" y2=\"{0:.1}\" stroke=\"#ddd\"/>\
                 <text x=\"{1}\" y=\"{2:.1}\" text-anchor=\"end\">{3}</text>",
                sy(y),
                l - 6.0,
                sy(y) + 4.0,
                num(y)
            );
        }
        let _ = write!(
            s,
            "<rect x=\"{l}\" y=\"{t}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>\n\
             <text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n\
             <text transform=\"translate(18 {}) rotate(-90)\" text-anchor=\"middle\">{}</text>\n",
            r - l,
            b - t,
            (l + r) / 2.0,
            H - 16.0,
            esc(&self.x_label),
            (t + b) / 2.0,
            esc(&self.y_label)
        );
        for (k, series) in self.series.iter().enumerate() {
            draw_series(&mut s, k, series, &sx, &sy);
        }
        s.push_str("</svg>\n");
        s
    }
}

/// One series: its line, points, error bars, labels and legend entry.
fn draw_series(
    s: &mut String,
    k: usize,
    series: &Series,
    sx: &dyn Fn(f64) -> f64,
    sy: &dyn Fn(f64) -> f64,
) {
    let c = PALETTE[k % PALETTE.len()];
    let pts: Vec<&Point> = series
        .points
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .collect();
    let path: Vec<String> = pts
        .iter()
        .map(|p| format!("{:.1},{:.1}", sx(p.x), sy(p.y)))
        .collect();
    let _ = writeln!(
        s,
        "<g class=\"series\"><polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"1.5\"/>",
        path.join(" ")
    );
    for p in &pts {
        let (x, y) = (sx(p.x), sy(p.y));
        let bar = |(xa, ya, xb, yb): (f64, f64, f64, f64)| {
            format!(
                "<line x1=\"{xa:.1}\" y1=\"{ya:.1}\" x2=\"{xb:.1}\" y2=\"{yb:.1}\" stroke=\"{c}\"/>"
            )
        };
        if p.y_err > 0.0 {
            s.push_str(&bar((x, sy(p.y - p.y_err), x, sy(p.y + p.y_err))));
        }
        if p.x_err > 0.0 {
            s.push_str(&bar((sx(p.x - p.x_err), y, sx(p.x + p.x_err), y)));
        }
        let _ = write!(
            s,
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3.5\" fill=\"{c}\"/>"
        );
        if !p.label.is_empty() {
            let _ = write!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"10\" fill=\"{c}\">{}</text>",
                x + 5.0,
                y - 5.0,
                esc(&p.label)
            );
        }
    }
    // The legend, top right inside the plot area.
    let (lx, ly) = (AREA[2] - 170.0, AREA[1] + 18.0 + 18.0 * k as f64);
    let _ = writeln!(
        s,
        "<line x1=\"{lx}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"{c}\" stroke-width=\"2\"/>\
             <text x=\"{2}\" y=\"{3}\">{4}</text></g>",
        ly,
        lx + 20.0,
        lx + 26.0,
        ly + 4.0,
        esc(&series.name)
    );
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

    #[test]
    fn a_chart_has_its_points_labels_and_escaped_text() {
        let p = |x: f64, y: f64| Point {
            x,
            y,
            x_err: 1.0,
            y_err: 2.0,
            label: "a<b".into(),
        };
        let chart = Chart {
            title: "T & U".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                Series {
                    name: "one".into(),
                    points: vec![p(0.0, 1.0), p(1.0, 3.0), p(f64::NAN, 2.0)],
                },
                Series {
                    name: "two".into(),
                    points: vec![],
                },
            ],
        };
        let svg = chart.svg();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert_eq!(svg.matches("<circle").count(), 2, "NaN points are left out");
        assert_eq!(svg.matches("class=\"series\"").count(), 2);
        assert!(svg.contains("T &amp; U") && svg.contains("a&lt;b"));
        assert!(!svg.contains("NaN"), "{svg}");
    }
}
