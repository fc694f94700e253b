use super::*;

const GAME_STYLE: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<sumoConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
    <input>
        <net-file value="grid6/grid6.net.xml"/>
        <route-files value="grid6/a.rou.xml, grid6/b.rou.xml"/>
        <additional-files value="grid6/grid6.tll.xml,input_additional.add.xml"/>
    </input>
    <time>
        <begin value="7:00:00"/>
        <end value="25920"/>
        <step-length value=".25"/>
    </time>
    <random_number><seed value="42"/></random_number>
    <gui_only>
        <gui-settings-file value="grid6/settings.xml"/>
    </gui_only>
</sumoConfiguration>
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_configuration_gives_its_files_resolved_times_and_options() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "g.sumocfg", GAME_STYLE);
    let c = SumoConfig::read(&file, &[]).unwrap();
    assert_eq!(c.net_file, dir.path().join("grid6/grid6.net.xml"));
    assert_eq!(
        c.route_files,
        [
            dir.path().join("grid6/a.rou.xml"),
            dir.path().join("grid6/b.rou.xml")
        ]
    );
    assert_eq!(c.additional_files.len(), 2);
    assert_eq!(
        (c.begin, c.end, c.step_length),
        (25200.0, Some(25920.0), 0.25)
    );
    assert_eq!(c.option("seed"), Some("42"));
    assert_eq!(
        c.gui_only,
        [("gui-settings-file".into(), "grid6/settings.xml".into())]
    );
    assert_eq!(c.option("gui-settings-file"), None);
}

#[test]
fn command_line_options_apply_over_the_file_and_synonyms_count() {
    let dir = tempfile::tempdir().unwrap();
    let text = r#"<configuration><input><n value="x.net.xml"/></input><time><b value="10"/></time></configuration>"#;
    let file = write(dir.path(), "s.sumocfg", text);
    let extra: Vec<String> = ["--step-length", "0.5", "--end=100", "--no-warnings"]
        .map(String::from)
        .into();
    let c = SumoConfig::read(&file, &extra).unwrap();
    assert_eq!(c.net_file, dir.path().join("x.net.xml"));
    assert_eq!((c.begin, c.end, c.step_length), (10.0, Some(100.0), 0.5));
    assert_eq!(c.option("no-warnings"), Some("true"));
    assert_eq!(c.option("b"), Some("10"));
}

#[test]
fn bad_configurations_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "<configuration><time><begin value=\"0\"/></time></configuration>",
            "no net-file",
        ),
        ("<routes/>", "not <configuration>"),
        ("", "no <configuration>"),
        (
            "<configuration><input><net-file value=\"n\"/></input><time><step-length value=\"fast\"/></time></configuration>",
            "step-length \"fast\" is not a time",
        ),
        (
            "<configuration><input><net-file value=\"n\"/></input><time><begin value=\"9\"/><end value=\"5\"/></time></configuration>",
            "not after begin",
        ),
        ("<configuration><input><net-file value=\"n\"", "not XML"),
    ];
    for (text, want) in cases {
        let file = write(dir.path(), "bad.sumocfg", text);
        let e = SumoConfig::read(&file, &[]).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("bad.sumocfg"), "{text}: {e}");
    }
    let e = SumoConfig::read(&dir.path().join("none.sumocfg"), &[]).unwrap_err();
    assert!(e.to_string().contains("none.sumocfg"), "{e}");
}

#[test]
fn times_are_seconds_or_clock_times() {
    assert_eq!(parse_time("25200"), Some(25200.0));
    assert_eq!(parse_time(".1"), Some(0.1));
    assert_eq!(parse_time("15:0:0"), Some(54000.0));
    assert_eq!(parse_time("1:00:00:30"), Some(86430.0));
    assert_eq!(parse_time("7:00"), None);
    assert_eq!(parse_time("inf"), None);
}

#[test]
fn a_sumocfg_recipe_points_at_its_configuration_with_options() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("sc")).unwrap();
    write(
        dir.path(),
        "sc/city.sumocfg",
        "<configuration><input><net-file value=\"city.net.xml\"/></input></configuration>",
    );
    let recipe = write(
        dir.path(),
        "city.toml",
        "name = \"city\"\n[source]\nkind = \"sumocfg\"\nfile = \"sc/city.sumocfg\"\noptions = [\"--step-length\", \"0.2\"]\n",
    );
    let s = Scenario::load(&recipe).unwrap().unwrap();
    assert_eq!(s.name, "city");
    assert_eq!(s.options, ["--step-length", "0.2"]);
    assert_eq!(s.config.step_length, 0.2);
    assert_eq!(s.config.net_file, dir.path().join("sc/city.net.xml"));
    let direct = Scenario::load(&dir.path().join("sc/city.sumocfg"))
        .unwrap()
        .unwrap();
    assert_eq!(
        (direct.name.as_str(), direct.config.step_length),
        ("city", 1.0)
    );
    for p in [recipe.clone(), dir.path().join("sc/city.sumocfg")] {
        let e = crate::Recipe::from_path(&p).unwrap_err().to_string();
        assert!(
            e.contains("nothing to build") && e.contains("dreamr run"),
            "{e}"
        );
    }
    let other = write(
        dir.path(),
        "r.toml",
        "name = \"r\"\n[source]\nkind = \"osm\"\n",
    );
    assert_eq!(Scenario::load(&other).unwrap(), None);
    let typo = write(
        dir.path(),
        "t.toml",
        "name = \"t\"\n[source]\nkind = \"sumocfg\"\nfile = \"sc/city.sumocfg\"\nopts = []\n",
    );
    let e = Scenario::load(&typo).unwrap_err().to_string();
    assert!(e.contains("opts") && e.contains("t.toml"), "{e}");
}
