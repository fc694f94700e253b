//! Round trips of the episode format, including hand-written DreamrHHP files.

use std::io::Cursor;

use super::*;
use crate::feed::VecFeed;
use crate::synthetic::{SyntheticConfig, SyntheticFeed};

fn read_all(bytes: &[u8]) -> (EpisodeHeader, Vec<Epoch>) {
    let mut r = EpisodeReader::new(Cursor::new(bytes.to_vec())).unwrap();
    let h = *r.header();
    let eps = std::iter::from_fn(|| r.next_epoch().unwrap()).collect();
    (h, eps)
}

/// A file as the Julia generator writes it: keys in hash order, waypoint ids unsorted and >= 10,
/// a finished car with a null route, whitespace everywhere, no extension keys.
const JULIA_STYLE: &str = r#"{
  "epochs": {
    "1": {"car-info": {"car-2": {"route": null, "pos": [0.1, -0.2]},
                       "car-1": {"pos": [0.5, 0.5], "route": {"11": [[0.6, 0.5], 40.5], "9": [[0.55, 0.5], 20.0], "10": [[0.58, 0.5], 30.25]}}},
          "time": 5.0},
    "0": {"time": 0.0,
          "car-info": {"car-1": {"pos": [0.5, 0.5], "route": {"10": [[0.58, 0.5], 30.0], "9": [[0.55, 0.5], 20.0], "11": [[0.6, 0.5], 40.0]}},
                       "car-2": {"pos": [0.1, -0.2], "route": {"1": [[0.1, -0.19], 4.0]}}}}
  },
  "goal_pos": [-0.8, 0.6],
  "num_epochs": 1,
  "start_pos": [0.0, 0.0],
  "note": {"ignored": ["x", "}"]}
}"#;

#[test]
fn reads_a_hand_written_dreamrhhp_file() {
    let (h, eps) = read_all(JULIA_STYLE.as_bytes());
    assert_eq!(h.num_epochs, 1);
    assert_eq!(h.start, [0.0, 0.0]);
    assert_eq!(h.goal, [-4000.0, 3000.0]);
    assert_eq!(h.epoch_duration, DEFAULT_EPOCH_DURATION);
    assert_eq!(eps.len(), 2);
    assert_eq!(eps[0].index, 0);
    assert_eq!(eps[1].time, 5.0);
    let c1 = eps[0].car("car-1").unwrap();
    let ids: Vec<u32> = c1.waypoints().iter().map(|w| w.id).collect();
    assert_eq!(ids, [9, 10, 11], "waypoint ids sorted as numbers");
    assert_eq!(c1.waypoints()[0].pos, [2750.0, 2500.0]);
    assert_eq!(c1.waypoints()[1].eta, 30.0);
    // Cars keep the order in which the reader first saw them, across epochs.
    let order: Vec<&str> = eps[1].cars.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(order, ["car-1", "car-2"]);
    assert!(eps[1].car("car-2").unwrap().is_finished());
    assert_eq!(eps[1].car("car-1").unwrap().waypoints()[2].eta, 40.5);
}

#[test]
fn writes_what_it_reads() {
    let (h, eps) = read_all(JULIA_STYLE.as_bytes());
    let mut w = EpisodeWriter::new(Vec::new(), &h).unwrap();
    for e in &eps {
        w.write_epoch(e).unwrap();
    }
    let bytes = w.finish().unwrap();
    let text = String::from_utf8(bytes.clone()).unwrap();
    assert!(text.contains("\"route\":null"));
    assert!(
        text.contains("\"9\":[[0.55,0.5],20.0]"),
        "units and numeric ids: {text}"
    );
    let (h2, eps2) = read_all(&bytes);
    assert_eq!(h, h2);
    assert_eq!(eps, eps2);
    // A second trip is byte-identical.
    let mut w = EpisodeWriter::new(Vec::new(), &h2).unwrap();
    for e in &eps2 {
        w.write_epoch(e).unwrap();
    }
    assert_eq!(w.finish().unwrap(), bytes);
}

