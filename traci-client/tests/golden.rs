//! Golden transcripts: request bytes must equal what SUMO's Python client sends, replies captured
//! from SUMO 1.28 must decode to the values Python decoded (fixtures/sumo-1.28.txt, recorded by
//! fixtures/capture.py), plus the hand-checked transcripts of the TraCI notes (section 1.7).

use serde_json::Value as Json;
use traci_client::proto::constants as c;
use traci_client::proto::frame::{begin_message, finish_message};
use traci_client::proto::response::{read_status, read_version};
use traci_client::proto::{Color, Domain, Pos2D, Reader, SubscriptionResults, Value, request};
use traci_client::vars::{edge, lane, simulation, vehicle};
use traci_client::{Batch, StopRequest};

struct Record {
    label: String,
    request: Vec<u8>,
    reply: Vec<u8>,
    python: Json,
}

fn hex(s: &str) -> Vec<u8> {
    let s: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).expect("fixture hex"))
        .collect()
}

fn records() -> Vec<Record> {
    include_str!("../fixtures/sumo-1.28.txt")
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let f: Vec<&str> = l.splitn(4, '|').collect();
            Record {
                label: f[0].to_owned(),
                request: hex(f[1]),
                reply: hex(f[2]),
                python: serde_json::from_str(f[3]).expect("fixture json"),
            }
        })
        .collect()
}

/// JSON equality with floats compared to a few ulps (serde_json's float parsing is not exact).
fn same(a: &Json, b: &Json) -> bool {
    match (a, b) {
        (Json::Number(x), Json::Number(y)) => {
            let (x, y) = (
                x.as_f64().unwrap_or(f64::NAN),
                y.as_f64().unwrap_or(f64::NAN),
            );
            (x - y).abs() <= 1e-12 * x.abs().max(1.0)
        }
        (Json::Array(x), Json::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
        }
        (Json::Object(x), Json::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
        }
        _ => a == b,
    }
}

fn control(encode: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut m = Vec::new();
    begin_message(&mut m);
    encode(&mut m);
    finish_message(&mut m);
    m
}

/// Discards a handle: the fixtures only need the request bytes.
fn ignore<T>(_: T) {}

/// Builds our request for `label` as a one-command batch; `None` for the control commands.
fn batch_for(label: &str) -> Option<Batch> {
    let mut b = Batch::new();
    let red = Color {
        r: 255,
        g: 0,
        b: 0,
        a: 255,
    };
    match label {
        "getTime" => ignore(b.get(simulation::TIME, "")),
        "getDeltaT" => ignore(b.get(simulation::DELTA_T, "")),
        "vehicle.getIDList" => ignore(b.get(vehicle::ID_LIST, "")),
        "vehicle.getPosition" => ignore(b.get(vehicle::POSITION, "v0")),
        "vehicle.getSpeed" => ignore(b.get(vehicle::SPEED, "v0")),
        "vehicle.getAngle" => ignore(b.get(vehicle::ANGLE, "v0")),
        "vehicle.getRoadID" => ignore(b.get(vehicle::ROAD_ID, "v0")),
        "vehicle.getLaneID" => ignore(b.get(vehicle::LANE_ID, "v0")),
        "vehicle.getLanePosition" => ignore(b.get(vehicle::LANE_POSITION, "v0")),
        "vehicle.getRoute" => ignore(b.get(vehicle::ROUTE, "v0")),
        "vehicle.getRouteIndex" => ignore(b.get(vehicle::ROUTE_INDEX, "v0")),
        "vehicle.getLength" => ignore(b.get(vehicle::LENGTH, "v0")),
        "vehicle.getSpeed.unknown" => ignore(b.get(vehicle::SPEED, "nonexistent")),
        "lane.getShape" => ignore(b.get(lane::SHAPE, "A0A1_0")),
        "simulation.getNetBoundary" => ignore(b.get(simulation::NET_BOUNDARY, "")),
        "simulation.convertGeo" => ignore(b.convert_to_geo(50.0, 20.0)),
        "simulation.convertRoad" => ignore(b.convert_xy_to_road(50.0, 20.0, "ignoring")),
        "simulation.findRoute" => ignore(b.find_route("A0A1", "B1B2", "", -1.0, 0)),
        "edge.getTraveltime" => ignore(b.get(edge::CURRENT_TRAVEL_TIME, "A0A1")),
        "poi.add" => ignore(b.poi_add("drone", Pos2D { x: 10.0, y: 20.0 }, red, "drone", 10)),
        "poi.setPosition" => ignore(b.poi_set_position("drone", Pos2D { x: 11.0, y: 21.0 })),
        "poi.remove" => ignore(b.poi_remove("drone", 10)),
        "vehicle.setStop" => {
            ignore(b.vehicle_set_stop("v0", &StopRequest::new("B1B2", 50.0, 0, 5.0)))
        }
        "route.add" => ignore(b.route_add("r1", &["A0A1", "A1B1"])),
        "vehicle.add" => ignore(b.vehicle_add("v2", "r1", "DEFAULT_VEHTYPE", "now")),
        _ => return None,
    }
    Some(b)
}

