//! Property tests of the typed fast path (`proto::table`) against the generic path: the same
//! step reply bytes, decoded once through `SubscriptionResults::register` + `ObjectView::get`
//! and once through `register_table`, give the same values and the same errors, on exact
//! layouts, on per-row deviations (error status, other type, other order, a variable twice),
//! on other variable counts, and on truncated or mutated bytes (never a panic).

use proptest::prelude::*;
use traci_client::proto::constants as c;
use traci_client::proto::frame::write_command;
use traci_client::proto::{
    Column, OwnedValue, Pos2D, ProtoError, SubscriptionResults, TableView, VarError,
};
use traci_client::vars::vehicle;

const RESPONSE: u8 = c::RESPONSE_SUBSCRIBE_SIM_CONTEXT;

fn columns() -> [Column; 4] {
    [
        Column::of(vehicle::POSITION),
        Column::of(vehicle::SPEED),
        Column::of(vehicle::ROAD_ID),
        Column::of(vehicle::ROUTE_INDEX),
    ]
}

/// How one object's variables are laid out on the wire.
#[derive(Debug, Clone)]
enum Layout {
    Exact,
    /// Variable `k` carries an error status (and SUMO's text).
    ErrorStatus(usize),
    /// Variable `k` arrives as another type.
    OtherType(usize),
    /// The variables in reverse order.
    Reversed,
    /// Variable `k` replaced by a second copy of variable `k + 1`.
    Twice(usize),
}

#[derive(Debug, Clone)]
struct Obj {
    id: String,
    pos: (f64, f64),
    speed: f64,
    road: String,
    index: i32,
    layout: Layout,
}

fn layout() -> impl Strategy<Value = Layout> {
    prop_oneof![
        6 => Just(Layout::Exact),
        1 => (0..4usize).prop_map(Layout::ErrorStatus),
        1 => (0..4usize).prop_map(Layout::OtherType),
        1 => Just(Layout::Reversed),
        1 => (0..3usize).prop_map(Layout::Twice),
    ]
}

fn obj() -> impl Strategy<Value = Obj> {
    (
        "[a-z0-9_.#]{0,10}",
        (-1e6f64..1e6, -1e6f64..1e6),
        0.0f64..40.0,
        prop_oneof!["[A-Za-z0-9#_-]{1,12}", ":[a-z0-9_]{1,8}", "\\PC{0,4}"],
        -1i32..60,
        layout(),
    )
        .prop_map(|(id, pos, speed, road, index, layout)| Obj {
            id,
            pos,
            speed,
            road,
            index,
            layout,
        })
}

/// Variable `k` of `o` as (var id, value), in column order.
fn entry(o: &Obj, k: usize) -> (u8, OwnedValue) {
    let p = Pos2D {
        x: o.pos.0,
        y: o.pos.1,
    };
    match k {
        0 => (c::VAR_POSITION, OwnedValue::Pos2D(p)),
        1 => (c::VAR_SPEED, OwnedValue::Double(o.speed)),
        2 => (c::VAR_ROAD_ID, OwnedValue::Str(o.road.clone())),
        _ => (c::VAR_ROUTE_INDEX, OwnedValue::Int(o.index)),
    }
}

fn other_type(v: &OwnedValue) -> OwnedValue {
    match v {
        OwnedValue::Str(_) => OwnedValue::Double(1.0),
        OwnedValue::Int(i) => OwnedValue::Double(f64::from(*i)),
        _ => OwnedValue::Str("x".into()),
    }
}

/// The object's variables on the wire; `extra` appends one more (an unasked variable) and
/// `drop_last` leaves the last one out, so the result's variable count differs from the table's.
fn encode_obj(out: &mut Vec<u8>, o: &Obj, extra: bool, drop_last: bool) {
    out.extend_from_slice(&(o.id.len() as i32).to_be_bytes());
    out.extend_from_slice(o.id.as_bytes());
    let n = if drop_last { 3 } else { 4 };
    let mut vars: Vec<(u8, u8, OwnedValue)> = (0..n)
        .map(|k| {
            let (var, v) = entry(o, k);
            (var, c::RTYPE_OK, v)
        })
        .collect();
    match o.layout {
        Layout::Exact => {}
        Layout::ErrorStatus(k) if k < n => {
            vars[k].1 = c::RTYPE_ERR;
            vars[k].2 = OwnedValue::Str(format!("no variable {k}"));
        }
        Layout::OtherType(k) if k < n => vars[k].2 = other_type(&vars[k].2),
        Layout::Reversed => vars.reverse(),
        Layout::Twice(k) if k + 1 < n => vars[k] = vars[k + 1].clone(),
        _ => {}
    }
    if extra {
        vars.push((c::VAR_ANGLE, c::RTYPE_OK, OwnedValue::Double(90.0)));
    }
    for (var, status, v) in vars {
        out.push(var);
        out.push(status);
        v.encode(out);
    }
}

