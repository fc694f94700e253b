//! Unit tests of recipe parsing and validation.

use super::*;

const MINIMAL: &str = r#"
name = "toy"
description = "a toy"
seed = 1
[source]
kind = "osm"
file = "toy.osm.xml"
bbox = [8.0, 50.0, 8.1, 50.1]
options = ["--geometry.remove"]
[demand]
begin = 0
end = 100
period = [2.0]
vehicle_class = "passenger"
[simulation]
begin = 0
end = 100
step_length = 1
"#;

fn problem(text: &str) -> String {
    match Recipe::parse(text, "toy.toml") {
        Err(NetworkError::Recipe { file, problem }) => {
            assert_eq!(file, "toy.toml");
            problem
        }
        other => panic!("expected a recipe error, got {other:?}"),
    }
}

#[test]
fn every_builtin_parses_and_is_named_like_its_file() {
    assert_eq!(list()[0], DEFAULT_NETWORK);
    assert_eq!(list(), vec!["grid", "sf-north", "sf-fidi", "sf-city"]);
    for name in list() {
        let r = Recipe::builtin(name).unwrap();
        assert_eq!(r.name, name);
        assert!(r.demand.period.iter().all(|p| *p > 0.0));
    }
}

#[test]
fn osm_recipes_carry_bbox_and_odbl_attribution() {
    for name in ["sf-north", "sf-fidi", "sf-city"] {
        let r = Recipe::builtin(name).unwrap();
        assert!(r.bbox().is_some(), "{name} has no bbox");
        assert_eq!(r.attribution.as_deref(), Some(crate::OSM_ATTRIBUTION));
    }
    assert_eq!(Recipe::builtin("grid").unwrap().bbox(), None);
}

#[test]
fn sf_north_uses_exactly_the_data_readme_options() {
    let r = Recipe::builtin("sf-north").unwrap();
    let Source::SumoNet { options, file, .. } = &r.source else {
        panic!("sf-north should rebuild a SUMO net");
    };
    assert_eq!(file, Path::new("sf_northeast_ncst_parking_2019.net.xml.gz"));
    let expected = "--no-internal-links false --geometry.remove --roundabouts.guess --ramps.guess \
        --junctions.join --tls.guess-signals --keep-edges.by-vclass passenger --remove-edges.isolated";
    assert_eq!(options.join(" "), expected);
}

#[test]
fn minimal_recipe_parses_with_defaults() {
    let r = Recipe::parse(MINIMAL, "toy.toml").unwrap();
    assert_eq!(
        r.bbox().map(|b| b.to_osm_get()).as_deref(),
        Some("8,50,8.1,50.1")
    );
    assert_eq!(r.download, None);
    assert_eq!(r.download_options(), ["--geometry.remove".to_string()]);
    assert!(r.demand.random_trips_options.is_empty());
}

#[test]
fn canonical_form_ignores_comments_and_layout() {
    let a = Recipe::parse(MINIMAL, "a").unwrap();
    let commented = MINIMAL.replace("seed = 1", "# a comment\nseed    =   1");
    let b = Recipe::parse(&commented, "b").unwrap();
    assert_eq!(a.canonical(), b.canonical());
    let c = Recipe::parse(&MINIMAL.replace("seed = 1", "seed = 2"), "c").unwrap();
    assert_ne!(a.canonical(), c.canonical());
}

#[test]
fn unknown_name_lists_the_known_ones() {
    let e = Recipe::builtin("atlantis").unwrap_err().to_string();
    assert!(
        e.contains("atlantis") && e.contains("grid, sf-north, sf-fidi, sf-city"),
        "{e}"
    );
}

#[test]
fn syntax_errors_are_one_line_with_position() {
    let p = problem("name = \"toy\"\nseed = ");
    assert!(!p.contains('\n'), "{p}");
    assert!(p.contains("line 2"), "{p}");
}

#[test]
fn typos_and_missing_fields_are_named() {
    let p = problem(&MINIMAL.replace("period", "perod"));
    assert!(p.contains("perod"), "{p}");
    let p = problem(&MINIMAL.replace("seed = 1\n", ""));
    assert!(p.contains("seed"), "{p}");
    let p = problem(&MINIMAL.replace("kind = \"osm\"", "kind = \"shapefile\""));
    assert!(p.contains("shapefile"), "{p}");
    let p = problem(&MINIMAL.replace("seed = 1", "seed = \"one\""));
    assert!(p.contains("seed") || p.contains("line 4"), "{p}");
}

