//! The blocking client against fake servers: a replay of the transcripts captured from SUMO 1.28
//! (the client must send exactly the recorded requests), a server speaking another API version,
//! one that never answers, and one that dies mid-message.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::thread::JoinHandle;
use std::time::Duration;
use traci_client::proto::constants as c;
use traci_client::proto::{Domain, ProtoError, frame, writer};
use traci_client::vars::{simulation, vehicle};
use traci_client::{Client, ClientError, ClientOptions};

fn hex(s: &str) -> Vec<u8> {
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).expect("fixture hex"))
        .collect()
}

fn transcript() -> Vec<(String, Vec<u8>, Vec<u8>)> {
    include_str!("../fixtures/sumo-1.28.txt")
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let f: Vec<&str> = l.splitn(4, '|').collect();
            (f[0].to_owned(), hex(f[1]), hex(f[2]))
        })
        .collect()
}

fn read_message(s: &mut TcpStream) -> Option<Vec<u8>> {
    let mut head = [0u8; 4];
    s.read_exact(&mut head).ok()?;
    let mut body = vec![0u8; (u32::from_be_bytes(head) as usize).saturating_sub(4)];
    s.read_exact(&mut body).ok()?;
    Some([head.to_vec(), body].concat())
}

/// A server that runs `serve` on the first connection.
fn fake(serve: impl FnOnce(TcpStream) + Send + 'static) -> (SocketAddr, JoinHandle<()>) {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = l.local_addr().expect("addr");
    let h = std::thread::spawn(move || {
        if let Ok((s, _)) = l.accept() {
            serve(s);
        }
    });
    (addr, h)
}

/// Replays the captured transcript for the labels in `labels`, checking each request.
fn replay(labels: &'static [&'static str]) -> (SocketAddr, JoinHandle<()>) {
    fake(move |mut s| {
        let t = transcript();
        for want in labels {
            let (_, req, rep) = t
                .iter()
                .find(|(l, _, _)| l == want)
                .expect("label in fixture");
            let got = read_message(&mut s).expect("request");
            assert_eq!(&got, req, "request for {want} differs from python traci's");
            s.write_all(rep).expect("reply");
        }
    })
}

fn opts() -> ClientOptions {
    ClientOptions {
        timeout: Duration::from_secs(5),
        ..ClientOptions::default()
    }
}

#[test]
fn replayed_session_gives_pythons_results() {
    let (addr, server) = replay(&[
        "getVersion",
        "setOrder",
        "step0",
        "step_to_3",
        "getTime",
        "vehicle.getIDList",
        "vehicle.getRoute",
        "vehicle.getSpeed.unknown",
        "vehicle.subscribe",
        "simulation.subscribeContext",
        "step_with_subscriptions",
        "close",
    ]);
    let mut cl = Client::connect(addr, &opts()).expect("connect");
    assert_eq!(cl.server(), "SUMO 1.28.0");
    cl.set_order(1).expect("order");
    cl.simulation_step(0.0).expect("step");
    cl.simulation_step(3.0).expect("step to 3");
    assert_eq!(cl.get(simulation::TIME, "").expect("time"), 3.0);
    assert_eq!(cl.get(vehicle::ID_LIST, "").expect("ids"), vec!["v0", "v1"]);
    assert_eq!(
        cl.get(vehicle::ROUTE, "v0").expect("route"),
        vec!["A0A1", "A1B1", "B1B2"]
    );
    match cl.get(vehicle::SPEED, "nonexistent") {
        Err(ClientError::Sumo { cmd, message }) => {
            assert_eq!(cmd, c::CMD_GET_VEHICLE_VARIABLE);
            assert_eq!(message, "Vehicle 'nonexistent' is not known.");
        }
        other => panic!("expected a sumo error, got {other:?}"),
    }
    let vkey = cl
        .subscribe(Domain::VEHICLE, "v0", &[c::VAR_POSITION, c::VAR_SPEED])
        .expect("sub");
    let ckey = cl
        .subscribe_context(
            Domain::SIMULATION,
            "",
            Domain::VEHICLE,
            1e9,
            &[c::VAR_SPEED, c::VAR_EDGES, c::VAR_ROUTE_INDEX],
        )
        .expect("ctx");
    let res = cl.simulation_step(0.0).expect("step");
    let v0 = vkey.find(res).and_then(|s| s.object()).expect("v0");
    assert!((v0.get(vehicle::SPEED).expect("speed") - 13.797880419252085).abs() < 1e-12);
    let ctx = ckey.find(res).expect("context");
    let ids: Vec<&str> = ctx.objects().map(|o| o.id()).collect();
    assert_eq!(ids, ["v0", "v1", "v2"]);
    cl.close().expect("close");
    server.join().expect("server thread");
}