/// A step reply payload (status, then the results): a vehicle variable result, the
/// all-vehicles context result, and another variable result after it.
fn payload(objs: &[Obj], extra: bool, drop_last: bool) -> Vec<u8> {
    let mut p = Vec::new();
    write_command(&mut p, c::CMD_SIMSTEP, |o| {
        o.push(0);
        o.extend_from_slice(&0i32.to_be_bytes());
    });
    p.extend_from_slice(&3i32.to_be_bytes());
    let variable = |p: &mut Vec<u8>| {
        write_command(p, c::RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, |o| {
            o.extend_from_slice(&1i32.to_be_bytes());
            o.push(b'v');
            o.push(1);
            o.extend_from_slice(&[c::VAR_SPEED, c::RTYPE_OK]);
            OwnedValue::Double(3.0).encode(o);
        })
    };
    variable(&mut p);
    write_command(&mut p, RESPONSE, |o| {
        o.extend_from_slice(&0i32.to_be_bytes());
        o.push(c::CMD_GET_VEHICLE_VARIABLE);
        o.push(4 + u8::from(extra) - u8::from(drop_last));
        o.extend_from_slice(&(objs.len() as i32).to_be_bytes());
        for ob in objs {
            encode_obj(o, ob, extra, drop_last);
        }
    });
    variable(&mut p);
    p
}

/// A status command of 7 bytes precedes the results.
const AT: usize = 7;

fn generic(p: &[u8]) -> (SubscriptionResults, Result<(), ProtoError>) {
    let mut res = SubscriptionResults::new();
    res.register(RESPONSE, "");
    let r = res.decode_step(&mut p.to_vec(), AT);
    (res, r)
}

fn fast(p: &[u8]) -> (SubscriptionResults, Result<(), ProtoError>) {
    let mut res = SubscriptionResults::new();
    res.register_table(RESPONSE, "", &columns());
    let r = res.decode_step(&mut p.to_vec(), AT);
    (res, r)
}

/// One row as the generic path gives it: the first error in column order, else the values.
type Row = Result<(Pos2D, f64, Vec<u8>, i32), VarError>;

fn generic_rows(res: &SubscriptionResults) -> Option<Vec<(Vec<u8>, Row)>> {
    let sub = res.find(RESPONSE, "")?;
    Some(
        sub.objects()
            .map(|o| {
                let row = (|| {
                    Ok((
                        o.get(vehicle::POSITION)?,
                        o.get(vehicle::SPEED)?,
                        o.get(vehicle::ROAD_ID)?.as_bytes().to_vec(),
                        o.get(vehicle::ROUTE_INDEX)?,
                    ))
                })();
                (o.id().as_bytes().to_vec(), row)
            })
            .collect(),
    )
}

fn fast_rows(t: &TableView<'_>) -> Vec<(Vec<u8>, Row)> {
    let pos = t.positions(vehicle::POSITION).expect("position column");
    let speed = t.doubles(vehicle::SPEED).expect("speed column");
    let road = t.strings(vehicle::ROAD_ID).expect("road column");
    let index = t.ints(vehicle::ROUTE_INDEX).expect("index column");
    assert_eq!(
        [pos.len(), speed.len(), road.len(), index.len()],
        [t.len(); 4]
    );
    (0..t.len())
        .map(|k| {
            let row = match t.row_error(k) {
                Some(e) => Err(e.clone()),
                None => road
                    .str(k)
                    .map(|s| (pos[k], speed[k], s.as_bytes().to_vec(), index[k]))
                    .map_err(VarError::Proto),
            };
            (t.ids().bytes(k).to_vec(), row)
        })
        .collect()
}