#[test]
fn nonsense_values_are_rejected() {
    let cases = [
        (
            "bbox = [8.0, 50.0, 8.1, 50.1]",
            "bbox = [8.1, 50.0, 8.0, 50.1]",
            "bbox",
        ),
        (
            "bbox = [8.0, 50.0, 8.1, 50.1]",
            "bbox = [8.0, 95.0, 8.1, 96.0]",
            "bbox",
        ),
        ("period = [2.0]", "period = []", "period"),
        ("period = [2.0]", "period = [2.0, -1.0]", "period"),
        ("end = 100\nperiod", "end = 0\nperiod", "demand.end"),
        ("step_length = 1", "step_length = 0", "step_length"),
        ("name = \"toy\"", "name = \"Toy Net\"", "name"),
        ("seed = 1", "seed = 4000000000", "seed"),
    ];
    for (from, to, needle) in cases {
        let text = MINIMAL.replace(from, to);
        assert_ne!(text, MINIMAL, "case {to} did not apply");
        let p = problem(&text);
        assert!(p.contains(needle), "{to}: {p}");
    }
}

#[test]
fn options_the_builder_sets_are_rejected() {
    for opt in ["-o", "--output-file=x.xml", "--seed", "--osm-files"] {
        let text = MINIMAL.replace("\"--geometry.remove\"", &format!("{opt:?}"));
        let p = problem(&text);
        assert!(
            p.contains("source.options") && p.contains("set by the builder"),
            "{p}"
        );
    }
}

#[test]
fn download_needs_a_bbox_source() {
    let text = r#"
name = "g"
description = "g"
seed = 1
[source]
kind = "netgenerate"
options = ["--grid"]
[download]
options = []
[demand]
begin = 0
end = 10
period = [1]
vehicle_class = "passenger"
[simulation]
begin = 0
end = 10
step_length = 1
"#;
    assert!(problem(text).contains("[download]"));
}

#[test]
fn unreadable_file_is_a_recipe_error_naming_it() {
    let e = Recipe::from_path(Path::new("/nonexistent/r.toml")).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("/nonexistent/r.toml") && msg.contains("cannot read"),
        "{msg}"
    );
}

#[test]
fn load_takes_names_and_paths() {
    assert_eq!(Recipe::load("grid").unwrap().name, "grid");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("toy.toml");
    std::fs::write(&path, MINIMAL).unwrap();
    assert_eq!(Recipe::load(&path.to_string_lossy()).unwrap().name, "toy");
    let e = Recipe::load("missing.toml").unwrap_err();
    assert!(matches!(e, NetworkError::Recipe { .. }), "{e}");
    let e = Recipe::load("sf-south").unwrap_err();
    assert!(matches!(e, NetworkError::UnknownNetwork { .. }), "{e}");
}

#[test]
fn simulation_options_are_name_value_pairs_and_a_bare_option_is_a_switch() {
    let text = MINIMAL.replace(
        "step_length = 1\n",
        "step_length = 1\noptions = [\"--time-to-teleport\", \"180\", \"--ignore-junction-blocker=15\", \"--no-internal-links\", \"--device.rerouting.probability\", \"1\"]\n",
    );
    let r = Recipe::parse(&text, "toy.toml").unwrap();
    assert_eq!(
        r.simulation.option_pairs().unwrap(),
        vec![
            ("time-to-teleport".to_string(), "180".to_string()),
            ("ignore-junction-blocker".to_string(), "15".to_string()),
            ("no-internal-links".to_string(), "true".to_string()),
            ("device.rerouting.probability".to_string(), "1".to_string()),
        ]
    );
}

#[test]
fn simulation_options_the_sumocfg_sets_or_that_are_not_options_are_refused() {
    let with = |opts: &str| {
        MINIMAL.replace(
            "step_length = 1\n",
            &format!("step_length = 1\noptions = {opts}\n"),
        )
    };
    assert!(problem(&with("[\"--end\", \"50\"]")).contains("--end is set from the recipe"));
    assert!(problem(&with("[\"--seed\", \"3\"]")).contains("--seed is set from the recipe"));
    assert!(problem(&with("[\"-e\", \"50\"]")).contains("\"-e\" is not a SUMO option"));
    assert!(problem(&with("[\"180\"]")).contains("\"180\" is not a SUMO option"));
    assert!(problem(&with("[\"--a\", \"1\", \"--a\", \"2\"]")).contains("--a is given twice"));
    assert!(problem(&with("[\"--x\", \"a\\\"b\"]")).contains("a .sumocfg cannot hold"));
}

#[test]
fn a_recipe_without_simulation_options_has_the_same_canonical_text() {
    // The build key hashes the canonical text: recipes without options keep their key.
    let r = Recipe::parse(MINIMAL, "toy.toml").unwrap();
    assert!(r.simulation.options.is_empty());
    assert!(
        !r.canonical().contains("options = []\n[simulation]"),
        "{}",
        r.canonical()
    );
    let sim = r.canonical();
    let sim = &sim[sim.find("[simulation]").unwrap()..];
    assert!(!sim.contains("options"), "{sim}");
}
