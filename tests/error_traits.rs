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
