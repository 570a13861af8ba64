use primo::library::Library;
use primo::plan::{self, JoinMode};
use primo::scenario::Scenario;
fn main() {
    let lib = Library::load(std::path::Path::new("library")).unwrap();
    let text = std::fs::read_to_string("benches/planning.rs").unwrap();
    let a = text.find("r#\"").unwrap() + 3;
    let b = text[a..].find("\"#").unwrap() + a;
    let sc = Scenario::from_toml("b", &text[a..b]).unwrap();
    let mode = if std::env::args().nth(1).as_deref() == Some("simple") {
        JoinMode::Simple
    } else {
        JoinMode::Proposed
    };
    let mut s = 0.0;
    for _ in 0..200 {
        s += plan::plan(&sc, &lib, mode).unwrap().metrics.a_max;
    }
    println!("{s}");
}