#[test]
fn synthetic_episode_round_trips_with_tracks() {
    let cfg = SyntheticConfig {
        min_cars: 30,
        max_cars: 30,
        episode_duration: 200.0,
        ..Default::default()
    };
    let mut feed = SyntheticFeed::new(&cfg, 4);
    let h = *feed.header();
    let mut eps: Vec<Epoch> = std::iter::from_fn(|| feed.next_epoch().unwrap()).collect();
    eps[3].cars[0].track = vec![
        TrackPoint {
            time: 11.0,
            pos: [10.0, -20.0],
        },
        TrackPoint {
            time: 15.0,
            pos: [12.5, -20.0],
        },
    ];
    let bytes = write_feed(Vec::new(), &h, &mut VecFeed::new(eps.clone(), 5.0)).unwrap();
    let (h2, eps2) = read_all(&bytes);
    assert_eq!(h2, h);
    assert_eq!(eps2.len(), eps.len());
    for (a, b) in eps.iter().zip(&eps2) {
        assert_eq!(a.cars.len(), b.cars.len());
        for (ca, cb) in a.cars.iter().zip(&b.cars) {
            assert_eq!(ca.id, cb.id);
            assert!(approx::relative_eq!(
                ca.pos[0],
                cb.pos[0],
                max_relative = 1e-12
            ));
            assert_eq!(
                ca.route.as_ref().map(Vec::len),
                cb.route.as_ref().map(Vec::len)
            );
            assert_eq!(ca.track.len(), cb.track.len());
            for (wa, wb) in ca.waypoints().iter().zip(cb.waypoints()) {
                assert_eq!((wa.id, wa.eta), (wb.id, wb.eta));
                assert!(approx::relative_eq!(
                    wa.pos[1],
                    wb.pos[1],
                    max_relative = 1e-12
                ));
            }
        }
    }
}

#[test]
fn malformed_files_are_errors_not_panics() {
    let bad: [&str; 6] = [
        "",
        "{\"num_epochs\": 1}",
        "{\"num_epochs\":1,\"start_pos\":[0,0],\"goal_pos\":[1,1],\"epochs\":{\"2\":{}}}",
        "{\"num_epochs\":1,\"start_pos\":[0,0],\"goal_pos\":[1,1],\"epochs\":{\"x\":{}}}",
        "{\"num_epochs\":1,\"start_pos\":[0,0],\"goal_pos\":[1,1],\"epochs\":{\"0\":{\"time\":0",
        "[1,2]",
    ];
    for text in bad {
        assert!(
            EpisodeReader::new(Cursor::new(text.as_bytes().to_vec())).is_err(),
            "{text:?}"
        );
    }
    let bad_epoch = "{\"num_epochs\":0,\"start_pos\":[0,0],\"goal_pos\":[1,1],\
        \"epochs\":{\"0\":{\"time\":0,\"car-info\":{\"c\":{\"pos\":[0,0],\"route\":{\"a\":[[0,0],1]}}}}}}";
    let mut r = EpisodeReader::new(Cursor::new(bad_epoch.as_bytes().to_vec())).unwrap();
    assert!(r.next_epoch().is_err());
}

#[test]
fn epochs_numbered_from_one_load_and_other_numberings_say_what_to_fix() {
    // The Julia-style file with its epochs renumbered 1 and 2, as a 1-based loop writes them.
    let one_based = JULIA_STYLE
        .replace("\"1\": {\"car-info\"", "\"2\": {\"car-info\"")
        .replace("\"0\": {\"time\"", "\"1\": {\"time\"");
    assert_ne!(one_based, JULIA_STYLE);
    let (h, eps) = read_all(one_based.as_bytes());
    let (h0, eps0) = read_all(JULIA_STYLE.as_bytes());
    assert_eq!((h, eps), (h0, eps0), "the same episode either way");

    let file = |keys: &[u32]| {
        let epochs: Vec<String> = keys
            .iter()
            .map(|k| format!("\"{k}\": {{\"time\": {k}, \"car-info\": {{}}}}"))
            .collect();
        format!(
            "{{\"num_epochs\": 3, \"start_pos\": [0, 0], \"goal_pos\": [1, 1], \"epochs\": {{{}}}}}",
            epochs.join(", ")
        )
    };
    let error = |keys: &[u32]| {
        EpisodeReader::new(Cursor::new(file(keys).into_bytes()))
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    assert_eq!(read_all(file(&[0, 1, 2, 3]).as_bytes()).1.len(), 4);
    assert_eq!(read_all(file(&[3, 1, 2, 4]).as_bytes()).1[0].time, 1.0);
    let e = error(&[2, 3, 4]);
    assert!(
        e.contains("numbered from 2") && e.contains("renumber"),
        "{e}"
    );
    let e = error(&[0, 1, 3]);
    assert!(e.contains("epoch 2 is missing (found 3 after 1)"), "{e}");
    assert!(e.contains("renumber them or restore the epoch"), "{e}");
    let e = error(&[1, 2, 4]);
    assert!(e.contains("epoch 3 is missing"), "{e}");
}

proptest::proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..200)) {
        if let Ok(mut r) = EpisodeReader::new(Cursor::new(bytes)) {
            while let Ok(Some(_)) = r.next_epoch() {}
        }
    }
}

