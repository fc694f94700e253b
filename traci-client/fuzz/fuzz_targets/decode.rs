//! Fuzz target: every decoder of `traci_client::proto` on arbitrary bytes must return (value or
//! error) without panicking, hanging or allocating from an unchecked length.
#![no_main]

use libfuzzer_sys::fuzz_target;
use traci_client::proto::constants as c;
use traci_client::proto::frame::{read_command, Decoder};
use traci_client::proto::{Reader, SubscriptionResults, Value};
use traci_client::vars::vehicle;
use traci_client::Batch;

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

    let mut b = Batch::new();
    let route = b.get(vehicle::ROUTE, "v");
    let pos = b.get(vehicle::POSITION, "v");
    let mut entries = Vec::new();
    if let Ok(reply) = b.decode(data, &mut entries) {
        let _ = (reply.owned(route), reply.get(pos));
    }

    let mut d = Decoder::new(1 << 20);
    d.feed(data);
    while let Ok(Some(_)) = d.next_message() {}
});
