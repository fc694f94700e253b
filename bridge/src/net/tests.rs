//! Tests of the network model and parser on small text fixtures.

use super::*;
use std::path::Path;

const TOY: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<net version="1.20">
    <location netOffset="10.00,20.00" convBoundary="0.00,0.00,200.00,0.00" origBoundary="0,0,1,1" projParameter="!"/>
    <edge id=":J1_0" function="internal">
        <lane id=":J1_0_0" index="0" speed="10.00" length="5.00" shape="100.00,0.00 105.00,0.00"/>
    </edge>
    <edge id="a" from="J0" to="J1" priority="1" type="highway.primary">
        <lane id="a_0" index="0" speed="13.89" length="100.00" shape="0.00,0.00 100.00,0.00"/>
        <lane id="a_1" index="1" disallow="passenger" speed="20.00" length="100.00" shape="0.00,3.20 100.00,3.20">
            <param key="k" value="v"/>
        </lane>
    </edge>
    <edge id="b" from="J1" to="J2">
        <lane id="b_0" index="0" allow="bus" speed="13.89" length="200.00" shape="105.00,0.00 205.00,0.00"/>
    </edge>
    <junction id="J0" type="dead_end" x="0.00" y="0.00"/>
    <junction id="J1" type="priority" x="102.00" y="0.00">
        <request index="0" response="0" foes="0"/>
    </junction>
    <connection from="a" to="b" fromLane="0" toLane="0" via=":J1_0_0" dir="s" state="M"/>
    <connection from=":J1_0" to="b" fromLane="0" toLane="0" dir="s" state="M"/>
</net>
"#;

fn toy() -> Network {
    parse_net_bytes(TOY.as_bytes(), Path::new("toy.net.xml")).unwrap()
}

#[test]
fn parses_edges_lanes_junctions_connections() {
    let net = toy();
    assert_eq!(net.edges.len(), 3);
    let a = net.edge(net.edge_idx("a").unwrap());
    assert_eq!(a.function, EdgeFunction::Normal);
    assert_eq!(a.lanes.len(), 2);
    assert!(a.lanes[0].allows_passenger && !a.lanes[1].allows_passenger);
    assert_eq!(a.speed(), 20.0);
    assert_eq!(a.edge_type, "highway.primary");
    let b = net.edge(net.edge_idx("b").unwrap());
    assert!(!b.lanes[0].allows_passenger);
    assert_eq!(b.lanes[0].length, 200.0);
    assert_eq!(
        net.edge(net.edge_idx(":J1_0").unwrap()).function,
        EdgeFunction::Internal
    );
    assert_eq!(net.junctions.len(), 2);
    assert_eq!(net.junctions[1].pos, XY([102.0, 0.0]));
    // The internal-lane connection is skipped: it repeats the normal one.
    assert_eq!(net.connections.len(), 1);
    let (a, b) = (net.edge_idx("a").unwrap(), net.edge_idx("b").unwrap());
    assert_eq!(net.junction_crossing(a, b), (5.0, 0.5));
    assert_eq!(net.normal_edges().count(), 2);
}

#[test]
fn parses_location() {
    let net = toy();
    assert_eq!(net.location.net_offset, XY([10.0, 20.0]));
    assert_eq!(net.location.conv_boundary, [0.0, 0.0, 200.0, 0.0]);
    assert_eq!(net.location.proj_parameter, None);
    assert_eq!(net.centre(), XY([100.0, 0.0]));
}

#[test]
fn lane_positions_are_scaled_onto_the_shape() {
    // SUMO's lane length (200) differs from the shape's (100): positions scale.
    let net = toy();
    let b = &net.edge(net.edge_idx("b").unwrap()).lanes[0];
    assert_eq!(b.point_at(100.0), XY([155.0, 0.0]));
    assert_eq!(net.lane("a_1").unwrap().point_at(50.0), XY([50.0, 3.2]));
    assert!(net.lane("nope_0").is_none());
}