#[test]
fn same_seed_same_file_bytes() {
    let cfg = SyntheticConfig {
        min_cars: 40,
        max_cars: 60,
        ..Default::default()
    };
    let write = |seed| {
        let mut feed = SyntheticFeed::new(&cfg, seed);
        let h = *feed.header();
        write_feed(Vec::new(), &h, &mut feed).unwrap()
    };
    let (a, b, c) = (write(9), write(9), write(10));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(read_all(&a).1.len(), 361, "360 epochs after epoch 0");
}

/// Every epoch of the file at `path`, through [`EpisodeReader::open`].
fn open_all(path: &std::path::Path) -> (EpisodeHeader, Vec<Epoch>) {
    let mut r = EpisodeReader::open(path).unwrap();
    let h = *r.header();
    let eps = std::iter::from_fn(|| r.next_epoch().unwrap()).collect();
    (h, eps)
}

/// A gzip-compressed episode (whatever its name) reads as the same epochs as the plain file; a
/// truncated one is an error naming the file, not a panic or a shorter episode.
#[test]
fn gzip_episodes_read_like_plain_ones() {
    let cfg = SyntheticConfig {
        min_cars: 30,
        max_cars: 30,
        episode_duration: 200.0,
        ..Default::default()
    };
    let mut feed = SyntheticFeed::new(&cfg, 9);
    let h = *feed.header();
    let bytes = write_feed(Vec::new(), &h, &mut feed).unwrap();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(&bytes).unwrap();
    let packed = gz.finish().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (plain, zipped, cut) = (
        dir.path().join("e.json"),
        dir.path().join("e.data"),
        dir.path().join("cut.json.gz"),
    );
    std::fs::write(&plain, &bytes).unwrap();
    std::fs::write(&zipped, &packed).unwrap();
    std::fs::write(&cut, &packed[..packed.len() / 2]).unwrap();
    let (want, got) = (open_all(&plain), open_all(&zipped));
    assert_eq!(want.0, got.0);
    assert!(want.1.len() > 10);
    assert_eq!(want.1, got.1);
    let err = crate::policy::chain(&EpisodeReader::open(&cut).unwrap_err());
    assert!(err.contains("cut.json.gz") && err.contains("gzip"), "{err}");
}

fn episode_with(start: &str, route: &str) -> String {
    format!(
        "{{\"num_epochs\":1,\"start_pos\":{start},\"goal_pos\":[0.5,0.5],\"epochs\":{{\
         \"0\":{{\"time\":0,\"car-info\":{{\"c-1\":{{\"pos\":[0,0],\"route\":{route}}}}}}}}}}}"
    )
}

#[test]
fn absurd_positions_and_decreasing_etas_are_refused_naming_file_epoch_and_car() {
    let good = episode_with(
        "[0,0]",
        "{\"1\":[[0.1,0],10.0],\"2\":[[0.2,0],10.0],\"3\":[[0.3,0],12.5]}",
    );
    let (_, eps) = read_all(good.as_bytes());
    assert_eq!(
        eps[0].cars[0].waypoints().len(),
        3,
        "equal ETAs are allowed"
    );
    // The start far outside any network: refused with the header.
    let far = episode_with("[1e300,0]", "null");
    let e = EpisodeReader::new(Cursor::new(far.into_bytes())).unwrap_err();
    assert!(
        e.to_string()
            .contains("start_pos [1e300, 0] is not a position"),
        "{e}"
    );
    // ETAs that decrease along the route (in waypoint id order, 10 after 9).
    let back = episode_with("[0,0]", "{\"9\":[[0.1,0],30.0],\"10\":[[0.2,0],20.0]}");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("back.json");
    std::fs::write(&path, back).unwrap();
    let mut r = EpisodeReader::open(&path).unwrap();
    let e = crate::policy::chain(&r.validate().unwrap_err());
    assert!(e.contains("back.json"), "{e}");
    assert!(e.contains("epoch 0, car c-1: ETAs decrease"), "{e}");
    assert!(
        e.contains("waypoint 10 at 20 s comes after waypoint 9 at 30 s"),
        "{e}"
    );
    // A waypoint and a track point off the map, a non-finite-looking epoch length.
    let off = episode_with("[0,0]", "{\"1\":[[500,0],10.0]}");
    let mut r = EpisodeReader::new(Cursor::new(off.into_bytes())).unwrap();
    let e = r.next_epoch().unwrap_err().to_string();
    assert!(e.contains("waypoint 1 [500, 0] is not a position"), "{e}");
    let dt = "{\"num_epochs\":0,\"start_pos\":[0,0],\"goal_pos\":[1,1],\"epoch_duration\":0,\"epochs\":{}}";
    let e = EpisodeReader::new(Cursor::new(dt.as_bytes().to_vec())).unwrap_err();
    assert!(e.to_string().contains("epoch_duration 0"), "{e}");
}
