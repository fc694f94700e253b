//! Fuzz target: every decoder of `traci_client::proto` on arbitrary bytes must return (value or
//! error) without panicking, hanging or allocating from an unchecked length.
#![no_main]

use libfuzzer_sys::fuzz_target;
use traci_client::Batch;
use traci_client::proto::constants as c;
use traci_client::proto::frame::{Decoder, read_command};
use traci_client::proto::{Column, NextStops, Reader, SubscriptionResults, Value, VarType};
use traci_client::vars::vehicle;

fuzz_target!(|data: &[u8]| {
    if let Ok(v) = Value::decode(&mut Reader::new(data)) {
        let _ = v.to_owned_value();
    }
    let mut r = Reader::new(data);
    while read_command(&mut r).is_ok() {}

    let mut res = SubscriptionResults::new();
    res.register(c::RESPONSE_SUBSCRIBE_SIM_CONTEXT, "");
    if res.decode_step(&mut data.to_vec(), 0).is_ok() {
        for s in res.iter_all() {
            for o in s.objects() {
                for (_, v) in o.iter() {
                    let _ = v.map(|v| v.to_owned_value());
                }
            }
        }
    }

    // The typed fast path for the same result: columns of the bridge's variables.
    let mut res = SubscriptionResults::new();
    let columns = [
        Column::of(vehicle::POSITION),
        Column::of(vehicle::SPEED),
        Column::of(vehicle::ROAD_ID),
        Column::of(vehicle::ROUTE_INDEX),
    ];
    res.register_table(c::RESPONSE_SUBSCRIBE_SIM_CONTEXT, "", &columns);
    if res.decode_step(&mut data.to_vec(), 0).is_ok() {
        if let Some(t) = res.table(c::RESPONSE_SUBSCRIBE_SIM_CONTEXT, "") {
            let roads = t.strings(vehicle::ROAD_ID);
            for row in 0..t.len() {
                let _ = (
                    t.ids().str(row),
                    t.row_error(row),
                    roads.map(|r| r.str(row)),
                );
            }
        }
    }

    // A stop list, read by its stop count rather than its compound header.
    let _ = NextStops::decode(&mut Reader::new(data));

    let mut b = Batch::new();
    let route = b.get(vehicle::ROUTE, "v");
    let pos = b.get(vehicle::POSITION, "v");
    let stops = b.vehicle_stops("v", 0);
    let mut entries = Vec::new();
    if let Ok(reply) = b.decode(data, &mut entries) {
        let _ = (reply.owned(route), reply.get(pos), reply.get(stops));
    }

    let mut d = Decoder::new(1 << 20);
    d.feed(data);
    while let Ok(Some(_)) = d.next_message() {}
});
