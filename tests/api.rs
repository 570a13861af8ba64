//! The embedder's API: the crate-root re-exports exist, and a request built with the
//! constructors is the request the same TOML file parses to (the constructors' defaults are
//! the file format's defaults, checked against the TOML parser, not against themselves).

use primo::scenario::{
    Candidate, Limits, Obstacle, Select, SequenceEntry, ShapeParams, Side, StartState, Vehicle,
};
// The names an embedder reaches for, at the crate root (the test does not build without them).
use primo::{Error, Library, Plan, Planner, PrimitiveType, Scenario};

#[allow(dead_code)]
fn crate_root(_: &Library, _: &PrimitiveType, _: &Scenario, _: &Planner, _: &Plan, _: &Error) {}

#[test]
fn constructors_build_what_the_toml_parses_to() {
    let text = r#"
dt = 0.1

[start]
x = 1.0
y = -2.0
heading = 0.25
speed = 12.0

[[sequence]]
primitive = "lane_change_left"
duration = 4.0
target = [60.0, 5.0]

[[sequence]]
primitive = "lane_keep_high"
duration = 3.0
target = [100.0, 6.0]
s = { x = [0.1, 0.2], y = [0.3, 0.4] }

[vehicle]
length = 4.0
width = 1.7
margin = 0.2

[limits]
accel = 2.0
lat = 2.5
jerk = 8.0

[[obstacles]]
shape = "box"
id = "truck"
center = [40.0, 0.0]
size = [12.0, 2.5]
heading = 0.1

[[obstacles]]
shape = "circle"
id = "cone"
center = [30.0, -4.0]
radius = 0.5
trajectory = [[0.0, 30.0, -4.0, 0.0], [5.0, 40.0, -4.0, 0.0]]
hold = true

[[obstacles]]
shape = "polygon"
id = "tri"
points = [[0.0, -10.0], [3.0, -9.5], [1.0, -7.5]]

[[obstacles]]
shape = "polyline"
id = "kerb"
points = [[-20.0, -6.0], [200.0, -6.0]]
free_side = "left"
depth = 2.0
"#;
    let parsed = Scenario::from_toml("api.toml", text).unwrap();
    let mut built = Scenario::new(
        StartState::new([1.0, -2.0], 0.25, 12.0),
        vec![
            SequenceEntry::new("lane_change_left", 4.0, [60.0, 5.0]),
            SequenceEntry::new("lane_keep_high", 3.0, [100.0, 6.0])
                .with_s(ShapeParams::new(vec![0.1, 0.2], vec![0.3, 0.4])),
        ],
    );
    built.vehicle = Vehicle::new(4.0, 1.7).with_margin(0.2);
    built.limits = Some(Limits::accel(2.0).with_lat(2.5).with_jerk(8.0));
    built.obstacles = vec![
        Obstacle::oriented_box("truck", [40.0, 0.0], [12.0, 2.5], 0.1),
        Obstacle::circle("cone", [30.0, -4.0], 0.5)
            .with_trajectory(vec![[0.0, 30.0, -4.0, 0.0], [5.0, 40.0, -4.0, 0.0]])
            .with_hold(true),
        Obstacle::polygon("tri", vec![[0.0, -10.0], [3.0, -9.5], [1.0, -7.5]]),
        Obstacle::polyline(
            "kerb",
            vec![[-20.0, -6.0], [200.0, -6.0]],
            Side::Left,
            Some(2.0),
        ),
    ];
    assert_eq!(built, parsed);
    built.validate().unwrap();

    // The defaults of an omitted table are the format's: a file with only start and sequence.
    let minimal = r#"
[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 10.0

[[sequence]]
primitive = "lane_keep_high"
duration = 3.0
target = [30.0, 0.0]
"#;
    assert_eq!(
        Scenario::new(
            StartState::new([0.0, 0.0], 0.0, 10.0),
            vec![SequenceEntry::new("lane_keep_high", 3.0, [30.0, 0.0])],
        ),
        Scenario::from_toml("minimal.toml", minimal).unwrap()
    );
    assert_eq!(Vehicle::default(), Vehicle::new(4.5, 1.8));
    let lon = Limits::accel(3.0).with_lon(1.5);
    assert_eq!(
        (lon.accel, lon.lon, lon.lat, lon.jerk),
        (3.0, Some(1.5), None, None)
    );
}

#[test]
fn selection_constructors_build_what_the_toml_parses_to() {
    let text = r#"
sequence = "auto"

[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 14.0

[limits]
accel = 2.5

[select]
offset = 3.5
distance = 105.0

[[select.candidates]]
primitives = ["lane_change_left", "lane_keep_high"]
durations = [[3.0, 4.5], [3.0]]
"#;
    let mut built = Scenario::new(StartState::new([0.0, 0.0], 0.0, 14.0), vec![]);
    built.limits = Some(Limits::accel(2.5));
    built.select = Some(
        Select::new(
            3.5,
            vec![Candidate::new(
                vec!["lane_change_left".into(), "lane_keep_high".into()],
                vec![vec![3.0, 4.5], vec![3.0]],
            )],
        )
        .with_distance(105.0),
    );
    assert_eq!(built, Scenario::from_toml("select.toml", text).unwrap());
}

#[test]
fn start_velocity_is_speed_along_the_heading() {
    // Closed forms: along +x exactly; along +y and at 60 degrees to round-off.
    assert_eq!(
        StartState::new([5.0, 6.0], 0.0, 12.5).velocity(),
        [12.5, 0.0]
    );
    let up = StartState::new([0.0, 0.0], std::f64::consts::FRAC_PI_2, 2.0).velocity();
    assert!(up[0].abs() < 1e-15 && (up[1] - 2.0).abs() < 1e-15, "{up:?}");
    let v = StartState::new([0.0, 0.0], std::f64::consts::FRAC_PI_3, 4.0).velocity();
    assert!(
        (v[0] - 2.0).abs() < 1e-14 && (v[1] - 12f64.sqrt()).abs() < 1e-14,
        "{v:?}"
    );
    assert_eq!(StartState::new([5.0, 6.0], 1.0, 3.0).position(), [5.0, 6.0]);
}

#[test]
fn invalid_displays_its_key_path_and_problem() {
    let mut sc = Scenario::new(
        StartState::new([0.0, 0.0], 0.0, 10.0),
        vec![SequenceEntry::new("lane_keep_high", 3.0, [30.0, 0.0])],
    );
    sc.sequence[0].duration = -1.0;
    let inv = sc.validate().unwrap_err();
    // The file path of the same mistake, as ScenarioError shows it: `key: problem`.
    let text = sc.to_toml();
    let e = Scenario::from_toml("x.toml", &text).unwrap_err();
    assert!(
        inv.to_string().starts_with("sequence[0].duration: "),
        "{inv}"
    );
    assert!(e.to_string().ends_with(&inv.to_string()), "{e} / {inv}");
}