fn control_for(label: &str) -> Vec<u8> {
    let sv = [c::VAR_POSITION, c::VAR_SPEED];
    let cv = [c::VAR_SPEED, c::VAR_EDGES, c::VAR_ROUTE_INDEX];
    let (b, e) = (request::SUBSCRIBE_BEGIN, request::SUBSCRIBE_END);
    match label {
        "getVersion" => control(request::get_version),
        "setOrder" => control(|m| request::set_order(m, 1)),
        "step0" | "step_with_subscriptions" => control(|m| request::simulation_step(m, 0.0)),
        "step_to_3" => control(|m| request::simulation_step(m, 3.0)),
        "close" => control(request::close),
        "vehicle.subscribe" => control(|m| request::subscribe(m, Domain::VEHICLE, "v0", &sv, b, e)),
        "simulation.subscribeContext" => control(|m| {
            request::subscribe_context(m, Domain::SIMULATION, "", Domain::VEHICLE, 1e9, &cv, b, e)
        }),
        other => panic!("no encoder for fixture {other}"),
    }
}

#[test]
fn requests_match_python_traci_byte_for_byte() {
    let recs = records();
    assert!(recs.len() >= 30, "fixture file too short");
    for r in &recs {
        let ours = match batch_for(&r.label) {
            Some(mut b) => b.message().to_vec(),
            None => control_for(&r.label),
        };
        assert_eq!(ours, r.request, "request bytes differ for {}", r.label);
    }
}

fn json_of(v: Value<'_>) -> Json {
    match v {
        Value::Double(d) => Json::from(d),
        Value::Int(i) => Json::from(i),
        Value::UByte(u) => Json::from(u),
        Value::Str(s) => Json::from(s),
        Value::StrList(l) => Json::from(l.iter().collect::<Vec<_>>()),
        Value::Pos2D(p) => Json::from(vec![p.x, p.y]),
        Value::LonLat(a, b) => Json::from(vec![a, b]),
        Value::Polygon(s) => Json::from(s.iter().map(|p| vec![p.x, p.y]).collect::<Vec<_>>()),
        Value::Roadmap(e, p, l) => serde_json::json!([e, p, l]),
        Value::Compound(cp) => Json::from(cp.iter().map(json_of).collect::<Vec<_>>()),
        other => panic!("no json form for {other:?}"),
    }
}

#[test]
fn replies_decode_to_pythons_values() {
    let mut entries = Vec::new();
    let mut checked = 0;
    for r in records() {
        let Some(mut b) = batch_for(&r.label) else {
            continue;
        };
        let _ = b.message();
        let reply = b
            .decode(&r.reply[4..], &mut entries)
            .expect("reply decodes");
        let got = match reply.value(0) {
            Ok(Some(v)) => json_of(v),
            Ok(None) => Json::Null,
            Err(e) => {
                serde_json::json!({ "error": e.to_string().trim_start_matches("sumo error: ") })
            }
        };
        let expected = match (r.label.as_str(), &r.python) {
            // Python returns only the route's edges; we decode the whole 13-field stage.
            ("simulation.findRoute", p) => {
                let edges = got.get(4).cloned().unwrap_or(Json::Null);
                assert!(same(&edges, p), "findRoute edges");
                checked += 1;
                continue;
            }
            (_, p) => p.clone(),
        };
        assert!(
            same(&got, &expected),
            "{}: ours {got}, python {expected}",
            r.label
        );
        checked += 1;
    }
    assert!(checked >= 24, "only {checked} replies checked");
}

#[test]
fn control_replies_decode() {
    for r in records() {
        let payload = &r.reply[4..];
        let mut rd = Reader::new(payload);
        match r.label.as_str() {
            "getVersion" => {
                read_status(&mut rd, c::CMD_GETVERSION).expect("status");
                assert_eq!(read_version(&mut rd).expect("version"), (22, "SUMO 1.28.0"));
            }
            "setOrder" | "close" => {
                let cmd = r.request[5];
                assert!(read_status(&mut rd, cmd).expect("status").is_ok());
                assert!(rd.is_empty());
            }
            "step0" | "step_to_3" => {
                read_status(&mut rd, c::CMD_SIMSTEP).expect("status");
                let mut res = SubscriptionResults::new();
                res.decode_step(&mut payload.to_vec(), rd.position())
                    .expect("step");
                assert!(res.is_empty());
            }
            _ => {}
        }
    }
}