fn syntax_err(xml: &str) -> (usize, String) {
    match parse_net_bytes(xml.as_bytes(), Path::new("bad.net.xml")) {
        Err(NetError::Syntax {
            line,
            message,
            path,
        }) => {
            assert_eq!(path, Path::new("bad.net.xml"));
            (line, message)
        }
        other => panic!("expected a syntax error, got {other:?}"),
    }
}

#[test]
fn truncated_file_names_the_last_line() {
    let cut = &TOY[..TOY.find("<junction id=\"J1\"").unwrap()];
    let (line, message) = syntax_err(cut);
    assert_eq!(line, cut.lines().count());
    assert!(message.contains("truncated"), "{message}");
}

#[test]
fn malformed_element_names_its_line() {
    let bad = TOY.replace(r#"length="200.00""#, r#"length="two hundred""#);
    let (line, message) = syntax_err(&bad);
    assert_eq!(line, 14);
    assert!(message.contains("length"), "{message}");
}

#[test]
fn mismatched_tags_are_an_error_with_a_line() {
    let bad = TOY.replace("</edge>\n    <edge id=\"b\"", "</lane>\n    <edge id=\"b\"");
    let (line, message) = syntax_err(&bad);
    assert!(line >= 12, "line {line}: {message}");
}

#[test]
fn missing_shape_and_unknown_connection_edges_are_errors() {
    let (_, m) = syntax_err(&TOY.replace(r#" shape="0.00,0.00 100.00,0.00""#, ""));
    assert!(m.contains("without shape"), "{m}");
    let (line, m) = syntax_err(&TOY.replace(r#"from="a" to="b""#, r#"from="a" to="zz""#));
    assert!(m.contains("zz") && line == 20, "line {line}: {m}");
}

#[test]
fn gzip_files_are_read_transparently() {
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("toy.net.xml.gz");
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(TOY.as_bytes()).unwrap();
    std::fs::write(&path, gz.finish().unwrap()).unwrap();
    assert_eq!(read_net(&path).unwrap().edges.len(), 3);
    let missing = read_net(&dir.path().join("none.net.xml")).unwrap_err();
    assert!(matches!(missing, NetError::Io { .. }));
}

#[test]
fn not_a_net_file_is_an_error() {
    let (_, m) = syntax_err("<routes><vehicle id=\"v\"/></routes>");
    assert!(m.contains("<net>"), "{m}");
}

proptest::proptest! {
    /// The compiled program (durations and green bit sets) waits exactly as the program.
    #[test]
    fn compiled_signals_wait_as_their_programs(
        phases in proptest::collection::vec((-5.0f64..60.0, "[GgyrOos]{0,6}"), 0..10),
        phase in 0usize..12,
        switch in -50.0f64..50.0,
        link in 0u32..8,
        arrive in -100.0f64..300.0,
    ) {
        let p = crate::net::SignalProgram { id: "J".into(), phases };
        let c = p.compiled().expect("at most 64 phases");
        proptest::prop_assert_eq!(
            c.wait(phase, switch, link, arrive).to_bits(),
            p.wait(phase, switch, link, arrive).to_bits()
        );
    }
}

#[test]
fn a_connection_with_link_index_minus_one_is_not_signalled() {
    // netconvert writes linkIndex="-1" for a link through a light's junction that the light
    // does not control (SUMO's own DRT scenario has them).
    let xml = TOY.replace(
        r#"via=":J1_0_0" dir="s""#,
        r#"via=":J1_0_0" tl="J1" linkIndex="-1" dir="s""#,
    );
    assert_ne!(xml, TOY);
    let net = parse_net_bytes(xml.as_bytes(), Path::new("toy.net.xml")).unwrap();
    assert_eq!(net.connections[0].signal, None);
    let xml = TOY.replace(
        r#"via=":J1_0_0" dir="s""#,
        r#"via=":J1_0_0" tl="J1" linkIndex="3" dir="s""#,
    );
    let net = parse_net_bytes(xml.as_bytes(), Path::new("toy.net.xml")).unwrap();
    assert_eq!(net.connections[0].signal, Some(("J1".into(), 3)));
}
