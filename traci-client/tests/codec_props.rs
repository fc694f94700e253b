//! Property tests of the codec: every type round-trips, a stream split at random points decodes
//! the same, arbitrary bytes never panic, hostile length prefixes are refused without allocating.

use proptest::prelude::*;
use traci_client::Batch;
use traci_client::proto::constants as c;
use traci_client::proto::frame::{self, Decoder, read_command, write_command};
use traci_client::proto::{
    Color, OwnedValue, Pos2D, Pos3D, ProtoError, Reader, SubscriptionResults, Value,
};
use traci_client::vars::vehicle;

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<i32>().prop_map(f64::from),
        -1e12f64..1e12,
        Just(c::INVALID_DOUBLE_VALUE)
    ]
}

fn text() -> impl Strategy<Value = String> {
    prop_oneof!["[a-zA-Z0-9_:#.-]{0,12}", "\\PC{0,6}"]
}

fn leaf() -> impl Strategy<Value = OwnedValue> {
    prop_oneof![
        (finite(), finite()).prop_map(|(a, b)| OwnedValue::LonLat(a, b)),
        (finite(), finite()).prop_map(|(x, y)| OwnedValue::Pos2D(Pos2D { x, y })),
        (finite(), finite(), finite()).prop_map(|(a, b, h)| OwnedValue::LonLatAlt(a, b, h)),
        (finite(), finite(), finite()).prop_map(|(x, y, z)| OwnedValue::Pos3D(Pos3D { x, y, z })),
        (text(), finite(), any::<u8>()).prop_map(|(e, p, l)| OwnedValue::Roadmap(e, p, l)),
        // Up to 300 points, so both polygon count forms occur.
        prop::collection::vec(
            (finite(), finite()).prop_map(|(x, y)| Pos2D { x, y }),
            0..300
        )
        .prop_map(OwnedValue::Polygon),
        any::<u8>().prop_map(OwnedValue::UByte),
        any::<i8>().prop_map(OwnedValue::Byte),
        any::<i32>().prop_map(OwnedValue::Int),
        finite().prop_map(OwnedValue::Double),
        text().prop_map(OwnedValue::Str),
        prop::collection::vec(text(), 0..8).prop_map(OwnedValue::StrList),
        prop::collection::vec(finite(), 0..8).prop_map(OwnedValue::DoubleList),
        any::<[u8; 4]>().prop_map(|[r, g, b, a]| OwnedValue::Color(Color { r, g, b, a })),
    ]
}

fn value() -> impl Strategy<Value = OwnedValue> {
    leaf().prop_recursive(4, 32, 6, |inner| {
        prop::collection::vec(inner, 0..6).prop_map(OwnedValue::Compound)
    })
}

/// A step reply payload carrying one variable subscription result per value, alternating the
/// short and extended command forms as SUMO does.
fn step_payload(values: &[OwnedValue]) -> Vec<u8> {
    let mut p = Vec::new();
    write_command(&mut p, c::CMD_SIMSTEP, |o| {
        o.push(0);
        o.extend_from_slice(&0i32.to_be_bytes());
    });
    p.extend_from_slice(&(values.len() as i32).to_be_bytes());
    for (i, v) in values.iter().enumerate() {
        write_command(&mut p, c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, |o| {
            let id = format!("veh{i}");
            o.extend_from_slice(&(id.len() as i32).to_be_bytes());
            o.extend_from_slice(id.as_bytes());
            o.push(1);
            o.push(c::VAR_SPEED);
            o.push(c::RTYPE_OK);
            v.encode(o);
        });
    }
    p
}