/// A step sent with `send_step` and read with `recv_step` is the same exchange as
/// `simulation_step` (the recorded request, the same results), and a batch sent and read apart
/// the same as `execute`; other calls are refused while a reply is unread, and the time SUMO was
/// busy covers what the caller did meanwhile.
#[test]
fn a_pipelined_step_is_the_same_exchange_and_keeps_the_order() {
    let (addr, server) = replay(&[
        "getVersion",
        "setOrder",
        "step0",
        "step_to_3",
        "getTime",
        "close",
    ]);
    let mut cl = Client::connect(addr, &opts()).expect("connect");
    cl.set_order(1).expect("order");
    assert!(matches!(cl.recv_step(), Err(ClientError::StepOrder(_))));
    cl.send_step(0.0).expect("send step");
    assert!(matches!(cl.send_step(0.0), Err(ClientError::StepOrder(_))));
    assert!(matches!(
        cl.get(simulation::TIME, ""),
        Err(ClientError::StepOrder(_))
    ));
    let (busy, io) = (cl.sumo_busy(), cl.io_wait());
    std::thread::sleep(Duration::from_millis(20));
    assert!(cl.reply_arrived(), "the fake server answers at once");
    cl.recv_step().expect("step reply");
    assert!(!cl.reply_arrived(), "nothing sent ahead");
    assert!(cl.sumo_busy() - busy >= Duration::from_millis(20));
    assert!(cl.io_wait() - io < cl.sumo_busy() - busy);
    cl.send_step(3.0).expect("send step to 3");
    cl.recv_step().expect("step to 3");
    // A batch of one GET is the same message as the GET; sent and read apart, the same answer.
    let mut b = traci_client::Batch::new();
    let time = b.get(simulation::TIME, "");
    cl.send_batch(&mut b).expect("send batch");
    assert!(matches!(cl.send_step(0.0), Err(ClientError::StepOrder(_))));
    assert_eq!(
        cl.recv_batch(&b)
            .expect("batch reply")
            .get(time)
            .expect("time"),
        3.0
    );
    assert!(matches!(cl.recv_batch(&b), Err(ClientError::StepOrder(_))));
    cl.close().expect("close");
    server.join().expect("server thread");
}

/// A framed message sent with `send_message` and its payload read with `recv_reply` is the
/// same exchange as the typed calls (a caller with its own codec uses the client as a socket).
#[test]
fn a_raw_message_is_the_same_exchange_as_the_typed_call() {
    let (addr, server) = replay(&["getVersion", "setOrder", "step0", "getTime", "close"]);
    let mut cl = Client::connect(addr, &opts()).expect("connect");
    cl.set_order(1).expect("order");
    let mut reply = Vec::new();
    assert!(matches!(
        cl.recv_reply(&mut reply),
        Err(ClientError::StepOrder(_))
    ));
    let mut step = Vec::new();
    traci_client::proto::frame::begin_message(&mut step);
    traci_client::proto::request::simulation_step(&mut step, 0.0);
    traci_client::proto::frame::finish_message(&mut step);
    cl.send_message(&step).expect("send step");
    assert!(matches!(
        cl.send_message(&step),
        Err(ClientError::StepOrder(_))
    ));
    assert!(matches!(cl.send_step(0.0), Err(ClientError::StepOrder(_))));
    cl.recv_reply(&mut reply).expect("step reply");
    let mut r = traci_client::proto::Reader::new(&reply);
    let status =
        traci_client::proto::response::read_status(&mut r, c::CMD_SIMSTEP).expect("status");
    assert!(status.is_ok());
    let mut b = traci_client::Batch::new();
    let time = b.get(simulation::TIME, "");
    cl.send_message(b.message()).expect("send batch");
    cl.recv_reply(&mut reply).expect("batch reply");
    let mut entries = Vec::new();
    let answer = b.decode(&reply, &mut entries).expect("decodes");
    // The recorded getTime answer (taken after a step to 3 s).
    assert_eq!(answer.get(time).expect("time"), 3.0);
    cl.close().expect("close");
    server.join().expect("server thread");
}