#[test]
fn step_subscription_results_match_python() {
    let recs = records();
    let rec = recs
        .iter()
        .find(|r| r.label == "step_with_subscriptions")
        .expect("fixture");
    let mut res = SubscriptionResults::new();
    res.register(c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, "v0");
    res.register(c::RESPONSE_SUBSCRIBE_SIM_CONTEXT, "");
    let payload = &rec.reply[4..];
    let mut rd = Reader::new(payload);
    read_status(&mut rd, c::CMD_SIMSTEP).expect("status");
    res.decode_step(&mut payload.to_vec(), rd.position())
        .expect("results");
    assert_eq!(res.iter().count(), 2);

    let v0 = res
        .find(c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, "v0")
        .expect("v0 result");
    let obj = v0.object().expect("object");
    let py = &rec.python["vehicle"];
    let pos = obj.get(vehicle::POSITION).expect("pos");
    assert!(same(&Json::from(vec![pos.x, pos.y]), &py["66"]));
    assert!(same(
        &Json::from(obj.get(vehicle::SPEED).expect("speed")),
        &py["64"]
    ));

    let ctx = res
        .find(c::RESPONSE_SUBSCRIBE_SIM_CONTEXT, "")
        .expect("context result");
    assert_eq!(ctx.context_domain(), Some(c::CMD_GET_VEHICLE_VARIABLE));
    let py = rec.python["context"].as_object().expect("context json");
    assert_eq!(ctx.objects().len(), py.len());
    for o in ctx.objects() {
        let p = &py[o.id()];
        assert!(
            same(&Json::from(o.get(vehicle::SPEED).expect("speed")), &p["64"]),
            "{}",
            o.id()
        );
        assert_eq!(
            Json::from(
                o.get(vehicle::ROUTE)
                    .expect("route")
                    .iter()
                    .collect::<Vec<_>>()
            ),
            p["84"]
        );
        assert_eq!(
            Json::from(o.get(vehicle::ROUTE_INDEX).expect("index")),
            p["105"]
        );
    }
}

/// The transcripts of the TraCI notes, section 1.7 (values filled in where the notes elide them).
#[test]
fn notes_transcripts() {
    assert_eq!(control(request::get_version), hex("00000006 02 00"));
    assert_eq!(
        control(|m| request::set_order(m, 1)),
        hex("0000000a 06 03 00000001")
    );
    assert_eq!(
        control(|m| request::simulation_step(m, 0.0)),
        hex("0000000e 0a 02 0000000000000000")
    );
    assert_eq!(control(request::close), hex("00000006 02 7f"));
    let mut b = Batch::new();
    b.get(vehicle::ID_LIST, "");
    assert_eq!(b.message(), hex("0000000b 07 a4 00 00000000"));
    let mut b = Batch::new();
    b.get(vehicle::SPEED, "nonexistent");
    assert_eq!(
        b.message(),
        &hex("00000016 12 a4 40 0000000b 6e6f6e6578697374656e74")[..]
    );
    let sub = control(|m| {
        request::subscribe(
            m,
            Domain::VEHICLE,
            "0",
            &[0x42, 0x40],
            c::INVALID_DOUBLE_VALUE,
            -c::INVALID_DOUBLE_VALUE,
        )
    });
    assert_eq!(
        sub,
        hex("0000001e 1a d4 c1d0000000000000 41d0000000000000 00000001 30 02 42 40")
    );

    // Version reply.
    let rep = hex("00000020 07 00 00 00000000 15 00 00000016 0000000b 53554d4f20312e32382e30");
    let mut r = Reader::new(&rep[4..]);
    read_status(&mut r, 0).expect("status");
    assert_eq!(read_version(&mut r).expect("version"), (22, "SUMO 1.28.0"));

    // ID list reply.
    let rep = hex(
        "00000026 07 a4 00 00000000 1b b4 00 00000000 0e 00000003 00000001 30 00000001 31 00000001 32",
    );
    let mut b = Batch::new();
    let h = b.get(vehicle::ID_LIST, "");
    let mut e = Vec::new();
    let reply = b.decode(&rep[4..], &mut e).expect("decodes");
    assert_eq!(reply.owned(h).expect("ids"), vec!["0", "1", "2"]);

    // Subscription in a step reply, extended command form (00 0000002a e4 ...).
    let (x, y, v) = (12.5f64, -3.25f64, 8.0f64);
    let mut rep = hex("00000039 07 02 00 00000000 00000001 00 0000002a e4 00000001 30 02 42 00 01");
    rep.extend_from_slice(&x.to_be_bytes());
    rep.extend_from_slice(&y.to_be_bytes());
    rep.extend_from_slice(&hex("40 00 0b"));
    rep.extend_from_slice(&v.to_be_bytes());
    assert_eq!(rep.len(), 0x39);
    let mut res = SubscriptionResults::new();
    res.register(c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, "0");
    let mut r = Reader::new(&rep[4..]);
    read_status(&mut r, c::CMD_SIMSTEP).expect("status");
    let at = r.position();
    res.decode_step(&mut rep[4..].to_vec(), at)
        .expect("results");
    let o = res
        .find(c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, "0")
        .and_then(|s| s.object())
        .expect("obj");
    assert_eq!(o.get(vehicle::POSITION).expect("pos"), Pos2D { x, y });
    assert_eq!(o.get(vehicle::SPEED).expect("speed"), v);
}