fn decode_values(payload: &[u8]) -> Vec<OwnedValue> {
    let mut res = SubscriptionResults::new();
    let mut r = Reader::new(payload);
    read_command(&mut r).expect("status");
    let n = (payload.len(), r.position());
    res.decode_step(&mut payload.to_vec(), n.1)
        .expect("results");
    res.iter_all()
        .map(|s| {
            assert!(s.error().is_none(), "{:?}", s.error());
            let o = s.object().expect("object");
            o.value(c::VAR_SPEED)
                .expect("var")
                .expect("ok")
                .to_owned_value()
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn every_type_round_trips(v in value()) {
        let mut buf = Vec::new();
        v.encode(&mut buf);
        let mut r = Reader::new(&buf);
        let back = Value::decode(&mut r).expect("decodes");
        prop_assert!(r.is_empty());
        prop_assert_eq!(back.to_owned_value(), v);
    }

    #[test]
    fn split_stream_decodes_the_same(
        messages in prop::collection::vec(prop::collection::vec(value(), 0..5), 1..5),
        cuts in prop::collection::vec(any::<prop::sample::Index>(), 0..12),
    ) {
        let payloads: Vec<Vec<u8>> = messages.iter().map(|m| step_payload(m)).collect();
        let mut stream = Vec::new();
        for p in &payloads {
            let mut m = Vec::new();
            frame::begin_message(&mut m);
            m.extend_from_slice(p);
            frame::finish_message(&mut m);
            stream.extend_from_slice(&m);
        }
        let mut points: Vec<usize> = cuts.iter().map(|i| i.index(stream.len() + 1)).collect();
        points.push(0);
        points.push(stream.len());
        points.sort_unstable();
        let mut dec = Decoder::new(frame::DEFAULT_MAX_MESSAGE);
        let mut got = Vec::new();
        for w in points.windows(2) {
            dec.feed(&stream[w[0]..w[1]]);
            while let Some(p) = dec.next_message().expect("framing") {
                got.push(p.to_vec());
            }
        }
        prop_assert_eq!(&got, &payloads);
        for (p, m) in got.iter().zip(&messages) {
            prop_assert_eq!(&decode_values(p), m);
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let _ = Value::decode(&mut Reader::new(&bytes));
        let mut r = Reader::new(&bytes);
        while read_command(&mut r).is_ok() {}
        let mut res = SubscriptionResults::new();
        res.register(c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, "v");
        for at in [0, 1, 5] {
            if res.decode_step(&mut bytes.clone(), at).is_ok() {
                for s in res.iter_all() {
                    for o in s.objects() {
                        let _ = o.id();
                        for (_, v) in o.iter() {
                            let _ = v.map(|v| v.to_owned_value());
                        }
                    }
                }
            }
        }
        let mut b = Batch::new();
        let h = b.get(vehicle::ROUTE, "v");
        let _ = b.get(vehicle::SPEED, "v");
        let mut e = Vec::new();
        if let Ok(reply) = b.decode(&bytes, &mut e) {
            let _ = reply.owned(h);
        }
        let mut d = Decoder::new(1 << 16);
        d.feed(&bytes);
        while let Ok(Some(_)) = d.next_message() {}
    }

    #[test]
    fn mutated_valid_replies_never_panic(v in value(), flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6)) {
        let mut p = step_payload(&[v]);
        for (i, b) in &flips {
            let at = i.index(p.len());
            p[at] = *b;
        }
        let mut res = SubscriptionResults::new();
        if res.decode_step(&mut p.clone(), 7).is_ok() {
            for s in res.iter_all() {
                for o in s.objects() {
                    let _ = o.value(c::VAR_SPEED).map(|v| v.map(|v| v.to_owned_value()));
                }
            }
        }
    }
}

#[test]
fn hostile_lengths_are_refused_before_allocating() {
    // A string list claiming 2^31-1 entries with 4 bytes behind it.
    let b = [c::TYPE_STRINGLIST, 0x7f, 0xff, 0xff, 0xff, 0, 0, 0, 0];
    assert!(matches!(
        Value::decode(&mut Reader::new(&b)),
        Err(ProtoError::Truncated { .. })
    ));
    // A polygon in the long count form claiming 2^31-1 points.
    let b = [c::TYPE_POLYGON, 0, 0x7f, 0xff, 0xff, 0xff];
    assert!(matches!(
        Value::decode(&mut Reader::new(&b)),
        Err(ProtoError::Truncated { .. })
    ));
    // A negative compound count.
    let b = [c::TYPE_COMPOUND, 0xff, 0xff, 0xff, 0xfe];
    assert!(matches!(
        Value::decode(&mut Reader::new(&b)),
        Err(ProtoError::BadLength { .. })
    ));
    // Subscription results claiming 2^31-1 entries.
    let mut p = vec![0x7f, 0xff, 0xff, 0xff];
    assert!(SubscriptionResults::new().decode_step(&mut p, 0).is_err());
    // A 4 GiB message prefix.
    let mut d = Decoder::new(frame::DEFAULT_MAX_MESSAGE);
    d.feed(&[0xff, 0xff, 0xff, 0xff, 1, 2, 3]);
    assert!(matches!(
        d.next_message(),
        Err(ProtoError::MessageTooLarge { .. })
    ));
}

#[test]
fn nesting_is_bounded() {
    let mut b = Vec::new();
    for _ in 0..10_000 {
        b.push(c::TYPE_COMPOUND);
        b.extend_from_slice(&1i32.to_be_bytes());
    }
    assert_eq!(
        Value::decode(&mut Reader::new(&b)),
        Err(ProtoError::TooDeep)
    );
}

#[test]
fn a_bad_result_is_skipped_and_the_next_one_kept() {
    let good = OwnedValue::Double(3.5);
    let mut p = step_payload(&[OwnedValue::Double(1.0), good.clone()]);
    // Corrupt the first result's type byte into an unknown type; its length still frames it.
    let at = p
        .iter()
        .position(|&b| b == c::TYPE_DOUBLE)
        .expect("type byte");
    p[at] = 0x55;
    let mut res = SubscriptionResults::new();
    res.decode_step(&mut p, 7).expect("framing intact");
    let all: Vec<_> = res.iter_all().collect();
    assert_eq!(all.len(), 2);
    assert_eq!(all[0].error(), Some(&ProtoError::UnknownType(0x55)));
    let o = all[1].object().expect("second result");
    assert_eq!(
        o.value(c::VAR_SPEED)
            .expect("var")
            .expect("ok")
            .to_owned_value(),
        good
    );
}

#[test]
fn per_variable_error_status_is_reported_for_that_variable() {
    let mut p = Vec::new();
    write_command(&mut p, c::CMD_SIMSTEP, |o| {
        o.push(0);
        o.extend_from_slice(&0i32.to_be_bytes());
    });
    p.extend_from_slice(&1i32.to_be_bytes());
    write_command(&mut p, c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, |o| {
        o.extend_from_slice(&1i32.to_be_bytes());
        o.push(b'v');
        o.push(2);
        o.extend_from_slice(&[c::VAR_SPEED, c::RTYPE_ERR]);
        OwnedValue::Str("no speed".into()).encode(o);
        o.extend_from_slice(&[c::VAR_ANGLE, c::RTYPE_OK]);
        OwnedValue::Double(90.0).encode(o);
    });
    let mut res = SubscriptionResults::new();
    res.register(c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, "v");
    res.decode_step(&mut p, 7).expect("decodes");
    let o = res
        .find(c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, "v")
        .and_then(|s| s.object())
        .expect("v");
    assert_eq!(
        o.get(vehicle::SPEED),
        Err(traci_client::proto::VarError::Sumo("no speed".into()))
    );
    assert_eq!(o.get(vehicle::ANGLE), Ok(90.0));
}
