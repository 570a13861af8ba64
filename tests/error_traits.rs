//! Every public error type is `std::error::Error + Send + Sync + 'static` (checked at compile
//! time), and the wrapper errors chain to their cause through `source()`.

use std::error::Error as StdError;

const fn is_error<E: StdError + Send + Sync + 'static>() {}

// Compile-time: the crate does not build its tests if one of these loses a bound.
const _: () = {
    is_error::<primo::Error>();
    is_error::<primo::csv::CsvError>();
    is_error::<primo::learn::demo::DemoError>();
    is_error::<primo::learn::LearnError>();
    is_error::<primo::model::library::LibraryError>();
    is_error::<primo::model::regen::RegenError>();
    is_error::<primo::scenario::ScenarioError>();
    is_error::<primo::scenario::Invalid>();
    is_error::<primo::plan::PlanError>();
    is_error::<primo::plan::optimise::OptimiseError>();
    is_error::<primo::plan::join::JoinError>();
    #[cfg(feature = "import")]
    is_error::<primo::import::ImportError>();
};

#[test]
fn wrapper_errors_chain_to_their_cause() {
    // A library directory that does not exist: LibraryError::Io wrapping the io error, and
    // primo::Error::Library wrapping that.
    let missing = std::path::Path::new("no/such/library/dir");
    let lib = primo::Library::load(missing).unwrap_err();
    let io = lib.source().expect("LibraryError::Io has a source");
    assert!(io.downcast_ref::<std::io::Error>().is_some(), "{io:?}");
    let top: primo::Error = lib.into();
    let inner = top.source().expect("primo::Error::Library has a source");
    assert!(
        inner
            .downcast_ref::<primo::model::library::LibraryError>()
            .is_some(),
        "{inner:?}"
    );
    assert!(inner.source().is_some());

    // Write: the io error itself.
    let w = primo::Error::Write {
        path: "out.csv".into(),
        source: std::io::Error::other("disk full"),
    };
    let src = w.source().expect("Write has a source");
    assert_eq!(src.to_string(), "disk full");

    // A demonstration file that does not exist: DemoError::Csv wrapping CsvError::Io.
    let demo =
        primo::learn::demo::read_file(std::path::Path::new("no/such/demos.csv")).unwrap_err();
    let csv = demo.source().expect("DemoError::Csv has a source");
    assert!(
        csv.downcast_ref::<primo::csv::CsvError>().is_some(),
        "{csv:?}"
    );
    assert!(csv.source().is_some());
}

#[test]
fn scenario_and_plan_errors_chain_to_their_cause() {
    // A scenario file that does not exist: ScenarioError::Io wrapping the io error.
    let e = primo::Scenario::load(std::path::Path::new("no/such/scenario.toml")).unwrap_err();
    let io = e.source().expect("ScenarioError::Io has a source");
    assert!(io.downcast_ref::<std::io::Error>().is_some(), "{io:?}");
    // A parse error wraps nothing.
    let e = primo::Scenario::from_toml("x.toml", "dt = [").unwrap_err();
    assert!(e.source().is_none(), "{e:?}");

    // A type the library lacks: PlanError::Library wrapping LibraryError.
    let lib = primo::Library::load(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("library")
            .as_path(),
    )
    .unwrap();
    let sc = primo::Scenario::new(
        primo::scenario::StartState::new([0.0, 0.0], 0.0, 10.0),
        vec![primo::scenario::SequenceEntry::new(
            "no_such_type",
            3.0,
            [30.0, 0.0],
        )],
    );
    let e = primo::plan::plan(&sc, &lib, primo::plan::JoinMode::Proposed).unwrap_err();
    let inner = e.source().expect("PlanError::Library has a source");
    assert!(
        inner
            .downcast_ref::<primo::model::library::LibraryError>()
            .is_some(),
        "{inner:?}"
    );

    // An unusable value: PlanError::Scenario wrapping the Invalid, whose Display is the key
    // path and the problem (the message PlanError shows after "scenario: ").
    let mut bad = sc.clone();
    bad.dt = 0.0;
    let e = primo::plan::plan(&bad, &lib, primo::plan::JoinMode::Proposed).unwrap_err();
    let inv = e.source().expect("PlanError::Scenario has a source");
    let inv = inv
        .downcast_ref::<primo::scenario::Invalid>()
        .expect("an Invalid");
    assert!(inv.to_string().starts_with("dt: "), "{inv}");
    assert_eq!(e.to_string(), format!("scenario: {inv}"));
    assert_eq!(
        inv.to_string(),
        format!("{}: {}", primo::scenario::key_path(&inv.path), inv.problem)
    );
}