/// The fast path must agree with the generic one on `p`.
fn check_same(p: &[u8]) -> Result<(), TestCaseError> {
    let (g, gr) = generic(p);
    let (f, fr) = fast(p);
    prop_assert_eq!(&gr, &fr, "framing result");
    let gsubs: Vec<_> = g
        .iter_all()
        .map(|s| (s.response(), s.error().cloned()))
        .collect();
    let fsubs: Vec<_> = f
        .iter_all()
        .map(|s| (s.response(), s.error().cloned()))
        .collect();
    prop_assert_eq!(gsubs.len(), fsubs.len());
    for ((gresp, ge), (fresp, fe)) in gsubs.iter().zip(&fsubs) {
        prop_assert_eq!(gresp, fresp);
        // UTF-8 is checked lazily on the fast path: the generic path's InvalidUtf8 may be a
        // success there (or a later framing error it did not reach).
        if ge.as_ref() != Some(&ProtoError::InvalidUtf8) {
            prop_assert_eq!(ge, fe);
        }
    }
    let table = f.table(RESPONSE, "");
    match (generic_rows(&g), table) {
        (Some(rows), Some(t)) => {
            let frows = fast_rows(&t);
            prop_assert_eq!(rows.len(), frows.len());
            for (grow, frow) in rows.iter().zip(&frows) {
                prop_assert_eq!(&grow.0, &frow.0, "id");
                match (&grow.1, &frow.1) {
                    (Ok(a), Ok(b)) => {
                        prop_assert_eq!(a.0.x.to_bits(), b.0.x.to_bits());
                        prop_assert_eq!(a.0.y.to_bits(), b.0.y.to_bits());
                        prop_assert_eq!(a.1.to_bits(), b.1.to_bits());
                        prop_assert_eq!((&a.2, a.3), (&b.2, b.3));
                    }
                    (a, b) => prop_assert_eq!(a, b),
                }
            }
        }
        (None, None) => {}
        (None, Some(_)) => {
            // Only where the generic path refused the result for a string that is not UTF-8.
            let utf8 = g
                .iter_all()
                .any(|s| s.error() == Some(&ProtoError::InvalidUtf8));
            prop_assert!(utf8, "the fast path decoded what the generic one refused");
        }
        (Some(_), None) => {
            prop_assert!(false, "the generic path decoded what the fast one refused")
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn fast_and_generic_paths_agree(
        objs in prop::collection::vec(obj(), 0..12),
        extra in prop::bool::weighted(0.1),
        drop_last in prop::bool::weighted(0.1),
    ) {
        let p = payload(&objs, extra, drop_last);
        check_same(&p)?;
        let (f, fr) = fast(&p);
        prop_assert!(fr.is_ok());
        let t = f.table(RESPONSE, "").expect("valid bytes decode");
        prop_assert_eq!(t.len(), objs.len());
        if !extra && !drop_last && objs.iter().all(|o| matches!(o.layout, Layout::Exact)) {
            prop_assert!(t.errors().is_empty());
        }
    }

    #[test]
    fn truncated_replies_agree(objs in prop::collection::vec(obj(), 1..8), cut in any::<prop::sample::Index>()) {
        let p = payload(&objs, false, false);
        let n = AT + cut.index(p.len() - AT);
        check_same(&p[..n])?;
    }

    #[test]
    fn mutated_replies_agree(
        objs in prop::collection::vec(obj(), 1..8),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
    ) {
        let mut p = payload(&objs, false, false);
        for (i, b) in &flips {
            let at = AT + i.index(p.len() - AT);
            p[at] = *b;
        }
        check_same(&p)?;
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let mut p = vec![0u8; AT];
        p.extend_from_slice(&bytes);
        let (f, _) = fast(&p);
        if let Some(t) = f.table(RESPONSE, "") {
            let _ = fast_rows(&t);
        }
    }
}

#[test]
fn a_table_is_only_this_steps() {
    let obj = Obj {
        id: "v0".into(),
        pos: (1.0, 2.0),
        speed: 3.0,
        road: "e1".into(),
        index: 0,
        layout: Layout::Exact,
    };
    let mut res = SubscriptionResults::new();
    res.register_table(RESPONSE, "", &columns());
    let p = payload(&[obj], false, false);
    // decode_step swaps the buffer in (handing back the previous one), so pass copies.
    res.decode_step(&mut p.clone(), AT).expect("decodes");
    assert_eq!(res.table(RESPONSE, "").map(|t| t.len()), Some(1));
    // A step without that result: no stale table from the step before.
    let mut empty = payload(&[], false, false);
    empty.truncate(AT);
    empty.extend_from_slice(&0i32.to_be_bytes());
    res.decode_step(&mut empty, AT).expect("decodes");
    assert!(res.table(RESPONSE, "").is_none());
    res.unregister(RESPONSE, "");
    res.decode_step(&mut p.clone(), AT).expect("decodes");
    assert!(res.table(RESPONSE, "").is_none());
}