#[test]
fn another_api_version_is_refused_naming_both() {
    let (addr, server) = fake(|mut s| {
        read_message(&mut s).expect("getVersion");
        // Status OK, then the version command: API 21, "SUMO 1.2.0".
        let mut rep = Vec::new();
        frame::begin_message(&mut rep);
        frame::write_command(&mut rep, c::CMD_GETVERSION, |o| {
            o.push(c::RTYPE_OK);
            writer::put_string(o, "");
        });
        frame::write_command(&mut rep, c::CMD_GETVERSION, |o| {
            writer::put_i32(o, 21);
            writer::put_string(o, "SUMO 1.2.0");
        });
        frame::finish_message(&mut rep);
        s.write_all(&rep).expect("reply");
    });
    match Client::connect(addr, &opts()) {
        Err(e @ ClientError::VersionMismatch { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("22") && text.contains("21") && text.contains("SUMO 1.2.0"),
                "{text}"
            );
        }
        other => panic!("expected a version mismatch, got {other:?}"),
    }
    server.join().expect("server thread");
}

#[test]
fn after_a_timeout_the_client_refuses_further_use() {
    let (addr, server) = fake(|mut s| {
        let t = transcript();
        read_message(&mut s).expect("getVersion");
        s.write_all(&t[0].2).expect("version reply");
        read_message(&mut s);
        std::thread::sleep(Duration::from_millis(600));
    });
    let o = ClientOptions {
        timeout: Duration::from_millis(200),
        ..ClientOptions::default()
    };
    let mut cl = Client::connect(addr, &o).expect("connect");
    assert!(matches!(
        cl.simulation_step(0.0),
        Err(ClientError::Timeout(_))
    ));
    // A late reply could now arrive mid-stream; reading on would desynchronise.
    assert!(matches!(
        cl.get(simulation::TIME, ""),
        Err(ClientError::Broken)
    ));
    server.join().expect("server thread");
}

#[test]
fn a_silent_server_times_out() {
    let (addr, server) = fake(|mut s| {
        read_message(&mut s);
        std::thread::sleep(Duration::from_millis(600));
    });
    let o = ClientOptions {
        timeout: Duration::from_millis(200),
        ..ClientOptions::default()
    };
    let stream = TcpStream::connect(addr).expect("connect");
    match Client::from_stream(stream, &o) {
        Err(ClientError::Timeout(d)) => assert_eq!(d, Duration::from_millis(200)),
        other => panic!("expected a timeout, got {other:?}"),
    }
    server.join().expect("server thread");
}

#[test]
fn a_server_dying_mid_message_is_reported_as_closed() {
    let (addr, server) = fake(|mut s| {
        read_message(&mut s);
        // Claims 200 MB, sends a few bytes, hangs up.
        let mut rep = (200u32 << 20).to_be_bytes().to_vec();
        rep.extend_from_slice(&[7, 0, 0, 0, 0, 0, 0]);
        let _ = s.write_all(&rep);
    });
    let stream = TcpStream::connect(addr).expect("connect");
    assert!(matches!(
        Client::from_stream(stream, &opts()),
        Err(ClientError::Closed)
    ));
    server.join().expect("server thread");
}

#[test]
fn an_oversized_reply_is_refused_before_reading_it() {
    let (addr, server) = fake(|mut s| {
        read_message(&mut s);
        let _ = s.write_all(&u32::MAX.to_be_bytes());
    });
    let o = ClientOptions {
        max_message: 1 << 20,
        ..opts()
    };
    let stream = TcpStream::connect(addr).expect("connect");
    match Client::from_stream(stream, &o) {
        Err(ClientError::Proto(ProtoError::MessageTooLarge { max, .. })) => {
            assert_eq!(max, 1 << 20)
        }
        other => panic!("expected a too-large error, got {other:?}"),
    }
    server.join().expect("server thread");
}
