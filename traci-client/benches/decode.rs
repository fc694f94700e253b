//! Decoding one step reply of the all-vehicles context subscription, generic path against the
//! typed fast path (a program, not a timed test; prints a Markdown table with medians).
//!
//! `cargo bench -p traci-client --bench decode -- [vehicles...]` (default 100 500 2000). The
//! reply is synthetic but laid out as SUMO 1.28 sends it (checked by `tests/table_props.rs`):
//! position, angle, speed, road id, lane position, route index and route id per vehicle, the
//! bridge's variable set. "generic" is `decode_step` plus one `ObjectView::get` per variable
//! and vehicle (what the bridge did before); "fast" is `decode_step` into the table plus one
//! read of every column value, ids and strings as bytes (what it does now).

use std::hint::black_box;
use std::time::Instant;
use traci_client::proto::constants as c;
use traci_client::proto::frame::write_command;
use traci_client::proto::{Column, OwnedValue, Pos2D, SubscriptionResults};
use traci_client::vars::vehicle;

const RESPONSE: u8 = c::RESPONSE_SUBSCRIBE_SIM_CONTEXT;

fn columns() -> [Column; 7] {
    [
        Column::of(vehicle::POSITION),
        Column::of(vehicle::ANGLE),
        Column::of(vehicle::SPEED),
        Column::of(vehicle::ROAD_ID),
        Column::of(vehicle::LANE_POSITION),
        Column::of(vehicle::ROUTE_INDEX),
        Column::of(vehicle::ROUTE_ID),
    ]
}

/// A step reply payload (status, then one all-vehicles result) with `n` vehicles.
fn reply(n: usize) -> Vec<u8> {
    let mut p = Vec::new();
    write_command(&mut p, c::CMD_SIMSTEP, |o| {
        o.push(0);
        o.extend_from_slice(&0i32.to_be_bytes());
    });
    p.extend_from_slice(&1i32.to_be_bytes());
    write_command(&mut p, RESPONSE, |o| {
        o.extend_from_slice(&0i32.to_be_bytes());
        o.push(c::CMD_GET_VEHICLE_VARIABLE);
        o.push(7);
        o.extend_from_slice(&(n as i32).to_be_bytes());
        for k in 0..n {
            let id = format!("{k}");
            o.extend_from_slice(&(id.len() as i32).to_be_bytes());
            o.extend_from_slice(id.as_bytes());
            let x = k as f64;
            let vars = [
                (c::VAR_POSITION, OwnedValue::Pos2D(Pos2D { x, y: -x })),
                (c::VAR_ANGLE, OwnedValue::Double(90.0)),
                (c::VAR_SPEED, OwnedValue::Double(12.5)),
                (
                    c::VAR_ROAD_ID,
                    OwnedValue::Str(format!("{}#{}", 27167302 + k, k % 3)),
                ),
                (c::VAR_LANEPOSITION, OwnedValue::Double(x / 7.0)),
                (c::VAR_ROUTE_INDEX, OwnedValue::Int((k % 30) as i32)),
                (c::VAR_ROUTE_ID, OwnedValue::Str(format!("!{k}"))),
            ];
            for (var, v) in vars {
                o.push(var);
                o.push(c::RTYPE_OK);
                v.encode(o);
            }
        }
    });
    p
}

/// The status command before the results is 7 bytes long.
const AT: usize = 7;

fn generic(res: &mut SubscriptionResults, buf: &mut Vec<u8>) -> f64 {
    res.decode_step(buf, AT).expect("decodes");
    let mut sum = 0.0;
    if let Some(sub) = res.find(RESPONSE, "") {
        for o in sub.objects() {
            let (Ok(p), Ok(a), Ok(v), Ok(road), Ok(lp), Ok(i), Ok(route)) = (
                o.get(vehicle::POSITION),
                o.get(vehicle::ANGLE),
                o.get(vehicle::SPEED),
                o.get(vehicle::ROAD_ID),
                o.get(vehicle::LANE_POSITION),
                o.get(vehicle::ROUTE_INDEX),
                o.get(vehicle::ROUTE_ID),
            ) else {
                continue;
            };
            sum +=
                p.x + a + v + lp + f64::from(i) + (road.len() + route.len() + o.id().len()) as f64;
        }
    }
    sum
}

fn fast(res: &mut SubscriptionResults, buf: &mut Vec<u8>) -> f64 {
    res.decode_step(buf, AT).expect("decodes");
    let Some(t) = res.table(RESPONSE, "") else {
        return 0.0;
    };
    let (Some(p), Some(a), Some(v), Some(road), Some(lp), Some(i), Some(route)) = (
        t.positions(vehicle::POSITION),
        t.doubles(vehicle::ANGLE),
        t.doubles(vehicle::SPEED),
        t.strings(vehicle::ROAD_ID),
        t.doubles(vehicle::LANE_POSITION),
        t.ints(vehicle::ROUTE_INDEX),
        t.strings(vehicle::ROUTE_ID),
    ) else {
        return 0.0;
    };
    let ids = t.ids();
    let mut sum = 0.0;
    for k in 0..t.len() {
        let strings = road.bytes(k).len() + route.bytes(k).len() + ids.bytes(k).len();
        sum += p[k].x + a[k] + v[k] + lp[k] + f64::from(i[k]) + strings as f64;
    }
    sum
}

/// Median microseconds of `f` over `runs` decodes of copies of `reply`.
fn time(reply: &[u8], runs: usize, mut f: impl FnMut(&mut Vec<u8>) -> f64) -> (f64, f64) {
    let mut times = Vec::with_capacity(runs);
    let mut check = 0.0;
    for _ in 0..runs {
        let mut buf = reply.to_vec();
        let clock = Instant::now();
        check = black_box(f(&mut buf));
        times.push(clock.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], check)
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![100, 500, 2000]
    } else {
        sizes
    };
    println!("| vehicles | reply bytes | generic median us | fast median us | generic / fast |");
    println!("|---|---|---|---|---|");
    for n in sizes {
        let r = reply(n);
        let mut g = SubscriptionResults::new();
        g.register(RESPONSE, "");
        let mut f = SubscriptionResults::new();
        f.register_table(RESPONSE, "", &columns());
        let (tg, cg) = time(&r, 301, |b| generic(&mut g, b));
        let (tf, cf) = time(&r, 301, |b| fast(&mut f, b));
        assert_eq!(cg, cf, "both paths read the same values");
        println!("| {n} | {} | {tg:.1} | {tf:.1} | {:.1} |", r.len(), tg / tf);
    }
}
