//! The DreamrHHP solver log (the solver's `-output.json`, what the authors'
//! `solution_plotter.jl` reads): every observed epoch beside the drone after the step that
//! reached it, written epoch by epoch (flushed each time) so that a run that dies keeps
//! everything up to its last epoch. `dreamr run` writes it as `trace.json`, `dreamr simulate
//! --solver-log` per episode.
//!
//! Layout (hhp-reference.md section 9.5, the solver's `-output.json`):
//! `{"start_pos": [x, y], "goal_pos": [x, y], "epoch_duration": 5, "epochs": {"1": {"time": t,
//! "car-info": {...}, "drone-info": {"pos": [x, y], "on_car": "id" or ""}}, ...},
//! "num_epochs": n, "success": bool}`; positions in DreamrHHP grid units (1 unit = 5 km, the
//! planner frame scaled), ETAs in seconds. A trace cut short ends with `"error": "..."`.

use crate::episode::METRES_PER_UNIT;
use crate::feed::{CarInfo, Epoch, Vec2};
use crate::sim::{Drone, EpisodeObserver};
use std::io::Write;

fn units(p: Vec2) -> [f64; 2] {
    [p[0] / METRES_PER_UNIT, p[1] / METRES_PER_UNIT]
}

fn json<T: serde::Serialize + ?Sized>(v: &T) -> String {
    // Serialising plain numbers, strings and arrays cannot fail.
    serde_json::to_string(v).unwrap_or_else(|_| "null".into())
}

/// Streams a trace to `W`.
#[derive(Debug)]
pub struct TraceWriter<W: Write> {
    out: W,
    written: u32,
}

impl<W: Write> TraceWriter<W> {
    /// Writes the header.
    pub fn new(mut out: W, start: Vec2, goal: Vec2, epoch_duration: f64) -> std::io::Result<Self> {
        write!(
            out,
            "{{\"start_pos\":{},\"goal_pos\":{},\"epoch_duration\":{},\"epochs\":{{",
            json(&units(start)),
            json(&units(goal)),
            json(&epoch_duration)
        )?;
        out.flush()?;
        Ok(TraceWriter { out, written: 0 })
    }

    /// Appends one observed epoch and the drone after it; flushed.
    pub fn epoch(
        &mut self,
        epoch: &Epoch,
        drone: Vec2,
        on_car: Option<&str>,
    ) -> std::io::Result<()> {
        let sep = if self.written > 0 { "," } else { "" };
        let mut s = format!(
            "{sep}\n\"{}\":{{\"time\":{},\"car-info\":{{",
            epoch.index,
            json(&epoch.time)
        );
        for (i, car) in epoch.cars.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            car_json(&mut s, car);
        }
        s.push_str(&format!(
            "}},\"drone-info\":{{\"pos\":{},\"on_car\":{}}}}}",
            json(&units(drone)),
            json(on_car.unwrap_or(""))
        ));
        self.out.write_all(s.as_bytes())?;
        self.out.flush()?;
        self.written += 1;
        Ok(())
    }

    /// Closes the document: the outcome, and the error that ended the run early, if any.
    pub fn finish(mut self, success: bool, error: Option<&str>) -> std::io::Result<W> {
        write!(
            self.out,
            "\n}},\"num_epochs\":{},\"success\":{success}",
            self.written
        )?;
        if let Some(e) = error {
            write!(self.out, ",\"error\":{}", json(e))?;
        }
        self.out.write_all(b"}\n")?;
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Each epoch of an episode into the log.
impl<W: Write> EpisodeObserver for TraceWriter<W> {
    fn epoch(&mut self, e: &Epoch, drone: &Drone, _elapsed: f64) -> std::io::Result<()> {
        TraceWriter::epoch(self, e, drone.state.pos, drone.riding.as_deref())
    }
}

fn car_json(s: &mut String, car: &CarInfo) {
    s.push_str(&format!(
        "{}:{{\"pos\":{},\"route\":",
        json(&car.id),
        json(&units(car.pos))
    ));
    match &car.route {
        None => s.push_str("null"),
        Some(route) => {
            s.push('{');
            for (i, w) in route.iter().enumerate() {
                let sep = if i > 0 { "," } else { "" };
                s.push_str(&format!(
                    "{sep}\"{}\":[{},{}]",
                    w.id,
                    json(&units(w.pos)),
                    json(&w.eta)
                ));
            }
            s.push('}');
        }
    }
    s.push('}');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::feed::Waypoint;

    fn epoch() -> Epoch {
        let wp = Waypoint {
            id: 3,
            pos: [5000.0, -2500.0],
            eta: 12.5,
        };
        let cars = vec![
            CarInfo {
                id: "v".into(),
                pos: [0.0, 0.0],
                route: Some(vec![wp]),
                track: vec![],
            },
            CarInfo {
                id: "w".into(),
                pos: [500.0, 0.0],
                route: None,
                track: vec![],
            },
        ];
        Epoch {
            index: 1,
            time: 5.0,
            cars,
        }
    }

    #[test]
    fn writes_the_solver_output_format() {
        let mut t = TraceWriter::new(Vec::new(), [0.0, 0.0], [2500.0, 0.0], 5.0).unwrap();
        t.epoch(&epoch(), [50.0, 0.0], Some("v")).unwrap();
        let out = String::from_utf8(t.finish(true, None).unwrap()).unwrap();
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["goal_pos"][0], 0.5);
        assert_eq!(v["num_epochs"], 1);
        assert_eq!(v["success"], true);
        let e = &v["epochs"]["1"];
        assert_eq!(e["car-info"]["v"]["route"]["3"][0][0], 1.0);
        assert_eq!(e["car-info"]["v"]["route"]["3"][1], 12.5);
        assert!(e["car-info"]["w"]["route"].is_null());
        assert_eq!(e["drone-info"]["on_car"], "v");
        assert_eq!(e["drone-info"]["pos"][0], 0.01);
    }

    #[test]
    fn a_cut_run_is_still_valid_json_with_its_error() {
        let mut t = TraceWriter::new(Vec::new(), [0.0, 0.0], [1.0, 1.0], 5.0).unwrap();
        t.epoch(&epoch(), [0.0, 0.0], None).unwrap();
        let out = t.finish(false, Some("the simulator died")).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        assert_eq!(v["error"], "the simulator died");
        assert_eq!(v["epochs"]["1"]["drone-info"]["on_car"], "");
    }
}
